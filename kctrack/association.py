"""Pixel association: which part, and which surface point, each observed pixel sees.

Each pixel's ray (undistorted with its camera's model) is cast onto the body
at a pose; the first hit over all parts wins, so occlusions between parts
and self-occlusion fall out. Every part keeps a static embree acceleration
structure (embree, through embreex) in its own joint frame; rays are moved
into the part frame (``iMo``) instead of moving meshes. Each ray is first
sent only to the parts it can hit: the image of a part's bounding box (in the
part frame) lies inside the rectangle spanned by its eight projected corners,
so a comparison in undistorted normalised coordinates culls the rest. Embree
reports the triangle in float32; the hit point is then recomputed in float64
on that triangle's plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from kctrack.body.body import Body
from kctrack.camera.calibration import Rig
from kctrack.camera.camera import MIN_DEPTH, Camera
from kctrack.motion.point_velocity import placements_arrays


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
        triangles = [np.asarray(p.mesh.triangles, dtype=float) for p in body.parts]
        self._scenes = []
        for tri in triangles:
            scene = rtcore_scene.EmbreeScene()
            TriangleMesh(scene, tri.astype(np.float32))
            self._scenes.append(scene)
        # float64 supporting planes n . x = c of every triangle, all parts concatenated
        every = np.concatenate(triangles)
        self._normals = np.cross(every[:, 1] - every[:, 0], every[:, 2] - every[:, 0])
        self._offsets = np.einsum("ti,ti->t", self._normals, every[:, 0])
        self._first = np.cumsum([0] + [len(tri) for tri in triangles])[:-1]
        self._centers = np.array([p.center for p in body.parts])  # bounding spheres, part frame
        self._radii = np.array([p.radius for p in body.parts])
        lo_hi = np.array([p.mesh.bounds for p in body.parts])  # (P, 2, 3)
        pick = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        self._corners = np.stack(
            [lo_hi[:, pick[:, a], a] for a in range(3)], axis=2
        )  # (P, 8, 3) box corners in each part frame

    def cast_pixels(
        self, placements: list[pin.SE3], rig: Rig, camera: np.ndarray, pixels: np.ndarray
    ) -> Hits:
        """First hits of the rays through distorted ``pixels`` (N, 2) of cameras ``camera`` (N,).

        ``camera`` holds indices into ``rig``; ``placements`` are the parts'
        ``oMi`` (see :meth:`Body.part_placements`). All cameras' rays go to a
        part's acceleration structure in one call; parts are visited nearest
        first, and a ray already stopped before a part's bounding sphere
        begins is not sent to that part.
        """
        n = len(pixels)
        best = np.full(n, np.inf)
        part = np.full(n, -1)
        local = np.zeros((n, 3))
        if n == 0:
            return Hits(np.zeros(0, bool), part, local, best)
        R, t = placements_arrays(placements)
        eyes = np.array([cam.center for cam in rig])  # (C, 3) ray origins
        origins = eyes[camera]
        directions = np.empty((n, 3))
        candidate = np.zeros((len(R), n), bool)
        corners = np.einsum("pij,pkj->pki", R, self._corners) + t[:, None, :]  # (P, 8, 3)
        for c, cam in enumerate(rig):
            sel = np.flatnonzero(camera == c)
            if len(sel) == 0:
                continue
            xn = cam.undistort(pixels[sel])
            directions[sel] = cam.directions(xn)
            candidate[:, sel] = _image_box_test(corners, cam, xn)
        centers = np.einsum("pij,pj->pi", R, self._centers) + t
        near = np.maximum(
            np.linalg.norm(centers[:, None, :] - eyes[None, :, :], axis=2) - self._radii[:, None],
            0.0,
        )  # (P, C): lower bound of the depth of any hit on the part, per camera
        for k in np.argsort(near.min(axis=1)):
            rays = np.flatnonzero(candidate[k] & (best > near[k, camera]))
            if len(rays) == 0:
                continue
            d_k = directions[rays] @ R[k]  # iMo: R^T d, row-wise
            o_k = (origins[rays] - t[k]) @ R[k]
            prim = self._scenes[k].run(o_k.astype(np.float32), d_k.astype(np.float32))
            hit = prim >= 0
            if not hit.any():
                continue
            tri = self._first[k] + prim[hit]
            normal = self._normals[tri]
            depth = (self._offsets[tri] - np.einsum("ni,ni->n", normal, o_k[hit])) / np.einsum(
                "ni,ni->n", normal, d_k[hit]
            )
            rays_hit = rays[hit]
            closer = depth < best[rays_hit]
            best[rays_hit[closer]] = depth[closer]
            part[rays_hit[closer]] = k
        hit = np.isfinite(best)
        # the hit point, on the float64 plane of the triangle embree reported
        w = np.flatnonzero(hit)
        p_w = origins[w] + best[w, None] * directions[w] - t[part[w]]
        local[w] = np.einsum("nj,nji->ni", p_w, R[part[w]])
        return Hits(hit, part, local, best)


def _image_box_test(corners: np.ndarray, camera: Camera, xn: np.ndarray) -> np.ndarray:
    """Mask (P, N): whether the ray of normalised point ``xn[n]`` can hit part p's box.

    The image of a box under a pinhole lies inside the rectangle spanned by
    its projected corners; a box with a corner behind the camera is kept.
    """
    corners_c = corners @ camera.R.T + camera.tvec
    depth = corners_c[:, :, 2:]
    in_front = np.all(depth[:, :, 0] > MIN_DEPTH, axis=1)
    corners_n = corners_c[:, :, :2] / np.where(depth > MIN_DEPTH, depth, 1.0)
    lo, hi = corners_n.min(axis=1), corners_n.max(axis=1)  # (P, 2)
    inside = (
        (xn[None, :, 0] >= lo[:, None, 0])
        & (xn[None, :, 0] <= hi[:, None, 0])
        & (xn[None, :, 1] >= lo[:, None, 1])
        & (xn[None, :, 1] <= hi[:, None, 1])
    )
    inside[~in_front] = True
    return inside
