"""The observation table of the contract: one row per tracked pixel.

Columns ``frame, camera, u, v, du, dv[, weight]``, as ``.npz`` or ``.csv``.
``(u, v)`` is the pixel's distorted position in image ``frame`` and
``(du, dv)`` its displacement to image ``frame + 1``, in [px].
"""

from __future__ import annotations

import csv
import numbers
import pickle
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

try:
    from numpy._core.multiarray import _reconstruct  # numpy 2
    from numpy._core.multiarray import scalar as _scalar
except ImportError:  # pragma: no cover - numpy 1
    from numpy.core.multiarray import _reconstruct
    from numpy.core.multiarray import scalar as _scalar

from kctrack.camera.rig import Rig
from kctrack.exceptions import ObservationError
from kctrack.outputs import atomic_write

COLUMNS = ("frame", "camera", "u", "v", "du", "dv")

#: a frame this far after the one before it is refused (one hour at 30 fps is 108000)
MAX_FRAME_GAP = 1_000_000


@dataclass
class Observations:
    """Rows sorted by frame. ``camera`` holds indices into :attr:`camera_names`."""

    frame: np.ndarray
    camera: np.ndarray
    uv: np.ndarray
    duv: np.ndarray
    weight: np.ndarray
    camera_names: list[str]

    def __post_init__(self) -> None:
        order = np.argsort(self.frame, kind="stable")
        for name in ("frame", "camera", "uv", "duv", "weight"):
            setattr(self, name, np.asarray(getattr(self, name))[order])
        # row ranges per distinct frame: memory scales with the rows, not the frame numbers
        self._frames, self._starts = np.unique(self.frame, return_index=True)

    def __len__(self) -> int:
        return len(self.frame)

    @property
    def last_frame(self) -> int:
        """The last frame that has observations (-1 when empty)."""
        return int(self.frame[-1]) if len(self.frame) else -1

    def rows(self, frame: int) -> slice:
        """The rows of image ``frame`` (an empty slice for a frame without rows)."""
        k = int(np.searchsorted(self._frames, frame))
        if k == len(self._frames) or self._frames[k] != frame:
            return slice(0, 0)
        end = int(self._starts[k + 1]) if k + 1 < len(self._starts) else len(self.frame)
        return slice(int(self._starts[k]), end)


