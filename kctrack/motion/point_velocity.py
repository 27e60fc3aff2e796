r"""Linear 3D velocity of surface points: the W, E and M blocks of eqs. (3)-(6).

A surface point ``p`` fixed in part ``i`` moves with the part's spatial
twist. Pinocchio's WORLD-frame joint Jacobian :math:`J_i(q)` (6 x nv) maps
the tangent velocity to that twist :math:`[v_o; \omega]` (linear velocity of
the point at the world origin, then angular velocity), so

.. math::

    \dot X_o = W(X_o)\, J_i(q)\, \dot q, \qquad W(X_o) = [\, I_3 \mid -[X_o]_\times \,]

which is eq. (6), :math:`\dot X = M \phi` with :math:`M = [W\ E]`: the base
columns of :math:`W J_i` are the paper's W block (eq. 3, up to the base
frame), the joint columns its E block (eq. 5).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def skew(v: np.ndarray) -> np.ndarray:
    r"""Cross-product matrices :math:`[v]_\times`, ``(N, 3) -> (N, 3, 3)``."""
    out = np.zeros((len(v), 3, 3))
    out[:, 0, 1], out[:, 0, 2] = -v[:, 2], v[:, 1]
    out[:, 1, 0], out[:, 1, 2] = v[:, 2], -v[:, 0]
    out[:, 2, 0], out[:, 2, 1] = -v[:, 1], v[:, 0]
    return out


def w_block(points_o: np.ndarray) -> np.ndarray:
    r"""W(q) of eq. (3): :math:`[I_3 \mid -[X_o]_\times]`, ``(N, 3) -> (N, 3, 6)``.

    Maps a spatial twist (world frame, linear part at the world origin) to
    the velocity of the world point ``X_o``.
    """
    out = np.empty((len(points_o), 3, 6))
    out[:, :, :3] = np.eye(3)
    out[:, :, 3:] = -skew(points_o)
    return out


def placements_arrays(placements: list[pin.SE3]) -> tuple[np.ndarray, np.ndarray]:
    """Rotations ``(P, 3, 3)`` and translations ``(P, 3)`` of a list of ``oMi``."""
    H = np.array([M.homogeneous for M in placements]).reshape(-1, 4, 4)  # one copy per part
    return np.ascontiguousarray(H[:, :3, :3]), np.ascontiguousarray(H[:, :3, 3])


def world_points(
    rotations: np.ndarray, translations: np.ndarray, part: np.ndarray, local: np.ndarray
) -> np.ndarray:
    r""":math:`X_o = {}^oM_i\, p_i` for points ``local`` (N, 3) in parts ``part`` (N,).

    One matrix product per part when ``part`` is sorted (the tracker sorts it).
    """
    if len(part) and np.all(np.diff(part) >= 0):
        out = np.empty_like(local)
        starts = np.searchsorted(part, np.arange(len(rotations) + 1))
        for k in np.flatnonzero(np.diff(starts)):
            seg = slice(starts[k], starts[k + 1])
            out[seg] = local[seg] @ rotations[k].T + translations[k]
        return out
    return np.einsum("nij,nj->ni", rotations[part], local) + translations[part]


def point_jacobian(
    points_o: np.ndarray, part: np.ndarray, part_jacobians: np.ndarray
) -> np.ndarray:
    """M of eq. (6) for every point: ``(N, 3, nv)`` = W(X_o) J_part.

    ``part_jacobians`` holds the WORLD-frame joint Jacobians ``(P, 6, nv)``
    (see :meth:`kctrack.body.Body.part_jacobians`).
    """
    return np.einsum("nij,njk->nik", w_block(points_o), part_jacobians[part])
