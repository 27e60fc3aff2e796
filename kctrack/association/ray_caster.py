"""Pixel association: which part, and which surface point, each observed pixel sees.

Each pixel's ray (undistorted with its camera's model) is cast onto the body
at a pose; the first hit over all parts wins, so occlusions between parts
and self-occlusion fall out. Every part keeps a static Embree acceleration
structure in its own joint frame ``i``; a pose only moves the parts'
instances (``oMi``) in a top-level scene (see :mod:`kctrack.association.embree4`).
Rays go to Embree 16 at a time, a camera's pixels in raster order so that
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
from kctrack.camera.calibration import Rig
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
        # float64 supporting planes n . x = c of every triangle, all parts concatenated
        every = np.concatenate([np.asarray(p.mesh.triangles, dtype=float) for p in body.parts])
        self._normals = np.cross(every[:, 1] - every[:, 0], every[:, 2] - every[:, 0])
        self._offsets = np.einsum("ti,ti->t", self._normals, every[:, 0])
        self._first = np.cumsum([0] + [len(m[1]) for m in meshes])[:-1].astype(np.int64)
        self._packet = embree4.aligned_words(PACKET_WORDS)  # RTCRayHit16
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
        for c, cam in enumerate(rig):
            sel = np.flatnonzero(camera == c)
            if len(sel) == 0:
                continue
            uv = pixels[sel]
            raster = np.rint(uv[:, 1]) * (cam.size[0] + 1.0) + uv[:, 0]
            sel = sel[np.argsort(raster, kind="stable")]  # neighbours share packets
            eye = cam.center
            _cast(
                embree4.INTERSECT16,
                self._scene.top,
                self._scene.arguments,
                self._packet,
                self._valid,
                cam.directions(cam.undistort(pixels[sel])),
                eye,
                np.einsum("pji,pj->pi", R, eye - t),  # the camera centre in part frames
                R,
                self._first,
                self._normals,
                self._offsets,
                sel,
                best,
                part,
                local,
            )
        return Hits(np.isfinite(best), part, local, best)


_F8_1, _F8_2, _F8_3 = numba.float64[::1], numba.float64[:, ::1], numba.float64[:, :, ::1]
_I8_1 = numba.int64[::1]


@numba.njit(
    (numba.uint64, numba.uint64, numba.float32[::1], numba.float32[::1], numba.int32[::1])
    + (_F8_2, _F8_1, _F8_2, _F8_3, _I8_1, _F8_2, _F8_1, _I8_1, _F8_1, _I8_1, _F8_2),
    cache=True,
    nogil=True,
    error_model="numpy",
)  # compiled at import (cached)
def _cast(
    intersect16,
    scene,
    arguments,
    packet,
    valid,
    directions,
    eye,
    origins,
    R,
    first,
    normals,
    offsets,
    rows,
    best,
    part,
    local,
):  # pragma: no cover - compiled
    """One camera's rays from ``eye`` along unit world ``directions``, 16 at a time.

    Ray ``j`` is row ``rows[j]`` of the outputs. For a hit on part ``k``
    (Embree's instance id), the ray is redone in float64 in the part frame,
    from ``origins[k]`` along ``R[k]^T d``, onto the hit triangle's plane.
    """
    words = packet.view(np.uint32)
    n = len(directions)
    for start in range(0, n, PACKET):
        m = min(PACKET, n - start)
        for j in range(PACKET):
            if j >= m:
                valid[j] = 0
                continue
            valid[j] = -1
            for a in range(3):
                packet[RAY_ORG + PACKET * a + j] = eye[a]
                packet[RAY_DIR + PACKET * a + j] = directions[start + j, a]
            packet[RAY_TNEAR + j] = 0.0
            packet[RAY_TIME + j] = 0.0
            packet[RAY_TFAR + j] = np.inf
            words[RAY_MASK + j] = INVALID_ID  # all mask bits
            words[RAY_ID + j] = 0
            words[RAY_FLAGS + j] = 0
            words[HIT_GEOM_ID + j] = INVALID_ID
            words[HIT_INST_ID + j] = INVALID_ID
        call4(
            intersect16,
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
            o, Rk, w = origins[k], R[k], directions[start + j]
            d0 = Rk[0, 0] * w[0] + Rk[1, 0] * w[1] + Rk[2, 0] * w[2]  # R_k^T w
            d1 = Rk[0, 1] * w[0] + Rk[1, 1] * w[1] + Rk[2, 1] * w[2]
            d2 = Rk[0, 2] * w[0] + Rk[1, 2] * w[1] + Rk[2, 2] * w[2]
            nrm = normals[tri]
            depth = (offsets[tri] - (nrm[0] * o[0] + nrm[1] * o[1] + nrm[2] * o[2])) / (
                nrm[0] * d0 + nrm[1] * d1 + nrm[2] * d2
            )
            r = rows[start + j]
            best[r] = depth
            part[r] = k
            local[r, 0] = o[0] + depth * d0
            local[r, 1] = o[1] + depth * d1
            local[r, 2] = o[2] + depth * d2
