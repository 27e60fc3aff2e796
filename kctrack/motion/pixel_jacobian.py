r"""The pixel Jacobian A = C M of eq. (8) and its normal-equation form.

For a point seen by camera c, :math:`\dot x = C^c(X)\, W(X)\, J_i(q)\, \dot q`.
The 2 x 6 product :math:`B = C^c W` maps a part's spatial twist to the pixel
velocity. Every point of part i shares :math:`J_i`, so the Gauss-Newton
normal equations accumulate per part:

.. math::

    H = A^\top \Lambda A = \sum_i J_i^\top \Big(\sum_{p \in i} \lambda_p B_p^\top B_p\Big) J_i,
    \qquad g = A^\top \Lambda r = \sum_i J_i^\top \sum_{p \in i} \lambda_p B_p^\top r_p

with :math:`\Lambda` the per-pixel weights. This costs O(N) small products
(:func:`kctrack.motion.fused_kernels.part_blocks`, compiled) plus
O(parts nv^2), instead of the O(N nv^2) of forming A.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kctrack.camera.projection_jacobian import pixel_jacobian_wrt_point
from kctrack.camera.rig import Rig
from kctrack.motion.fused_kernels import part_blocks


@dataclass(frozen=True)
class NormalEquations:
    r"""Gauss-Newton normal equations: ``H`` (nv, nv) and ``g`` (nv,), ``H dq = g``.

    ``H_squared`` is :math:`A^\top \Lambda^2 A`, the middle factor of the
    paper's covariance, when asked for.
    """

    H: np.ndarray
    g: np.ndarray
    H_squared: np.ndarray | None = None


def twist_to_pixel(C: np.ndarray, points_o: np.ndarray) -> np.ndarray:
    r"""B = C W(X): d pixel / d spatial twist, ``(N, 2, 3), (N, 3) -> (N, 2, 6)``.

    Uses :math:`-c^\top [X]_\times = (X \times c)^\top` row by row, avoiding
    the explicit W block.
    """
    B = np.empty((len(C), 2, 6))
    B[:, :, :3] = C
    x, y, z = points_o[:, 0:1], points_o[:, 1:2], points_o[:, 2:3]
    cx, cy, cz = C[:, :, 0], C[:, :, 1], C[:, :, 2]
    B[:, :, 3] = y * cz - z * cy
    B[:, :, 4] = z * cx - x * cz
    B[:, :, 5] = x * cy - y * cx
    return B


def project_and_differentiate(
    rig: Rig, camera: np.ndarray, points_o: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distorted pixels ``(N, 2)`` and C^c of eq. (7) ``(N, 2, 3)``; ``camera`` indexes ``rig``."""
    pixels = np.empty((len(points_o), 2))
    C = np.empty((len(points_o), 2, 3))
    for k, cam in enumerate(rig):
        sel = camera == k
        if np.any(sel):
            pixels[sel] = cam.project(points_o[sel])
            C[sel] = pixel_jacobian_wrt_point(cam, points_o[sel])
    return pixels, C


def pixel_jacobian(B: np.ndarray, part: np.ndarray, part_jacobians: np.ndarray) -> np.ndarray:
    """A of eq. (8), stacked: ``(2N, nv)``, rows (u_0, v_0, u_1, v_1, ...)."""
    A = np.einsum("nij,njk->nik", B, part_jacobians[part])
    return A.reshape(-1, part_jacobians.shape[2])


def normal_equations(
    B: np.ndarray,
    part: np.ndarray,
    part_jacobians: np.ndarray,
    residual: np.ndarray,
    weights: np.ndarray | None = None,
    with_squared: bool = False,
) -> NormalEquations:
    """H = A^T Lambda A and g = A^T Lambda r accumulated per part (see module docstring).

    Args:
        B: twist-to-pixel blocks (N, 2, 6).
        part: part index of each point (N,), in any order.
        part_jacobians: WORLD joint Jacobians (P, 6, nv).
        residual: pixel residuals r (N, 2).
        weights: per-point weights (N,), default 1.
        with_squared: also accumulate ``H_squared`` (weights squared).
    """
    n_parts, _, nv = part_jacobians.shape
    weights = np.ones(len(B)) if weights is None else weights
    G, b, G2 = part_blocks(B, part, residual, weights, n_parts, with_squared)
    J = part_jacobians.reshape(n_parts * 6, nv)
    H = J.T @ (G @ part_jacobians).reshape(n_parts * 6, nv)
    H2 = J.T @ (G2 @ part_jacobians).reshape(n_parts * 6, nv) if with_squared else None
    return NormalEquations(H, J.T @ b.ravel(), H2)
