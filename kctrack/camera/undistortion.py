r"""Undistortion of pixels by Newton's method on OpenCV's distortion model (compiled).

OpenCV's ``undistortPoints`` inverts the distortion by fixed-point
iteration: linear convergence, about 20 iterations to 1e-9 px, 3–4 ms for
15,000 pixels here. The model it inverts (OpenCV's k1, k2, p1, p2, k3, as
:func:`kctrack.motion.fused_kernels.residuals_and_blocks` evaluates it) is a
smooth map :math:`x_d = d(x)` of normalised coordinates with a known 2 x 2
Jacobian (:mod:`kctrack.camera.distortion`), so Newton's method from
:math:`x = x_d` converges quadratically: a few iterations to machine
precision. OpenCV stays the reference (the tests
hold this to it) and the fallback.

A pixel whose Newton iteration does not reach a 1e-9 px reprojection error,
or ends where the distortion folds the image over (Jacobian determinant not
positive, outside the model's valid range), is flagged so that the caller
falls back to OpenCV for it.
"""

from __future__ import annotations

import numba
import numpy as np

from kctrack.camera.distortion import distort

#: Newton steps at most; quadratic convergence needs far fewer inside an image.
MAX_STEPS = 20

#: Largest reprojection error accepted [px]; else the pixel goes to OpenCV.
TOLERANCE_PX = 1e-9


@numba.njit(
    (numba.float64[:, ::1], numba.float64[:, ::1], numba.float64[::1])
    + (numba.float64[:, ::1], numba.boolean[::1]),
    cache=True,
    nogil=True,
    error_model="numpy",
)  # compiled at import (cached)
def _undistort(pixels, K, dist, out, ok):  # pragma: no cover - compiled; tested against OpenCV
    fx, s, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
    k1, k2, p1, p2, k3 = dist[0], dist[1], dist[2], dist[3], dist[4]
    tol = TOLERANCE_PX / max(fx, fy)  # in normalised units
    for n in range(pixels.shape[0]):
        yd = (pixels[n, 1] - cy) / fy
        xd = (pixels[n, 0] - cx - s * yd) / fx
        x, y = xd, yd
        good = False
        for _ in range(MAX_STEPS):
            x_now, y_now, a, b, d = distort(x, y, k1, k2, p1, p2, k3)
            ex, ey = x_now - xd, y_now - yd
            det = a * d - b * b
            if abs(ex) < tol and abs(ey) < tol:
                good = det > 0.0
                break
            if not det > 0.0:
                break
            x -= (d * ex - b * ey) / det
            y -= (a * ey - b * ex) / det
        out[n, 0], out[n, 1] = x, y
        ok[n] = good


def undistort_normalized(
    pixels: np.ndarray, K: np.ndarray, dist: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised undistorted coordinates (N, 2) of distorted ``pixels`` (N, 2), and a mask.

    ``ok`` (N,) is False where Newton's method did not converge on the
    model's valid branch (use OpenCV there); ``dist`` holds (k1, k2, p1, p2[, k3]).
    """
    pixels = np.ascontiguousarray(pixels, dtype=float).reshape(-1, 2)
    coefficients = np.zeros(5)
    coefficients[: len(dist)] = dist
    out = np.empty_like(pixels)
    ok = np.empty(len(pixels), np.bool_)
    _undistort(pixels, np.ascontiguousarray(K, dtype=float), coefficients, out, ok)
    return out, ok
