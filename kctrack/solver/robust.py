r"""Robust losses by iterative reweighting (IRLS).

Per pixel the residual norm :math:`e = \|r\|` [px] gets the weight of a
robust loss :math:`\rho` with threshold :math:`c = k \sigma`:

* ``huber``: :math:`w = \min(1, c / e)`, k = 2.5 (convex; junk keeps a
  bounded pull);
* ``cauchy`` (the tracker's default): :math:`w = 1 / (1 + (e / c)^2)`,
  k = 4 (redescending: a junk displacement's pull falls off as 1/e, so 5 %
  junk of +-20 px no longer biases the estimate; k = 4 rather than the
  textbook 2.385 because the 2D residual norm of Gaussian noise is Rayleigh,
  and a smaller k cost accuracy on noisy data in our runs).

The scale is estimated from the median of the 2D residual norms (the tracker
re-estimates it over the first steps of a frame, then freezes it): for
isotropic Gaussian pixel noise of standard deviation s per axis, ``e`` is
Rayleigh distributed with median 1.1774 s, so
:math:`\sigma = \mathrm{median}(e) / 1.1774` estimates s, robustly to up to
half the pixels being outliers. ``sigma_min`` (0.05 px by default) stops the
scale collapsing on exact data, where residuals vanish.
"""

from __future__ import annotations

from typing import Literal

import numba
import numpy as np

RAYLEIGH_MEDIAN = 1.1774

Loss = Literal["huber", "cauchy", "none"]

#: Threshold k of each loss, in units of the residual scale (95 % efficiency).
DEFAULT_K = {"huber": 2.5, "cauchy": 4.0, "none": np.inf}


def median_and_scale(norms: np.ndarray, floor: float) -> tuple[float, float]:
    """The median of 2D residual norms ``(N,)`` (NaN if none) and the scale from it [px]."""
    median = float(np.median(norms)) if len(norms) else float("nan")
    return median, scale_from_median(median, floor)


@numba.njit((numba.float64[::1], numba.boolean[::1]), cache=True, nogil=True)
def _masked_median(values, mask):  # pragma: no cover - compiled
    kept = np.empty(values.shape[0])
    n = 0
    for i in range(values.shape[0]):
        if mask[i]:
            kept[n] = values[i]
            n += 1
    return np.median(kept[:n]) if n else np.nan


def masked_median(values: np.ndarray, mask: np.ndarray) -> float:
    """``np.median(values[mask])`` (NaN if the mask is empty) in one compiled pass, no copy."""
    return float(
        _masked_median(
            np.ascontiguousarray(values, dtype=float), np.ascontiguousarray(mask, dtype=np.bool_)
        )
    )


def scale_from_median(median: float, floor: float) -> float:
    """The per-axis noise scale [px] from the median 2D residual norm, at least ``floor``."""
    return max(floor, median / RAYLEIGH_MEDIAN) if np.isfinite(median) else floor


def robust_weights(norms: np.ndarray, threshold: float, loss: Loss) -> np.ndarray:
    """IRLS weights ``(N,)`` of ``loss`` with threshold ``c`` [px]."""
    if loss == "none":
        return np.ones_like(norms)
    if loss == "huber":
        return np.minimum(1.0, threshold / np.maximum(norms, 1e-300))
    if loss == "cauchy":
        return 1.0 / (1.0 + (norms / threshold) ** 2)
    raise ValueError(f"unknown robust loss {loss!r}")


def robust_cost(norms: np.ndarray, threshold: float, loss: Loss, weights: np.ndarray) -> float:
    """Objective ``sum_p w_p rho(e_p)`` [px^2]; ``rho(e) ~ e^2 / 2`` near zero."""
    if loss == "none":
        rho = 0.5 * norms**2
    elif loss == "huber":
        quad = norms <= threshold
        rho = np.where(quad, 0.5 * norms**2, threshold * (norms - 0.5 * threshold))
    elif loss == "cauchy":
        rho = 0.5 * threshold**2 * np.log1p((norms / threshold) ** 2)
    else:
        raise ValueError(f"unknown robust loss {loss!r}")
    return float(np.dot(weights, rho))
