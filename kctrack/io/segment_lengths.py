"""The subject's fitted segment lengths as CSV, beside the scaled URDF ``kctrack run`` writes.

One row per segment group of :class:`kctrack.fitting.segments.BodyScaling`
(left and right share one): ``segment`` (the group's joint name without its
side), ``link`` (the link the segment lies on, side removed), ``model_mm``
and ``fitted_mm`` (the mean length of the group's segments before and after
[mm]), ``factor`` and ``factor_std`` (the fitted factor and its standard
deviation, :mod:`kctrack.fitting.scale`). A segment whose ``factor_std``
is large was decided by the fit's priors more than by the keypoints.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable
from pathlib import Path

from kctrack.outputs import atomic_write

COLUMNS = ("segment", "link", "model_mm", "fitted_mm", "factor", "factor_std")


def write_segment_lengths(
    path: str | Path, segments: Iterable[tuple[str, str, float, float, float, float]]
) -> None:
    """Write ``segments`` to ``path`` (module docstring).

    Each is ``(segment, link, model [m], fitted [m], factor, factor_std)``
    (:meth:`kctrack.fitting.scale.ScaleFit.segments`).
    """
    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(COLUMNS)
        for name, link, before, after, factor, std in segments:
            lengths = [f"{before * 1e3:.1f}", f"{after * 1e3:.1f}"]
            writer.writerow([name, link, *lengths, f"{factor:.4f}", f"{std:.4f}"])
