"""Camera rigs for simulation: cameras on a ring looking at the body."""

from __future__ import annotations

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.camera import Camera
from kctrack.camera.rig import Rig


def ring_rig(
    n_cameras: int = 3,
    distance: float = 3.0,
    target: np.ndarray | None = None,
    height: float = 0.3,
    size: tuple[float, float] = (640.0, 480.0),
    focal: float = 800.0,
    distortion: np.ndarray | None = None,
    start_angle: float = 0.0,
) -> Rig:
    """``n_cameras`` evenly spaced on a horizontal circle of radius ``distance`` [m].

    Every camera looks at ``target`` (default the origin) from ``height`` [m]
    above it, with image ``size`` [px], focal length ``focal`` [px] and OpenCV
    ``distortion`` (k1, k2, p1, p2[, k3]).
    """
    if n_cameras < 1:
        raise ValueError("a rig needs at least one camera")
    target = np.zeros(3) if target is None else np.asarray(target, float)
    cameras = []
    for k in range(n_cameras):
        a = start_angle + 2 * np.pi * k / n_cameras
        eye = target + np.array([distance * np.cos(a), distance * np.sin(a), height])
        cameras.append(
            Camera.look_at(f"cam{k + 1}", eye, target, size, focal, distortion=distortion)
        )
    return Rig(cameras)


def body_center(body: Body, q: np.ndarray) -> np.ndarray:
    """Centre of the axis-aligned world box around the posed body's meshes [m]."""
    corners = []
    for part, oMi in zip(body.parts, body.part_placements(q), strict=True):
        lo, hi = part.mesh.bounds
        box = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        corners.append(box @ oMi.rotation.T + oMi.translation)
    every = np.concatenate(corners)
    return 0.5 * (every.min(axis=0) + every.max(axis=0))


def lowest_heights(body: Body, qs: np.ndarray, parts: list[int] | None = None) -> np.ndarray:
    """Per pose of ``qs``, the lowest world z [m] of the convex hulls of ``parts`` (default all)."""
    parts = list(range(len(body.parts))) if parts is None else parts
    hulls = [np.asarray(body.parts[k].mesh.convex_hull.vertices) for k in parts]
    out = np.empty(len(qs))
    for i, q in enumerate(qs):
        placements = body.part_placements(q)
        out[i] = min(
            float((v @ placements[k].rotation.T + placements[k].translation)[:, 2].min())
            for k, v in zip(parts, hulls, strict=True)
        )
    return out


def on_the_floor(body: Body, qs: np.ndarray, rig: Rig) -> tuple[np.ndarray, Rig]:
    """``qs`` and ``rig`` raised together so that the body's lowest point over ``qs`` is at z = 0.

    The world moves, not the scene: every image stays as it was, and the
    calibration's z = 0 becomes the floor the body stands on, as a
    calibration board on the floor makes it (a free-flyer base; a fixed base
    is returned as it is).
    """
    if body.fixed_base:
        return qs, rig
    up = np.array([0.0, 0.0, -float(lowest_heights(body, qs).min())])
    raised = qs.copy()
    raised[:, :3] += up
    cameras = [
        Camera(c.name, c.size, c.matrix, c.distortion, c.rvec.copy(), c.tvec - c.R @ up)
        for c in rig
    ]
    return raised, Rig(cameras)
