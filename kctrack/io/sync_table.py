"""Each camera's time offset found by ``kctrack run --sync``, as CSV (contract section 8).

One row per camera: ``camera``, ``offset_images`` (camera image k shows the
moment of the first camera's image k + offset; the first camera's row is 0)
and ``std_images`` (its standard deviation, :mod:`kctrack.fitting.time_offsets`).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from kctrack.outputs import atomic_write

COLUMNS = ("camera", "offset_images", "std_images")


def write_sync(
    path: str | Path, names: Sequence[str], offsets: np.ndarray, std: np.ndarray
) -> None:
    """Write the offsets to ``path`` (module docstring)."""
    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(COLUMNS)
        for name, offset, sd in zip(names, offsets, std, strict=True):
            writer.writerow([name, f"{offset:.4f}", f"{sd:.4f}"])
