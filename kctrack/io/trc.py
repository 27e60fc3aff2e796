"""TRC marker files as Pose2Sim writes them and OpenSim reads them (contract section 7).

Tab-separated: a five-line header (file type; data rate, camera rate, frame
and marker counts, units; marker names; X1 Y1 Z1 ... labels), then one row
per image: ``Frame#`` k from 1 for image k - 1, ``Time`` = k / fps, and the
markers' coordinates in metres, Y-up as Pose2Sim writes them: TRC (X, Y, Z)
= calibration world (Y, Z, X).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from kctrack.outputs import atomic_write

#: calibration world -> TRC (Y-up) axes: rows are the TRC axes in world coordinates
WORLD_TO_TRC = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def world_to_trc(points: np.ndarray) -> np.ndarray:
    """Calibration-world points (..., 3) in TRC axes: (X, Y, Z) = world (Y, Z, X)."""
    return np.asarray(points) @ WORLD_TO_TRC.T


def trc_header(name: str, markers: Sequence[str], count: int, fps: float, first: int) -> str:
    """The five header lines for ``count`` rows of ``markers``, from image ``first``."""
    m = len(markers)
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames",
        f"{fps:g}\t{fps:g}\t{count}\t{m}\tm\t{fps:g}\t{first}\t{count}",
        "Frame#\tTime\t" + "\t\t\t".join(markers) + "\t\t",
        "\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in range(1, m + 1)),
    ]
    return "\n".join(lines) + "\n"


def trc_row(frame: int, points: np.ndarray, fps: float) -> str:
    """The row of image ``frame``: markers ``points`` (M, 3) [m, calibration world]."""
    k = int(frame) + 1
    row = world_to_trc(points).ravel()
    return f"{k}\t{k / fps:.6f}\t" + "\t".join(f"{v:.6f}" for v in row) + "\n"


def write_trc(
    path: str | Path, names: Sequence[str], frames: np.ndarray, points: np.ndarray, fps: float
) -> None:
    """Markers ``points`` (F, M, 3) [m, calibration world] at images ``frames`` (F,)."""
    path = Path(path)
    first = int(frames[0]) if len(frames) else 0
    with atomic_write(path) as handle:
        handle.write(trc_header(path.name, names, len(frames), fps, first))
        for f, row in zip(frames, points, strict=True):
            handle.write(trc_row(int(f), np.asarray(row), fps))
