"""Pixel association: which part, and which surface point, each observed pixel sees.

Each pixel's ray (undistorted with its camera's model) is cast onto the body
at a pose; the first hit over all parts wins, so occlusions between parts
and self-occlusion fall out. Every part keeps a static embree acceleration
structure (embree, through embreex) in its own joint frame; rays are moved
into the part frame (``iMo``) instead of moving meshes. Camera by camera,
parts are visited nearest first, and a ray is sent only to the parts it can
hit before its best hit so far: a cheap test first (the image of a part's box
lies inside the rectangle spanned by its eight projected corners), then an
exact one (the ray enters the box, in the part frame, before that depth).
Embree reports the triangle in float32; the hit point is then recomputed in
float64 on that triangle's plane. The per-ray loops are compiled (numba).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import pinocchio as pin
from embreex import rtcore, rtcore_scene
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
        device = rtcore.EmbreeDevice()  # one embree device for every part
        self._scenes = []
        for tri in triangles:
            scene = rtcore_scene.EmbreeScene(device)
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
        pad = 1e-9 + 1e-6 * np.abs(lo_hi).max(axis=(1, 2))  # float32 meshes: a hair wider
        self._bounds = lo_hi + pad[:, None, None] * np.array([-1.0, 1.0])[None, :, None]
        pick = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        self._corners = np.stack(
            [lo_hi[:, pick[:, a], a] for a in range(3)], axis=2
        )  # (P, 8, 3) box corners in each part frame

    def cast_pixels(
        self, placements: list[pin.SE3], rig: Rig, camera: np.ndarray, pixels: np.ndarray
    ) -> Hits:
        """First hits of the rays through distorted ``pixels`` (N, 2) of cameras ``camera`` (N,).

        ``camera`` holds indices into ``rig``; ``placements`` are the parts'
        ``oMi`` (see :meth:`Body.part_placements`). Camera by camera, parts
        are visited nearest first, and a ray goes to a part's acceleration
        structure only if it enters the part's box before its best hit so far.
        """
        n = len(pixels)
        best = np.full(n, np.inf)
        part = np.full(n, -1)
        local = np.zeros((n, 3))
        if n == 0:
            return Hits(np.zeros(0, bool), part, local, best)
        R, t = placements_arrays(placements)
        corners = np.einsum("pij,pkj->pki", R, self._corners) + t[:, None, :]  # (P, 8, 3)
        centers = np.einsum("pij,pj->pi", R, self._centers) + t
        for c, cam in enumerate(rig):
            sel = np.flatnonzero(camera == c)
            if len(sel) == 0:
                continue
            xn = cam.undistort(pixels[sel])
            directions = cam.directions(xn)
            boxes = _image_boxes(corners, cam)
            eye = cam.center
            # lower bound of the depth of any hit on each part, from its bounding sphere
            near = np.maximum(np.linalg.norm(centers - eye, axis=1) - self._radii, 0.0)
            origins = np.einsum("pji,pj->pi", R, eye - t)  # the camera centre in part frames
            best_c, part_c, local_c = best[sel], part[sel], local[sel]
            for k in np.argsort(near):  # nearest first, so that later parts are culled
                rays, d_k, o32, d32 = _part_rays(
                    xn, boxes[k], self._bounds[k], best_c, origins[k], directions, R[k]
                )
                if len(rays) == 0:
                    continue
                prim = self._scenes[k].run(o32, d32)
                _keep_closer(
                    rays,
                    np.asarray(prim, dtype=np.int32),
                    self._first[k],
                    self._normals,
                    self._offsets,
                    origins[k],
                    d_k,
                    k,
                    best_c,
                    part_c,
                    local_c,
                )
            best[sel], part[sel], local[sel] = best_c, part_c, local_c
        return Hits(np.isfinite(best), part, local, best)


def _image_boxes(corners: np.ndarray, camera: Camera) -> np.ndarray:
    """Rectangles (P, 4) holding the image of each part's box, in normalised coordinates.

    The image of a box under a pinhole lies inside the rectangle spanned by
    its projected corners; a box with a corner behind the camera gets the
    whole plane.
    """
    corners_c = corners @ camera.R.T + camera.tvec
    depth = corners_c[:, :, 2:]
    in_front = np.all(depth[:, :, 0] > MIN_DEPTH, axis=1)
    corners_n = corners_c[:, :, :2] / np.where(depth > MIN_DEPTH, depth, 1.0)
    out = np.concatenate([corners_n.min(axis=1), corners_n.max(axis=1)], axis=1)
    out[~in_front] = (-np.inf, -np.inf, np.inf, np.inf)
    return out


_F8_1, _F8_2 = numba.float64[::1], numba.float64[:, ::1]
_I8_1 = numba.int64[::1]


@numba.njit(
    (_F8_2, _F8_1, _F8_2, _F8_1, _F8_1, _F8_2, _F8_2),
    cache=True,
    nogil=True,
    error_model="numpy",
)  # compiled at import (cached)
def _part_rays(xn, image_box, box, best, origin, directions, R):  # pragma: no cover
    """One camera's rays that can hit one part: indices, part-frame directions, float32 rays.

    The float32 origins and directions are for embree. A ray is kept when its
    normalised point lies in the part's image rectangle and the ray, from
    ``origin`` along ``R^T d`` in the part frame, enters the part's box (slab
    test) before the depth of the best hit so far.
    """
    n = len(xn)
    rays = np.empty(n, dtype=np.int64)
    d_k = np.empty((n, 3))
    o32 = np.empty((n, 3), dtype=np.float32)
    d32 = np.empty((n, 3), dtype=np.float32)
    m = 0
    for i in range(n):
        x, y = xn[i, 0], xn[i, 1]
        if x < image_box[0] or y < image_box[1] or x > image_box[2] or y > image_box[3]:
            continue
        t_in, t_out = 0.0, best[i]
        for a in range(3):
            d = R[0, a] * directions[i, 0] + R[1, a] * directions[i, 1] + R[2, a] * directions[i, 2]
            d_k[m, a] = d
            if d != 0.0:
                t0 = (box[0, a] - origin[a]) / d
                t1 = (box[1, a] - origin[a]) / d
                t_in = max(t_in, min(t0, t1))
                t_out = min(t_out, max(t0, t1))
            elif origin[a] < box[0, a] or origin[a] > box[1, a]:
                t_in = np.inf
        if t_in > t_out:  # misses the box, or enters it behind the best hit
            continue
        rays[m] = i
        for a in range(3):
            o32[m, a] = origin[a]
            d32[m, a] = d_k[m, a]
        m += 1
    return rays[:m], d_k[:m], o32[:m], d32[:m]


@numba.njit(
    (_I8_1, numba.int32[::1], numba.int64, _F8_2, _F8_1, _F8_1, _F8_2)
    + (numba.int64, _F8_1, _I8_1, _F8_2),
    cache=True,
    nogil=True,
    error_model="numpy",
)
def _keep_closer(
    rays, prim, first, normals, offsets, origin, d_k, k, best, part, local
):  # pragma: no cover
    """Record part ``k``'s hits closer than the best so far, on the float64 triangle plane.

    Embree saw the rays in float32; each is redone here in float64 in the part
    frame, from ``origin`` along ``d_k`` (as :func:`_part_rays` returned them).
    """
    o0, o1, o2 = origin[0], origin[1], origin[2]
    for j in range(len(rays)):
        if prim[j] < 0:
            continue
        i = rays[j]
        tri = first + prim[j]
        d0, d1, d2 = d_k[j, 0], d_k[j, 1], d_k[j, 2]
        nrm = normals[tri]
        depth = (offsets[tri] - (nrm[0] * o0 + nrm[1] * o1 + nrm[2] * o2)) / (
            nrm[0] * d0 + nrm[1] * d1 + nrm[2] * d2
        )
        if depth < best[i]:
            best[i] = depth
            part[i] = k
            local[i, 0] = o0 + depth * d0
            local[i, 1] = o1 + depth * d1
            local[i, 2] = o2 + depth * d2
