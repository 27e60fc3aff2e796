r"""The paper's error covariance of the motion estimate (section 4).

For weighted least squares with weights :math:`\Lambda` and per-equation
noise variance :math:`r_i = \sigma^2`,

.. math::

    R_\phi = H^{-1} \Big(\sum_i \lambda_i^2 a_i a_i^\top r_i\Big) H^{-\top},
    \qquad H = \sum_i \lambda_i a_i a_i^\top

which is the paper's :math:`H^{-1}(\sum_i a_i a_i^\top r_i) H^{-\top}` with
the robust weights included (with unit weights it reduces to
:math:`\sigma^2 H^{-1}`). Coordinates that are pinned get NaN, and so do
those with a share in a direction the data do not constrain (an eigenvalue of
H below 1e-10 of the largest): their variance is unknown, not zero, which is
what a pseudo-inverse would report.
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
    Hf = 0.5 * (H[np.ix_(idx, idx)] + H[np.ix_(idx, idx)].T)
    w, V = np.linalg.eigh(Hf)
    seen = w > UNOBSERVED * max(w.max(initial=0.0), 0.0)
    Hinv = (V[:, seen] / w[seen]) @ V[:, seen].T
    block = sigma2 * Hinv @ H_squared_weights[np.ix_(idx, idx)] @ Hinv.T
    unknown = np.linalg.norm(V[:, ~seen], axis=1) > 1e-6  # a share in an unseen direction
    block[unknown, :] = np.nan
    block[:, unknown] = np.nan
    out[np.ix_(idx, idx)] = block
    return out


#: an eigenvalue of H below this share of the largest is a direction the data do not see
UNOBSERVED = 1e-10
