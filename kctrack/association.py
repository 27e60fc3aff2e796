"""Pixel association: which part, and which surface point, each observed pixel sees.

Each pixel's ray (undistorted with its camera's model) is cast onto the body
at a pose; the first hit over all parts wins, so occlusions between parts
and self-occlusion fall out. Every part keeps a static embree acceleration
structure in its own joint frame; rays are moved into the part frame
(``iMo``) instead of moving meshes. A bounding-sphere test first sends each
ray only to the parts it can hit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import trimesh

from kctrack.body.body import Body

try:  # embree through embreex when available, trimesh's own caster otherwise
    from trimesh.ray.ray_pyembree import RayMeshIntersector
except ImportError:  # pragma: no cover - depends on the platform's wheels
    from trimesh.ray.ray_triangle import RayMeshIntersector


@dataclass(frozen=True)
class Hits:
    """First hits of rays: mask (N,), part index (N,), point in part frame (N, 3), depth (N,).

    Entries where ``hit`` is False are meaningless (part -1).
    """

    hit: np.ndarray
    part: np.ndarray
    local: np.ndarray
    depth: np.ndarray


class RayCaster:
    """First-hit ray casting onto a :class:`~kctrack.body.Body` at any pose."""

    def __init__(self, body: Body) -> None:
        self.body = body
        self._meshes: list[trimesh.Trimesh] = [p.mesh for p in body.parts]
        self._casters = [RayMeshIntersector(m) for m in self._meshes]
        for caster in self._casters:  # build the acceleration structures now, not mid-run
            caster.intersects_id(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))
        self._triangles = [np.asarray(m.triangles, dtype=float) for m in self._meshes]
        self._centers = np.array([p.center for p in body.parts])
        self._radii = np.array([p.radius for p in body.parts])

    def cast(
        self, placements: list[pin.SE3], origin: np.ndarray, directions: np.ndarray
    ) -> Hits:
        """Cast rays from ``origin`` (3,) along unit ``directions`` (N, 3), world frame.

        ``placements`` are the parts' ``oMi`` (see :meth:`Body.part_placements`).
        """
        n = len(directions)
        best = np.full(n, np.inf)
        part = np.full(n, -1)
        local = np.zeros((n, 3))
        if n == 0:
            return Hits(np.zeros(0, bool), part, local, best)
        R = np.array([M.rotation for M in placements])
        t = np.array([M.translation for M in placements])
        centers = np.einsum("pij,pj->pi", R, self._centers) + t
        to_c = centers - origin  # (P, 3)
        along = directions @ to_c.T  # (N, P)
        miss2 = np.einsum("pi,pi->p", to_c, to_c)[None, :] - along**2
        candidate = (miss2 <= self._radii**2) & (along + self._radii > 0)
        for k in np.flatnonzero(candidate.any(axis=0)):
            rays = np.flatnonzero(candidate[:, k])
            o_local = R[k].T @ (origin - t[k])
            d_local = directions[rays] @ R[k]  # R^T d, row-wise
            tri, idx = self._casters[k].intersects_id(
                np.broadcast_to(o_local, d_local.shape), d_local, multiple_hits=False
            )
            if len(idx) == 0:
                continue
            rays_hit = rays[idx]
            depth, point = _exact_hit(self._triangles[k][tri], o_local, d_local[idx])
            closer = depth < best[rays_hit]
            rays_hit = rays_hit[closer]
            best[rays_hit] = depth[closer]
            part[rays_hit] = k
            local[rays_hit] = point[closer]
        return Hits(np.isfinite(best), part, local, best)


def _exact_hit(
    triangles: np.ndarray, origin: np.ndarray, directions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Ray-plane intersection in float64 with the triangles embree reported (float32)."""
    v0 = triangles[:, 0]
    normal = np.cross(triangles[:, 1] - v0, triangles[:, 2] - v0)
    depth = np.einsum("ni,ni->n", normal, v0 - origin) / np.einsum("ni,ni->n", normal, directions)
    return depth, origin + depth[:, None] * directions
