"""Pixel association: which part, and which surface point, each observed pixel sees.

Each pixel's ray (undistorted with its camera's model) is cast onto the body
at a pose; the first hit over all parts wins, so occlusions between parts
and self-occlusion fall out. Every part keeps a static Embree acceleration
structure in its own joint frame ``i``; a pose only moves the parts'
instances (``oMi``) in a top-level scene (see :mod:`kctrack.association.embree4`).
Rays go to Embree 8 at a time, a camera's pixels in raster order so that
each packet's rays are neighbours. Embree works in float32: the hit point is
recomputed in float64 on the hit triangle's plane, in the part frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import pinocchio as pin

from kctrack.association import embree4
from kctrack.association.embree4 import (
    HIT_GEOM_ID,
    HIT_INST_ID,
    HIT_PRIM_ID,
    INVALID_ID,
    PACKET,
    PACKET_WORDS,
    RAY_DIR,
    RAY_FLAGS,
    RAY_ID,
    RAY_MASK,
    RAY_ORG,
    RAY_TFAR,
    RAY_TIME,
    RAY_TNEAR,
    call4,
)
from kctrack.body.body import Body
from kctrack.camera.rig import Rig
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
        meshes = [(p.mesh.vertices, p.mesh.faces) for p in body.parts]
        self._scene = embree4.InstancedScene(meshes)
        # float64 supporting planes n . x = c of every triangle, all parts concatenated,
        # as rows (n, c): a hit reads one cache line
        every = np.concatenate([np.asarray(p.mesh.triangles, dtype=float) for p in body.parts])
        normals = np.cross(every[:, 1] - every[:, 0], every[:, 2] - every[:, 0])
        self._planes = np.c_[normals, np.einsum("ti,ti->t", normals, every[:, 0])]
        self._first = np.cumsum([0] + [len(m[1]) for m in meshes])[:-1].astype(np.int64)
        self._packet = embree4.aligned_words(PACKET_WORDS)  # RTCRayHit8
        self._valid = embree4.aligned_words(PACKET).view(np.int32)

    def cast_pixels(
        self, placements: list[pin.SE3], rig: Rig, camera: np.ndarray, pixels: np.ndarray
    ) -> Hits:
        """First hits of the rays through distorted ``pixels`` (N, 2) of cameras ``camera`` (N,).

        ``camera`` holds indices into ``rig``; ``placements`` are the parts'
        ``oMi`` (see :meth:`Body.part_placements`).
        """
        n = len(pixels)
        best = np.full(n, np.inf)
        part = np.full(n, -1)
        local = np.zeros((n, 3))
        if n == 0:
            return Hits(np.zeros(0, bool), part, local, best)
        R, t = placements_arrays(placements)
        self._scene.set_placements(R, t)
        order, bounds = _camera_raster_order(rig, camera, pixels)  # neighbours share packets
        normalized = np.empty((n, 2))
        for c, cam in enumerate(rig):
            rows = order[bounds[c] : bounds[c + 1]]
            if len(rows):
                normalized[bounds[c] : bounds[c + 1]] = cam.undistort(np.take(pixels, rows, axis=0))
        if not np.isfinite(normalized).all():  # NaN pixels (or undistortion's) cast no ray
            finite = np.isfinite(normalized).all(axis=1)
            order, normalized = order[finite], normalized[finite]
            bounds = np.searchsorted(camera[order], np.arange(len(rig) + 1))
        eyes = np.array([cam.center for cam in rig])
        _cast(
            embree4.INTERSECT,
            self._scene.top,
            self._scene.arguments,
            self._packet,
            self._valid,
            normalized,
            bounds,
            np.array([cam.R for cam in rig]),
            eyes,
            np.einsum("pji,cpj->cpi", R, eyes[:, None, :] - t[None]),  # centres in part frames
            R,
            self._first,
            self._planes,
            order,
            best,
            part,
            local,
        )
        return Hits(np.isfinite(best), part, local, best)


def _camera_raster_order(
    rig: Rig, camera: np.ndarray, pixels: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rows sorted by camera, then in raster order in each image; each camera's slice bounds.

    Rows that already come in that order (as a camera's pixels usually do) are
    not sorted again.
    """
    width = max(cam.size[0] for cam in rig) + 2.0
    height = max(cam.size[1] for cam in rig) + 2.0
    keys, ordered = _raster_keys(
        np.ascontiguousarray(camera, dtype=np.int64), pixels, width, height
    )
    order = np.arange(len(keys)) if ordered else np.argsort(keys, kind="stable")
    bounds = np.searchsorted(camera[order], np.arange(len(rig) + 1))
    return order, bounds


