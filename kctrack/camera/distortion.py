r"""OpenCV's lens distortion model and its Jacobian, written once.

Normalised camera coordinates :math:`x = (X/Z, Y/Z)` map to distorted ones

.. math::

    x_d = x\,(1 + k_1 r^2 + k_2 r^4 + k_3 r^6) + 2 p_1 x y + p_2 (r^2 + 2x^2), \\
    y_d = y\,(1 + k_1 r^2 + k_2 r^4 + k_3 r^6) + p_1 (r^2 + 2y^2) + 2 p_2 x y,

with :math:`r^2 = x^2 + y^2` (OpenCV's ``projectPoints`` with k1, k2, p1,
p2, k3). :func:`distort` returns the point and the three distinct entries of
its symmetric-off-diagonal 2 x 2 Jacobian. It is compiled for the per-point
kernels (:mod:`kctrack.motion.fused_kernels`,
:mod:`kctrack.camera.undistortion`) and, as plain arithmetic, runs on numpy
arrays too (``distort.py_func``), which is how
:mod:`kctrack.camera.projection_jacobian` uses it. OpenCV stays the
reference the tests hold it to.
"""

from __future__ import annotations

import numba


@numba.njit(cache=True, nogil=True, inline="always")
def distort(x, y, k1, k2, p1, p2, k3):  # noqa: ANN001, ANN201 - scalars or arrays alike
    """``(x_d, y_d, a, b, d)``: the distorted point and its Jacobian ``[[a, b], [b, d]]``.

    ``a`` = d x_d / d x, ``b`` = d x_d / d y = d y_d / d x, ``d`` = d y_d / d y.
    """
    xx, yy, xy = x * x, y * y, x * y
    r2 = xx + yy
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    d_radial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # d radial / d r2
    xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * xx)
    yd = y * radial + p1 * (r2 + 2.0 * yy) + 2.0 * p2 * xy
    a = radial + 2.0 * xx * d_radial + 2.0 * p1 * y + 6.0 * p2 * x
    b = 2.0 * xy * d_radial + 2.0 * p1 * x + 2.0 * p2 * y
    d = radial + 2.0 * yy * d_radial + 6.0 * p1 * y + 2.0 * p2 * x
    return xd, yd, a, b, d
