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

import numba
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
        n_cams = len(rig)
        directions = np.empty((n, 3))
        xn = np.empty((n, 2))
        corners = np.einsum("pij,pkj->pki", R, self._corners) + t[:, None, :]  # (P, 8, 3)
        boxes = np.empty((len(R), n_cams, 4))  # image rectangles (lo_x, lo_y, hi_x, hi_y)
        for c, cam in enumerate(rig):
            sel = np.flatnonzero(camera == c)
            boxes[:, c] = _image_boxes(corners, cam)
            if len(sel):
                xn[sel] = cam.undistort(pixels[sel])
                directions[sel] = cam.directions(xn[sel])
        centers = np.einsum("pij,pj->pi", R, self._centers) + t
        near = np.maximum(
            np.linalg.norm(centers[:, None, :] - eyes[None, :, :], axis=2) - self._radii[:, None],
            0.0,
        )  # (P, C): lower bound of the depth of any hit on the part, per camera
        camera = np.ascontiguousarray(camera, dtype=np.int64)
        for k in np.argsort(near.min(axis=1)):
            rays, o_k, d_k = _part_rays(
                xn, camera, boxes[k], self._bounds[k], best, eyes, directions, R[k], t[k]
            )
            if len(rays) == 0:
                continue
            prim = self._scenes[k].run(o_k, d_k)
            _keep_closer(
                rays,
                prim,
                self._first[k],
                self._normals,
                self._offsets,
                R[k],
                t[k],
                eyes,
                camera,
                directions,
                k,
                best,
                part,
                local,
            )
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


@numba.njit(cache=True, nogil=True)
def _part_rays(xn, camera, image_box, box, best, eyes, directions, R, t):  # pragma: no cover
    """Rays that can hit one part, moved into its frame (float32 for embree).

    A ray is kept when its normalised point lies in the part's image
    rectangle and the ray, in the part frame, enters the part's box (slab
    test) before the depth of the best hit so far.
    """
    n = len(xn)
    n_cams = len(eyes)
    origin = np.empty((n_cams, 3))  # camera centres in the part frame: R^T (e - t)
    for c in range(n_cams):
        for a in range(3):
            origin[c, a] = (
                R[0, a] * (eyes[c, 0] - t[0])
                + R[1, a] * (eyes[c, 1] - t[1])
                + R[2, a] * (eyes[c, 2] - t[2])
            )
    rays = np.empty(n, dtype=np.int64)
    o_k = np.empty((n, 3), dtype=np.float32)
    d_k = np.empty((n, 3), dtype=np.float32)
    m = 0
    for i in range(n):
        c = camera[i]
        x, y = xn[i, 0], xn[i, 1]
        if x < image_box[c, 0] or y < image_box[c, 1] or x > image_box[c, 2] or y > image_box[c, 3]:
            continue
        t_in, t_out = 0.0, best[i]
        d = np.empty(3)
        for a in range(3):
            d[a] = (
                R[0, a] * directions[i, 0] + R[1, a] * directions[i, 1] + R[2, a] * directions[i, 2]
            )
            if d[a] != 0.0:
                t0 = (box[0, a] - origin[c, a]) / d[a]
                t1 = (box[1, a] - origin[c, a]) / d[a]
                t_in = max(t_in, min(t0, t1))
                t_out = min(t_out, max(t0, t1))
            elif origin[c, a] < box[0, a] or origin[c, a] > box[1, a]:
                t_in = np.inf
        if t_in > t_out:  # misses the box, or enters it behind the best hit
            continue
        rays[m] = i
        for a in range(3):
            o_k[m, a] = origin[c, a]
            d_k[m, a] = d[a]
        m += 1
    return rays[:m], o_k[:m], d_k[:m]


@numba.njit(cache=True, nogil=True)
def _keep_closer(
    rays, prim, first, normals, offsets, R, t, eyes, camera, directions, k, best, part, local
):  # pragma: no cover
    """Record part ``k``'s hits closer than the best so far, on the float64 triangle plane."""
    for j in range(len(rays)):
        if prim[j] < 0:
            continue
        i = rays[j]
        tri = first + prim[j]
        e, d = eyes[camera[i]], directions[i]
        # ray in the part frame, float64
        o0 = R[0, 0] * (e[0] - t[0]) + R[1, 0] * (e[1] - t[1]) + R[2, 0] * (e[2] - t[2])
        o1 = R[0, 1] * (e[0] - t[0]) + R[1, 1] * (e[1] - t[1]) + R[2, 1] * (e[2] - t[2])
        o2 = R[0, 2] * (e[0] - t[0]) + R[1, 2] * (e[1] - t[1]) + R[2, 2] * (e[2] - t[2])
        d0 = R[0, 0] * d[0] + R[1, 0] * d[1] + R[2, 0] * d[2]
        d1 = R[0, 1] * d[0] + R[1, 1] * d[1] + R[2, 1] * d[2]
        d2 = R[0, 2] * d[0] + R[1, 2] * d[1] + R[2, 2] * d[2]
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
