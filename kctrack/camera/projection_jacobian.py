r"""Jacobians of the distorted pixel with respect to the 3D point.

The paper's C^c of eq. (7) is the pinhole part; real calibrations add the
OpenCV distortion model, so the full Jacobian composes

.. math::

    \frac{\partial x}{\partial X_o} = K_{2\times2}\, D(x_n)\, P(X_c)\, R

with ``P`` the derivative of the normalised projection (eq. 7 without K),
``D`` that of the distortion (:mod:`kctrack.camera.distortion`) and ``R``
the world -> camera rotation. Each
factor is a small vectorised function with its shape contract.
"""

from __future__ import annotations

import numpy as np

from kctrack.camera.camera import Camera
from kctrack.camera.distortion import distort


def dx_project_z1(points_c: np.ndarray) -> np.ndarray:
    r"""Derivative of :math:`x_n = (X/Z, Y/Z)` w.r.t. the camera-frame point.

    ``(N, 3) -> (N, 2, 3)``. Precondition: Z > 0. This is eq. (7) written in
    normalised camera coordinates:
    :math:`\frac{1}{Z}\begin{bmatrix}1 & 0 & -X/Z\\ 0 & 1 & -Y/Z\end{bmatrix}`.
    """
    inv_z = 1.0 / points_c[:, 2]
    x, y = points_c[:, 0] * inv_z, points_c[:, 1] * inv_z
    out = np.zeros((len(points_c), 2, 3))
    out[:, 0, 0] = inv_z
    out[:, 1, 1] = inv_z
    out[:, 0, 2] = -x * inv_z
    out[:, 1, 2] = -y * inv_z
    return out


def distort_normalized(xn: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """OpenCV's radial-tangential distortion of normalised coordinates, ``(N, 2) -> (N, 2)``."""
    xd, yd, _, _, _ = distort.py_func(xn[:, 0], xn[:, 1], *dist)
    return np.stack([xd, yd], axis=1)


def dx_distort(xn: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Derivative of :func:`distort_normalized` w.r.t. ``xn``, ``(N, 2) -> (N, 2, 2)``."""
    _, _, a, b, d = distort.py_func(xn[:, 0], xn[:, 1], *dist)
    return np.stack([np.stack([a, b], axis=1), np.stack([b, d], axis=1)], axis=1)


def _pixel_jacobian_wrt_camera_point(camera: Camera, points_c: np.ndarray) -> np.ndarray:
    """d(distorted pixel)/d(camera-frame point), ``(N, 3) -> (N, 2, 3)`` [px/m]."""
    P = dx_project_z1(points_c)
    K2 = camera.matrix[:2, :2]
    if np.any(camera.distortion):
        xn = points_c[:, :2] / points_c[:, 2:3]
        return K2 @ dx_distort(xn, camera.distortion) @ P
    return K2 @ P


def pixel_jacobian_wrt_camera(camera: Camera, points_o: np.ndarray) -> np.ndarray:
    r"""d(distorted pixel)/d(camera motion), ``(N, 3) -> (N, 2, 6)`` [px/rad, px/m].

    The camera moves by :math:`\epsilon = (\epsilon_\theta, \epsilon_t)` in its
    own frame, :math:`X_c' = \exp([\epsilon_\theta]_\times) X_c + \epsilon_t`
    (:meth:`Camera.moved`), so :math:`\partial X_c' / \partial \epsilon =
    [-[X_c]_\times \; I]` and the pixel's Jacobian is the point's one (eq. 7
    with distortion) times it. Precondition: every point in front of the camera.
    """
    points_c = camera.to_camera(points_o)
    A = np.zeros((len(points_c), 3, 6))
    x, y, z = points_c[:, 0], points_c[:, 1], points_c[:, 2]
    A[:, 0, 1], A[:, 0, 2] = z, -y  # -[X_c]x
    A[:, 1, 0], A[:, 1, 2] = -z, x
    A[:, 2, 0], A[:, 2, 1] = y, -x
    A[:, :, 3:] = np.eye(3)
    return _pixel_jacobian_wrt_camera_point(camera, points_c) @ A


def pixel_jacobian_wrt_focal_scale(camera: Camera, points_o: np.ndarray) -> np.ndarray:
    r"""d(distorted pixel)/d(log focal scale), ``(N, 3) -> (N, 2)`` [px].

    Both focal lengths scaled by :math:`e^{\phi}` (:meth:`Camera.with_focal_scale`),
    the principal point kept: :math:`u = f_x x_d + c_x`, so
    :math:`\partial u / \partial \phi = u - c_x` and likewise for v.
    """
    return camera.project(points_o) - camera.matrix[:2, 2]


def pixel_jacobian_wrt_point(camera: Camera, points_o: np.ndarray) -> np.ndarray:
    r"""C^c of eq. (7) extended by distortion: d(distorted pixel)/d(world point).

    ``(N, 3) -> (N, 2, 3)`` in [px/m]. Precondition: every point in front of
    the camera (see :meth:`Camera.in_front`).
    """
    return _pixel_jacobian_wrt_camera_point(camera, camera.to_camera(points_o)) @ camera.R
