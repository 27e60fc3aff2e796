r"""The paper's error covariance of the motion estimate (section 4).

For weighted least squares with weights :math:`\Lambda` and per-equation
noise variance :math:`r_i = \sigma^2`,

.. math::

    R_\phi = H^{-1} \Big(\sum_i \lambda_i^2 a_i a_i^\top r_i\Big) H^{-\top},
    \qquad H = \sum_i \lambda_i a_i a_i^\top

which is the paper's :math:`H^{-1}(\sum_i a_i a_i^\top r_i) H^{-\top}` with
the robust weights included (with unit weights it reduces to
:math:`\sigma^2 H^{-1}`). Coordinates that are pinned (unobservable) get NaN.
"""

from __future__ import annotations

import numpy as np


def motion_covariance(
    H: np.ndarray, H_squared_weights: np.ndarray, sigma2: float, free: np.ndarray
) -> np.ndarray:
    r"""Covariance ``(nv, nv)`` of the tangent estimate; NaN rows/cols where not ``free``.

    Args:
        H: :math:`\sum \lambda_i a_i a_i^T` (nv, nv).
        H_squared_weights: :math:`\sum \lambda_i^2 a_i a_i^T` (nv, nv).
        sigma2: per-equation noise variance [px^2].
        free: mask (nv,) of estimated coordinates.
    """
    n = len(H)
    out = np.full((n, n), np.nan)
    idx = np.flatnonzero(free)
    if len(idx) == 0:
        return out
    Hf = H[np.ix_(idx, idx)]
    Hinv = np.linalg.pinv(Hf, hermitian=True)
    out[np.ix_(idx, idx)] = sigma2 * Hinv @ H_squared_weights[np.ix_(idx, idx)] @ Hinv.T
    return out