@numba.njit(
    (numba.int64[::1], numba.float64[:, :], numba.float64, numba.float64),
    cache=True,
    nogil=True,
)  # compiled at import (cached)
def _raster_keys(camera, pixels, width, height):  # pragma: no cover - compiled
    """Sort keys (camera, row, column) of the pixels, and whether they already ascend.

    Keys are finite and clipped to the image (NaN as -1), so cameras never mix.
    """
    n = len(camera)
    keys = np.empty(n)
    ordered = True
    for i in range(n):
        u, v = pixels[i, 0], pixels[i, 1]
        u = -1.0 if np.isnan(u) else min(max(u, -1.0), width - 2.0)
        v = -1.0 if np.isnan(v) else min(max(np.rint(v), -1.0), height - 2.0)
        keys[i] = (camera[i] * height + v + 1.0) * width + u + 1.0
        if i and keys[i] < keys[i - 1]:
            ordered = False
    return keys, ordered


_F8_1, _F8_2, _F8_3 = numba.float64[::1], numba.float64[:, ::1], numba.float64[:, :, ::1]
_I8_1 = numba.int64[::1]


@numba.njit(
    (numba.uint64, numba.uint64, numba.float32[::1], numba.float32[::1], numba.int32[::1])
    + (_F8_2, _I8_1, _F8_3, _F8_2, _F8_3, _F8_3, _I8_1, _F8_2, _I8_1, _F8_1, _I8_1, _F8_2),
    cache=True,
    nogil=True,
    error_model="numpy",
)  # compiled at import (cached)
def _cast(
    intersect,
    scene,
    arguments,
    packet,
    valid,
    normalized,
    bounds,
    camera_R,
    eyes,
    origins,
    R,
    first,
    planes,
    rows,
    best,
    part,
    local,
):  # pragma: no cover - compiled
    """Every camera's rays, ``PACKET`` at a time; ray ``j`` is row ``rows[j]`` of the outputs.

    Camera ``c`` holds rays ``bounds[c]:bounds[c + 1]``, through the undistorted
    ``normalized`` image points: from ``eyes[c]`` along the unit world direction
    ``w = R_c^T (x, y, 1) / |.|``. For a hit on part ``k`` (Embree's instance
    id), the ray is redone in float64 in the part frame, from ``origins[c, k]``
    along ``R_k^T w``, onto the hit triangle's plane.
    """
    words = packet.view(np.uint32)
    w = np.empty((PACKET, 3))
    for c in range(len(bounds) - 1):
        Rc, eye = camera_R[c], eyes[c]
        for start in range(bounds[c], bounds[c + 1], PACKET):
            m = min(PACKET, bounds[c + 1] - start)
            for j in range(PACKET):
                if j >= m:
                    valid[j] = 0
                    continue
                valid[j] = -1
                x, y = normalized[start + j, 0], normalized[start + j, 1]
                norm = 0.0
                for a in range(3):
                    w[j, a] = Rc[0, a] * x + Rc[1, a] * y + Rc[2, a]
                    norm += w[j, a] * w[j, a]
                norm = np.sqrt(norm)
                for a in range(3):
                    w[j, a] /= norm
                    packet[RAY_ORG + PACKET * a + j] = eye[a]
                    packet[RAY_DIR + PACKET * a + j] = w[j, a]
                packet[RAY_TNEAR + j] = 0.0
                packet[RAY_TIME + j] = 0.0
                packet[RAY_TFAR + j] = np.inf
                words[RAY_MASK + j] = INVALID_ID  # all mask bits
                words[RAY_ID + j] = 0
                words[RAY_FLAGS + j] = 0
                words[HIT_GEOM_ID + j] = INVALID_ID
                words[HIT_INST_ID + j] = INVALID_ID
            call4(
                intersect,
                numba.uint64(valid.ctypes.data),
                scene,
                numba.uint64(packet.ctypes.data),
                numba.uint64(arguments.ctypes.data),
            )
            for j in range(m):
                if words[HIT_GEOM_ID + j] == INVALID_ID:
                    continue
                k = np.int64(words[HIT_INST_ID + j])
                tri = first[k] + np.int64(words[HIT_PRIM_ID + j])
                o, Rk = origins[c, k], R[k]
                d0 = Rk[0, 0] * w[j, 0] + Rk[1, 0] * w[j, 1] + Rk[2, 0] * w[j, 2]  # R_k^T w
                d1 = Rk[0, 1] * w[j, 0] + Rk[1, 1] * w[j, 1] + Rk[2, 1] * w[j, 2]
                d2 = Rk[0, 2] * w[j, 0] + Rk[1, 2] * w[j, 1] + Rk[2, 2] * w[j, 2]
                nrm = planes[tri]
                depth = (nrm[3] - (nrm[0] * o[0] + nrm[1] * o[1] + nrm[2] * o[2])) / (
                    nrm[0] * d0 + nrm[1] * d1 + nrm[2] * d2
                )
                r = rows[start + j]
                best[r] = depth
                part[r] = k
                local[r, 0] = o[0] + depth * d0
                local[r, 1] = o[1] + depth * d1
                local[r, 2] = o[2] + depth * d2
