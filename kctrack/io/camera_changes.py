"""What ``kctrack run --refine-cameras`` changed, per camera, as CSV (contract section 8).

One row per camera: ``camera`` (its name), ``rotation_deg`` (the angle of the
rotation from the given orientation to the refined one), ``translation_mm``
(how far its optical centre moved), ``reprojection_before_px`` and
``reprojection_after_px`` (the median distance of its detected keypoints to
the fitted body's, over the images the refinement used, with the given and
the refined calibration; :mod:`kctrack.fitting.cameras`), and, an extension of
the contract's columns, ``focal_change_percent`` (the change of the focal
lengths, 0 unless ``--refine-focal``).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from kctrack.outputs import atomic_write

COLUMNS = (
    "camera",
    "rotation_deg",
    "translation_mm",
    "reprojection_before_px",
    "reprojection_after_px",
    "focal_change_percent",
)


def write_camera_changes(
    path: str | Path,
    names: Sequence[str],
    rotation_deg: np.ndarray,
    translation_mm: np.ndarray,
    before_px: np.ndarray,
    after_px: np.ndarray,
    focal_percent: np.ndarray,
) -> None:
    """Write the per-camera changes to ``path`` (module docstring)."""
    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(COLUMNS)
        rows = zip(names, rotation_deg, translation_mm, before_px, after_px, focal_percent,
                   strict=True)  # fmt: skip
        for name, angle, shift, before, after, focal in rows:
            writer.writerow([name, f"{angle:.4f}", f"{shift:.4f}", f"{before:.2f}",
                             f"{after:.2f}", f"{focal:.4f}"])  # fmt: skip
