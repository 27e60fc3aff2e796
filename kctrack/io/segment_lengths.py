"""The subject's fitted segment lengths as CSV, beside the scaled URDF ``kctrack run`` writes.

One row per segment group of :class:`kctrack.fitting.scale.BodyScaling`
(left and right share one): ``segment`` (the group's joint name without its
side), ``link`` (the link the segment lies on, side removed), ``model_mm``
and ``fitted_mm`` (the mean length of the group's segments before and after
[mm]), ``factor`` and ``factor_std`` (the fitted factor and its standard
deviation, :mod:`kctrack.fitting.scale`). A segment whose ``factor_std``
is large was decided by the fit's priors more than by the keypoints.
"""

from __future__ import annotations

import csv
from pathlib import Path

from kctrack.fitting.scale import ScaleFit
from kctrack.io_utils import atomic_write

COLUMNS = ("segment", "link", "model_mm", "fitted_mm", "factor", "factor_std")


def write_segment_lengths(path: str | Path, fit: ScaleFit) -> None:
    """Write ``fit``'s segments to ``path`` (module docstring)."""
    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(COLUMNS)
        for (name, before, after), link, factor, std in zip(
            fit.lengths(), fit.scaling.links, fit.factors, fit.factor_std, strict=True
        ):
            lengths = [f"{before * 1e3:.1f}", f"{after * 1e3:.1f}"]
            writer.writerow([name, link, *lengths, f"{factor:.4f}", f"{std:.4f}"])