def read_observations(path: str | Path, rig: Rig) -> Observations:
    """Read and validate an observation table; camera names must be in ``rig``."""
    path = Path(path)
    if not path.is_file():
        raise ObservationError("observation file not found", path)
    if path.suffix.lower() == ".npz":
        columns = _read_npz(path)
    elif path.suffix.lower() == ".csv":
        columns = _read_csv(path)
    else:
        raise ObservationError("observations must be a .npz or .csv file", path)
    missing = [c for c in COLUMNS if c not in columns]
    if missing:
        raise ObservationError(f"missing column(s): {', '.join(missing)}", path)
    n = len(columns["frame"])
    for name, values in columns.items():
        if name in (*COLUMNS, "weight") and len(values) != n:
            raise ObservationError(f"column {name!r} has {len(values)} rows, 'frame' has {n}", path)
    numeric = {}
    for name in ("frame", "u", "v", "du", "dv", "weight"):
        if name not in columns:
            continue
        try:
            values = np.asarray(columns[name], dtype=float).ravel()
        except (TypeError, ValueError):
            raise ObservationError(f"column {name!r} holds a non-numeric value", path) from None
        bad = ~np.isfinite(values)
        if bad.any():
            raise ObservationError(
                f"column {name!r}, row {int(np.flatnonzero(bad)[0])}: value is not finite "
                f"({np.count_nonzero(bad)} such rows)",
                path,
            )
        numeric[name] = values
    frame = numeric["frame"]
    if np.any(frame != np.round(frame)) or np.any(frame < 0):
        raise ObservationError("column 'frame' must hold non-negative integers", path)
    distinct = np.unique(frame)
    if len(distinct) >= 2 and distinct[-1] - distinct[-2] > MAX_FRAME_GAP:
        raise ObservationError(
            f"frame {int(distinct[-1])} lies {int(distinct[-1] - distinct[-2])} frames after the "
            f"one before it ({int(distinct[-2])}): a frame number that far off is likely a "
            "mistake, and every frame up to it would be tracked",
            path,
        )
    weight = numeric.get("weight", np.ones(n))
    if np.any((weight <= 0) | (weight > 1)):
        raise ObservationError("column 'weight' must lie in (0, 1]", path)
    names = np.asarray(columns["camera"]).astype(str).ravel()
    known = set(rig.names)
    unknown = sorted(str(u) for u in set(np.unique(names)) - known)
    if unknown:
        ignored = (
            f" (its table(s) {', '.join(f'[{t}]' for t in rig.ignored)} have no 'matrix' and "
            "were ignored)"
            if rig.ignored
            else ""
        )
        raise ObservationError(
            f"unknown camera name(s) {', '.join(repr(u) for u in unknown)}; "
            f"the calibration has {', '.join(rig.names)}{ignored}",
            path,
        )
    lookup = {name: k for k, name in enumerate(rig.names)}
    uniq, inverse = np.unique(names, return_inverse=True)
    camera = np.array([lookup[u] for u in uniq], dtype=int)[inverse] if n else np.zeros(0, int)
    uv = np.column_stack([numeric["u"], numeric["v"]])
    outside = [int(np.count_nonzero(~cam.in_image(uv[camera == k]))) for k, cam in enumerate(rig)]
    if any(outside):
        shown = ", ".join(f"{c.name} {m}" for c, m in zip(rig, outside, strict=True) if m)
        warnings.warn(
            f"{path}: {sum(outside)} row(s) lie outside their camera's image ({shown}): check "
            "the calibration's size and the cameras' names",
            stacklevel=2,
        )
    return Observations(
        frame=frame.astype(int),
        camera=camera,
        uv=uv,
        duv=np.column_stack([numeric["du"], numeric["dv"]]),
        weight=weight,
        camera_names=rig.names,
    )


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz``.

    A column of Python strings or numbers (an object array, as pandas'
    ``to_numpy()`` gives) is read without running the pickle it is stored as.
    """
    if not zipfile.is_zipfile(path):
        raise ObservationError("not a valid .npz file (an .npz is a zip archive of arrays)", path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            columns = {}
            for name in archive.files:
                try:
                    columns[name] = archive[name]
                except ValueError as exc:  # an object array: numpy would unpickle it
                    if "allow_pickle" not in str(exc):
                        raise
                    columns[name] = _read_object_column(archive.zip, name, path)
            return columns
    except ObservationError:
        raise
    except Exception as exc:  # numpy and zipfile parsing untrusted bytes raise many kinds
        raise ObservationError(
            f"cannot read .npz (corrupt archive: {type(exc).__name__}: {exc})", path
        ) from None


class _ArrayUnpickler(pickle.Unpickler):
    """Unpickles numpy arrays and builtin values only: no other class can be named."""

    _allowed: ClassVar[dict[tuple[str, str], object]] = {
        ("numpy._core.multiarray", "_reconstruct"): _reconstruct,
        ("numpy.core.multiarray", "_reconstruct"): _reconstruct,  # numpy < 2 wrote this
        ("numpy._core.multiarray", "scalar"): _scalar,  # numpy scalars inside
        ("numpy.core.multiarray", "scalar"): _scalar,
        ("numpy", "ndarray"): np.ndarray,
        ("numpy", "dtype"): np.dtype,
    }

    def find_class(self, module: str, name: str) -> object:
        try:
            return self._allowed[(module, name)]
        except KeyError:
            raise pickle.UnpicklingError(f"refusing to load {module}.{name}") from None


def _read_object_column(archive: zipfile.ZipFile, name: str, path: Path) -> np.ndarray:
    """Column ``name`` of an ``.npz`` stored as a pickled object array: strings or numbers."""
    with archive.open(f"{name}.npy") as handle:
        version = np.lib.format.read_magic(handle)
        if version == (1, 0):
            np.lib.format.read_array_header_1_0(handle)
        else:
            np.lib.format.read_array_header_2_0(handle)
        try:
            values = _ArrayUnpickler(handle).load()
        except (pickle.UnpicklingError, AttributeError, TypeError, ValueError) as exc:
            raise ObservationError(f"column {name!r}: {exc}", path) from exc
    items = values.ravel().tolist() if isinstance(values, np.ndarray) else None
    if items is not None and all(isinstance(v, (str, bytes)) for v in items):
        return np.array([v.decode() if isinstance(v, bytes) else v for v in items], str)
    if items is not None and all(isinstance(v, numbers.Real) for v in items):
        return np.array(items, float)
    raise ObservationError(f"column {name!r} holds Python objects; store numbers or strings", path)


def _read_csv(path: Path) -> dict[str, np.ndarray | list[str]]:
    """Columns of an observation CSV: numpy's reader when the table is clean, else csv's."""
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            header = [h.strip() for h in next(csv.reader(handle), [])]
            has_rows = bool(handle.readline().strip())
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ObservationError(f"cannot read CSV: {exc}", path) from exc
    if header and has_rows and "camera" in header:
        numeric = [k for k, name in enumerate(header) if name != "camera"]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # a short or empty row is for the careful path
                table = {"delimiter": ",", "skiprows": 1, "quotechar": '"', "encoding": "utf-8-sig"}
                values = np.loadtxt(path, usecols=numeric, ndmin=2, **table)
                cameras = np.loadtxt(
                    path, dtype=str, ndmin=1, usecols=[header.index("camera")], **table
                )
            columns: dict[str, np.ndarray | list[str]] = {
                header[k]: values[:, j] for j, k in enumerate(numeric)
            }
            columns["camera"] = np.char.strip(cameras)
            return columns
        except (ValueError, IndexError, UserWarning):
            pass  # the csv module below reports exactly what is wrong
    return _read_csv_rows(path)


def _read_csv_rows(path: Path) -> dict[str, list[str]]:
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header is None:
                raise ObservationError("empty CSV (no header row)", path)
            header = [h.strip() for h in header]
            rows = [row for row in reader if row]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ObservationError(f"cannot read CSV: {exc}", path) from exc
    width = len(header)
    short = [k for k, row in enumerate(rows) if len(row) != width]
    if short:
        raise ObservationError(f"row {short[0] + 2} has a different number of cells", path)
    cols = list(zip(*rows, strict=True)) if rows else [()] * width
    return {name: list(col) for name, col in zip(header, cols, strict=True)}


def write_observations(path: str | Path, obs: Observations) -> None:
    """Write ``obs`` as ``.npz`` or ``.csv`` (by suffix), atomically."""
    path = Path(path)
    names = np.asarray(obs.camera_names, dtype=str)[obs.camera] if len(obs) else np.zeros(0, str)
    columns = {
        "frame": obs.frame,
        "camera": names,
        "u": obs.uv[:, 0],
        "v": obs.uv[:, 1],
        "du": obs.duv[:, 0],
        "dv": obs.duv[:, 1],
        "weight": obs.weight,
    }
    if path.suffix.lower() == ".csv":
        with atomic_write(path) as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(columns)
            writer.writerows(zip(*(c.tolist() for c in columns.values()), strict=True))
    else:
        with atomic_write(path, "wb") as handle:
            np.savez_compressed(handle, **columns)
