"""The pose CSV of the contract: ``frame, base_x..base_qw, <joint>...``.

Converts between rows of that table and Pinocchio configurations ``q``.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kctrack.body.body import Body
from kctrack.exceptions import PoseTableError
from kctrack.outputs import atomic_write

BASE_COLUMNS = ("base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw")


@dataclass
class PoseTable:
    """Poses per frame: ``frames`` (n,), ``base`` (n, 7), ``joints`` (n, K).

    ``joints`` columns follow ``Body.joint_names``. ``extra`` holds further
    columns to write (for example ``<name>_std``), each an (n,) array.
    ``periodic`` (K,) marks the continuous joints' columns, angles that are
    equal modulo 2 pi (None: none known).
    """

    frames: np.ndarray
    base: np.ndarray
    joints: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    periodic: np.ndarray | None = None

    def configuration(self, body: Body, row: int) -> np.ndarray:
        """Pinocchio ``q`` of row ``row`` (for a fixed base, also places the base)."""
        q = body.neutral()
        body.set_base_pose(q, self.base[row])
        body.set_joint_values(q, self.joints[row])
        return q

    @classmethod
    def from_configurations(
        cls,
        body: Body,
        frames: Sequence[int],
        qs: Sequence[np.ndarray],
        like: PoseTable | None = None,
    ) -> PoseTable:
        """Rows from Pinocchio configurations.

        A configuration fixes each row only up to the sign of its quaternion
        and, for continuous joints, a multiple of 2 pi. The rows are made
        continuous: each quaternion in the hemisphere of the row before, each
        continuous angle within pi of the one before. With ``like`` (a table
        whose first row is the same pose as the first configuration, as the
        start pose a track began from), the first row takes its quaternion
        sign and its continuous angles as they were written there.
        """
        base = np.array([body.base_pose(q) for q in qs]).reshape(-1, 7)
        joints = np.array([body.joint_values(q) for q in qs]).reshape(len(qs), -1)
        if len(qs):
            quat = base[:, 3:]
            reference = quat[:1] if like is None else like.base[:1, 3:]
            previous = np.concatenate([reference, quat[:-1]])
            # flips compound: each row's sign is relative to the row before as computed
            flips = np.where(np.einsum("ij,ij->i", quat, previous) < 0.0, -1.0, 1.0)
            quat *= np.cumprod(flips)[:, None]
            for k, c in enumerate(body.coordinates):
                if c.kind == "angle":
                    if like is not None:
                        joints[0, k] = like.joints[0, k]
                    joints[:, k] = np.unwrap(joints[:, k])
        return cls(
            frames=np.asarray(frames, dtype=int),
            base=base,
            joints=joints,
            periodic=_periodic(body),
        )


def _periodic(body: Body) -> np.ndarray:
    """Mask of the pose-table columns that are continuous joints' angles."""
    return np.array([c.kind == "angle" for c in body.coordinates], dtype=bool)


def read_pose_csv(path: str | Path, body: Body) -> PoseTable:
    """Read a pose CSV; columns in any order, extras ignored, missing joints an error."""
    path = Path(path)
    if not path.is_file():
        raise PoseTableError("pose CSV not found", path)
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError) as exc:
        raise PoseTableError(f"cannot read: {exc}", path) from exc
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if len(rows) < 2:
        raise PoseTableError("needs a header row and at least one pose row", path)
    header = [h.strip() for h in rows[0]]
    index = {name: k for k, name in enumerate(header)}
    needed = ["frame", *BASE_COLUMNS, *body.joint_names]
    missing = [name for name in needed if name not in index]
    if missing:
        raise PoseTableError(f"missing column(s): {', '.join(missing)}", path)
    columns = _numeric_columns(rows[1:], index, needed, path)
    frames = columns["frame"]
    if np.any(frames != np.round(frames)) or np.any(frames < 0):
        raise PoseTableError("column 'frame' must hold non-negative integers", path)
    base = np.stack([columns[c] for c in BASE_COLUMNS], axis=1)
    norms = np.linalg.norm(base[:, 3:], axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        bad = int(np.argmax(np.abs(norms - 1.0)))
        raise PoseTableError(
            f"row {bad + 2}: base quaternion has norm {norms[bad]:.6f}, expected 1", path
        )
    base[:, 3:] /= norms[:, None]
    joints = np.stack([columns[c] for c in body.joint_names], axis=1).reshape(len(frames), -1)
    return PoseTable(frames.astype(int), base, joints, periodic=_periodic(body))


def _numeric_columns(
    rows: list[list[str]], index: Mapping[str, int], names: Sequence[str], path: Path
) -> dict[str, np.ndarray]:
    out = {}
    for name in names:
        values = np.empty(len(rows))
        for r, row in enumerate(rows):
            try:
                values[r] = float(row[index[name]])
            except (IndexError, ValueError):
                cell = row[index[name]] if index[name] < len(row) else "<missing>"
                raise PoseTableError(
                    f"row {r + 2}, column {name!r}: not a number: {cell!r}", path
                ) from None
        if not np.all(np.isfinite(values)):
            r = int(np.flatnonzero(~np.isfinite(values))[0])
            raise PoseTableError(f"row {r + 2}, column {name!r}: value is not finite", path)
        out[name] = values
    return out


def pose_csv_header(body: Body, table: PoseTable) -> list[str]:
    """The pose CSV's columns for ``table`` (contract section 3)."""
    return ["frame", *BASE_COLUMNS, *body.joint_names, *table.extra]


def pose_csv_rows(table: PoseTable) -> list[list[str]]:
    """``table``'s rows as pose CSV cells (every float exactly, by ``repr``)."""
    rows = []
    for r, frame in enumerate(table.frames):
        values = [*table.base[r], *table.joints[r], *(col[r] for col in table.extra.values())]
        rows.append([str(int(frame)), *(repr(float(v)) for v in values)])
    return rows


def write_pose_csv(path: str | Path, body: Body, table: PoseTable) -> None:
    """Write ``table`` atomically (the file appears only once complete)."""
    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(pose_csv_header(body, table))
        writer.writerows(pose_csv_rows(table))
