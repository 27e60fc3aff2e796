"""Inverses of symmetric positive definite matrices through their Cholesky factor (LAPACK).

About twice as fast as ``np.linalg.inv`` on the tracker's 48 x 48 normal
equations, and a failed factorisation says at once that the matrix is not
positive definite.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.linalg import lapack

#: variance [rad^2 or m^2] given to directions that nothing measures, when an information
#: matrix is inverted (a pose's covariance from its cues)
UNKNOWN = 1e2


def _cholesky(A: np.ndarray) -> np.ndarray | None:
    """Lower Cholesky factor of ``A`` (upper triangle zero), None if not positive definite.

    Only the lower triangle of ``A`` is read. A NaN there reaches the factor's
    last diagonal entry, which is what is checked for it (LAPACK reports none).
    """
    L, info = lapack.dpotrf(A, lower=1, clean=1)
    return L if info == 0 and np.isfinite(L[-1, -1]) else None


def _on_cholesky_factor(
    A: np.ndarray, routine: Callable[..., tuple[np.ndarray, int]]
) -> np.ndarray | None:
    """LAPACK ``routine`` (``dpotri``, ``dtrtri``) on the lower Cholesky factor of ``A``.

    None if ``A`` is not positive definite; a 0 x 0 result for a 0 x 0 ``A``.
    """
    if len(A) == 0:
        return np.zeros((0, 0))
    L = _cholesky(A)
    if L is None:
        return None
    out, info = routine(L, lower=1)
    return out if info == 0 else None


def spd_inverse(A: np.ndarray) -> np.ndarray | None:
    """``A^-1`` (symmetric) of a symmetric positive definite ``A`` (n, n); None if it is not."""
    inverse = _on_cholesky_factor(A, lapack.dpotri)
    if inverse is None:
        return None
    full = inverse + inverse.T  # dpotri fills the lower triangle; the upper one is zero
    np.fill_diagonal(full, inverse.diagonal())
    return full


def spd_inverse_diagonal(A: np.ndarray) -> np.ndarray | None:
    """The diagonal of ``A^-1`` for a symmetric positive definite ``A``; None if it is not.

    With ``A = L L^T``, ``(A^-1)_jj`` is the squared norm of column j of ``L^-1``.
    """
    L_inv = _on_cholesky_factor(A, lapack.dtrtri)
    return None if L_inv is None else np.einsum("ij,ij->j", L_inv, L_inv)
