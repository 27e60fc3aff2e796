r"""Compiled per-point kernels of the tracker's hot path (numba).

Each Gauss-Newton evaluation runs, for every associated point, the chain of
small maps that :mod:`kctrack.camera.projection_jacobian` and
:mod:`kctrack.motion.pixel_jacobian` write as readable numpy: part frame ->
world (:math:`X_o = {}^oM_i p`), world -> camera, the OpenCV projection with
distortion, :math:`C^c` of eq. (7) with the distortion derivative, and
:math:`B = C^c W(X_o)` of eq. (8). As numpy, every step is an array pass
over all points; here it is one pass with the point in registers. The
numpy functions stay the reference: the tests check these kernels against
them and against OpenCV.

The normal equations then accumulate per part (module docstring of
:mod:`kctrack.motion.pixel_jacobian`):
:math:`G_i = \sum_{p \in i} \lambda_p B_p^\top B_p` and
:math:`b_i = \sum_{p \in i} \lambda_p B_p^\top r_p`, 6 x 6 and 6 per part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from kctrack.camera.camera import MIN_DEPTH
from kctrack.camera.distortion import distort
from kctrack.camera.rig import Rig


@dataclass(frozen=True)
class PackedRig:
    """A rig's parameters as contiguous arrays, for the kernels.

    ``rotation`` (C, 3, 3) and ``translation`` (C, 3) of ``cMo``;
    ``intrinsics`` (C, 5) as (fx, skew, cx, fy, cy) [px];
    ``distortion`` (C, 5) OpenCV (k1, k2, p1, p2, k3).
    """

    rotation: np.ndarray
    translation: np.ndarray
    intrinsics: np.ndarray
    distortion: np.ndarray

    @classmethod
    def from_rig(cls, rig: Rig) -> PackedRig:
        """Pack every camera of ``rig``, in rig order."""
        K = np.array([c.matrix for c in rig]).reshape(-1, 3, 3)
        return cls(
            np.ascontiguousarray(np.array([c.R for c in rig]).reshape(-1, 3, 3)),
            np.ascontiguousarray(np.array([c.tvec for c in rig]).reshape(-1, 3)),
            np.ascontiguousarray(
                np.stack([K[:, 0, 0], K[:, 0, 1], K[:, 0, 2], K[:, 1, 1], K[:, 1, 2]], axis=1)
            ),
            np.ascontiguousarray(np.array([c.distortion for c in rig]).reshape(-1, 5)),
        )


_F8_1, _F8_2, _F8_3 = numba.float64[::1], numba.float64[:, ::1], numba.float64[:, :, ::1]
_I8_1 = numba.int64[::1]


@numba.njit(
    (_F8_3, _F8_2, _I8_1, _F8_2, _I8_1, _F8_3, _F8_2, _F8_2, _F8_2, _F8_2)
    + (_F8_2, _F8_1, numba.boolean[::1], _F8_3),
    cache=True,
    nogil=True,
    error_model="numpy",
    fastmath={"contract"},  # fused multiply-adds: faster, and no less accurate
)  # compiled at import (cached)
def _residuals_and_blocks(
    part_R, part_t, part, local, camera, cam_R, cam_t, intr, dist, target, residual, norm, valid, B
):  # pragma: no cover - compiled; checked against the numpy reference in the tests
    for n in range(local.shape[0]):
        k, c = part[n], camera[n]
        px, py, pz = local[n, 0], local[n, 1], local[n, 2]
        X0 = part_R[k, 0, 0] * px + part_R[k, 0, 1] * py + part_R[k, 0, 2] * pz + part_t[k, 0]
        X1 = part_R[k, 1, 0] * px + part_R[k, 1, 1] * py + part_R[k, 1, 2] * pz + part_t[k, 1]
        X2 = part_R[k, 2, 0] * px + part_R[k, 2, 1] * py + part_R[k, 2, 2] * pz + part_t[k, 2]
        r00, r01, r02 = cam_R[c, 0, 0], cam_R[c, 0, 1], cam_R[c, 0, 2]
        r10, r11, r12 = cam_R[c, 1, 0], cam_R[c, 1, 1], cam_R[c, 1, 2]
        r20, r21, r22 = cam_R[c, 2, 0], cam_R[c, 2, 1], cam_R[c, 2, 2]
        zc = r20 * X0 + r21 * X1 + r22 * X2 + cam_t[c, 2]
        if not zc > MIN_DEPTH:
            valid[n] = False
            residual[n, 0] = residual[n, 1] = norm[n] = 0.0
            for i in range(2):
                for j in range(6):
                    B[n, i, j] = 0.0
            continue
        valid[n] = True
        iz = 1.0 / zc
        x = (r00 * X0 + r01 * X1 + r02 * X2 + cam_t[c, 0]) * iz
        y = (r10 * X0 + r11 * X1 + r12 * X2 + cam_t[c, 1]) * iz
        # rows a, b of P R = d x_n / d X_o
        a0, a1, a2 = (r00 - x * r20) * iz, (r01 - x * r21) * iz, (r02 - x * r22) * iz
        b0, b1, b2 = (r10 - y * r20) * iz, (r11 - y * r21) * iz, (r12 - y * r22) * iz
        xd, yd, dxx, cross, dyy = distort(
            x, y, dist[c, 0], dist[c, 1], dist[c, 2], dist[c, 3], dist[c, 4]
        )
        da0, da1, da2 = dxx * a0 + cross * b0, dxx * a1 + cross * b1, dxx * a2 + cross * b2
        db0, db1, db2 = cross * a0 + dyy * b0, cross * a1 + dyy * b1, cross * a2 + dyy * b2
        fx, s, cx, fy, cy = intr[c, 0], intr[c, 1], intr[c, 2], intr[c, 3], intr[c, 4]
        e0 = target[n, 0] - (fx * xd + s * yd + cx)
        e1 = target[n, 1] - (fy * yd + cy)
        residual[n, 0], residual[n, 1] = e0, e1
        norm[n] = np.sqrt(e0 * e0 + e1 * e1)
        # C rows, then B = [C | (X x c)^T] row by row
        u0, u1, u2 = fx * da0 + s * db0, fx * da1 + s * db1, fx * da2 + s * db2
        v0, v1, v2 = fy * db0, fy * db1, fy * db2
        B[n, 0, 0], B[n, 0, 1], B[n, 0, 2] = u0, u1, u2
        B[n, 0, 3] = X1 * u2 - X2 * u1
        B[n, 0, 4] = X2 * u0 - X0 * u2
        B[n, 0, 5] = X0 * u1 - X1 * u0
        B[n, 1, 0], B[n, 1, 1], B[n, 1, 2] = v0, v1, v2
        B[n, 1, 3] = X1 * v2 - X2 * v1
        B[n, 1, 4] = X2 * v0 - X0 * v2
        B[n, 1, 5] = X0 * v1 - X1 * v0


@dataclass(frozen=True)
class PointResiduals:
    """What :func:`residuals_and_blocks` returns for N points.

    ``residual = target - pi(X)`` (N, 2) [px] and its norms ``norm`` (N,);
    ``valid`` (N,) False where the point is at or behind the image plane
    (its residual, norm and B are zero); ``B = C^c W(X_o)`` (N, 2, 6)
    [px per unit twist].
    """

    residual: np.ndarray
    norm: np.ndarray
    valid: np.ndarray
    B: np.ndarray


def residuals_and_blocks(
    part_rotations: np.ndarray,
    part_translations: np.ndarray,
    part: np.ndarray,
    local: np.ndarray,
    camera: np.ndarray,
    rig: PackedRig,
    target: np.ndarray,
) -> PointResiduals:
    r"""Pixel residuals and B blocks of eq. (8) for points on posed parts.

    Args:
        part_rotations, part_translations: the parts' ``oMi`` (P, 3, 3), (P, 3).
        part: part index of each point (N,); local: the points in their
            part's frame (N, 3) [m]; camera: rig index of each point (N,).
        rig: the cameras, packed.
        target: pixels the points must project to (N, 2) [px, distorted].
    """
    n = len(local)
    out = PointResiduals(np.empty((n, 2)), np.empty(n), np.empty(n, np.bool_), np.empty((n, 2, 6)))
    _residuals_and_blocks(
        np.ascontiguousarray(part_rotations, dtype=float),
        np.ascontiguousarray(part_translations, dtype=float),
        np.ascontiguousarray(part, dtype=np.int64),
        np.ascontiguousarray(local, dtype=float),
        np.ascontiguousarray(camera, dtype=np.int64),
        rig.rotation,
        rig.translation,
        rig.intrinsics,
        rig.distortion,
        np.ascontiguousarray(target, dtype=float),
        out.residual,
        out.norm,
        out.valid,
        out.B,
    )
    return out


@numba.njit(
    (_F8_3, _I8_1, _F8_2, _F8_1, numba.boolean, _F8_3, _F8_2, _F8_3),
    cache=True,
    nogil=True,
    error_model="numpy",
)  # compiled at import (cached)
def _part_blocks(B, part, residual, weights, squared, G, b, G2):  # pragma: no cover - compiled
    for n in range(B.shape[0]):
        w = weights[n]
        if w == 0.0:
            continue
        k = part[n]
        e0, e1 = w * residual[n, 0], w * residual[n, 1]
        # o_ij = (B^T B)_ij of the point, formed once and added to G (and, weighted, to G2)
        if squared:
            w2 = w * w
            for i in range(6):
                u, v = B[n, 0, i], B[n, 1, i]
                b[k, i] += u * e0 + v * e1
                for j in range(i, 6):
                    o = u * B[n, 0, j] + v * B[n, 1, j]
                    G[k, i, j] += w * o
                    G2[k, i, j] += w2 * o
        else:
            for i in range(6):
                u, v = B[n, 0, i], B[n, 1, i]
                b[k, i] += u * e0 + v * e1
                for j in range(i, 6):
                    G[k, i, j] += w * (u * B[n, 0, j] + v * B[n, 1, j])
    for k in range(G.shape[0]):  # mirror the upper triangles
        for i in range(6):
            for j in range(i + 1, 6):
                G[k, j, i] = G[k, i, j]
                G2[k, j, i] = G2[k, i, j]


def part_blocks(
    B: np.ndarray,
    part: np.ndarray,
    residual: np.ndarray,
    weights: np.ndarray,
    n_parts: int,
    with_squared: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Per-part :math:`G_i = \sum \lambda B^\top B`, :math:`b_i = \sum \lambda B^\top r`.

    Also :math:`\sum \lambda^2 B^\top B` when ``with_squared`` (zeros otherwise).
    Shapes ``(P, 6, 6), (P, 6), (P, 6, 6)``; points may come in any order.
    """
    G = np.zeros((n_parts, 6, 6))
    b = np.zeros((n_parts, 6))
    G2 = np.zeros((n_parts, 6, 6))
    _part_blocks(
        np.ascontiguousarray(B, dtype=float),
        np.ascontiguousarray(part, dtype=np.int64),
        np.ascontiguousarray(residual, dtype=float),
        np.ascontiguousarray(weights, dtype=float),
        with_squared,
        G,
        b,
        G2,
    )
    return G, b, G2
