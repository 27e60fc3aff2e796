"""The calibration TOML of the contract (aniposelib writes it, Pose2Sim reads it)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import tomli_w

from kctrack.camera.camera import Camera
from kctrack.camera.rig import Rig
from kctrack.exceptions import CalibrationError
from kctrack.outputs import atomic_write


def _vector(table: dict, key: str, sizes: tuple[int, ...], where: str, path: Path) -> np.ndarray:
    if key not in table:
        raise CalibrationError(f"{where}: missing '{key}'", path)
    try:
        value = np.asarray(table[key], dtype=float)
    except (TypeError, ValueError):
        raise CalibrationError(f"{where}: '{key}' must be numbers", path) from None
    if value.size not in sizes or (value.ndim != 1 and key != "matrix"):
        raise CalibrationError(
            f"{where}: '{key}' must hold {' or '.join(map(str, sizes))} numbers, "
            f"got shape {value.shape}",
            path,
        )
    if not np.all(np.isfinite(value)):
        raise CalibrationError(f"{where}: '{key}' holds a non-finite value", path)
    return value


def read_calibration(path: str | Path) -> Rig:
    """Read a rig from an aniposelib/Pose2Sim calibration TOML."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationError("calibration file not found", path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CalibrationError(f"malformed TOML: {exc}", path) from exc
    cameras, ignored = [], []
    for key, table in doc.items():
        if not isinstance(table, dict) or "matrix" not in table:
            if isinstance(table, dict) and {"size", "rotation", "translation"} & set(table):
                ignored.append(key)  # a camera without its matrix: worth naming later
            continue
        where = f"[{key}]"
        if table.get("fisheye", False):
            raise CalibrationError(f"{where}: fisheye cameras are not supported yet", path)
        matrix = _vector(table, "matrix", (9,), where, path)
        if matrix.shape != (3, 3):
            raise CalibrationError(f"{where}: 'matrix' must be 3x3", path)
        if matrix[0, 0] <= 0 or matrix[1, 1] <= 0:
            raise CalibrationError(f"{where}: focal lengths must be positive", path)
        if np.any(matrix[2] != [0.0, 0.0, 1.0]) or matrix[1, 0] != 0.0:
            raise CalibrationError(
                f"{where}: 'matrix' must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], its last row "
                f"is {matrix[2].tolist()}",
                path,
            )
        size = _vector(table, "size", (2,), where, path)
        if np.any(size <= 0):
            raise CalibrationError(f"{where}: 'size' must be positive, got {size.tolist()}", path)
        if not (0.0 <= matrix[0, 2] <= size[0] and 0.0 <= matrix[1, 2] <= size[1]):
            raise CalibrationError(
                f"{where}: the principal point ({matrix[0, 2]:g}, {matrix[1, 2]:g}) lies outside "
                f"the image of size {size[0]:g} x {size[1]:g}",
                path,
            )
        dist = _vector(table, "distortions", (4, 5), where, path)
        rvec = _vector(table, "rotation", (3,), where, path)
        tvec = _vector(table, "translation", (3,), where, path)
        name = str(table.get("name", key))
        cameras.append(Camera(name, (float(size[0]), float(size[1])), matrix, dist, rvec, tvec))
    if not cameras:
        raise CalibrationError("no camera table (a table with 'matrix') found", path)
    try:
        return Rig(cameras, ignored)
    except CalibrationError as exc:
        raise CalibrationError(str(exc), path) from None


def write_calibration(path: str | Path, rig: Rig) -> None:
    """Write ``rig`` as a calibration TOML (atomically)."""
    doc = {}
    for k, cam in enumerate(rig, start=1):
        doc[f"cam_{k}"] = {
            "name": cam.name,
            "size": [float(s) for s in cam.size],
            "matrix": cam.matrix.tolist(),
            "distortions": cam.distortion.tolist(),
            "rotation": cam.rvec.tolist(),
            "translation": cam.tvec.tolist(),
            "fisheye": False,
        }
    doc["metadata"] = {"generator": "kctrack"}
    with atomic_write(path, "wb") as handle:
        tomli_w.dump(doc, handle)
