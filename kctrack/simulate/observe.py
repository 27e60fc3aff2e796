"""Synthetic observations: the pixels a rig sees of a moving body and their displacements.

For each frame and camera, rays through a jittered pixel grid are cast onto
the posed body (so occlusions between parts and self-occlusion decide
visibility); each hit point is projected at the next frame's pose to give
its displacement. Points leaving the image or going behind the camera are
dropped.
"""

from __future__ import annotations

import numpy as np

from kctrack.association import RayCaster
from kctrack.body.body import Body
from kctrack.camera.calibration import Rig
from kctrack.motion.point_velocity import placements_arrays, world_points
from kctrack.observations import Observations


def observe(
    body: Body,
    rig: Rig,
    qs: np.ndarray,
    rng: np.random.Generator,
    stride: float = 4.0,
    noise: float = 0.0,
    outlier_fraction: float = 0.0,
    outlier_range: float = 20.0,
) -> Observations:
    """Observations of frames ``0 .. len(qs) - 2`` (each needs the next pose).

    Args:
        stride: spacing of the pixel grid [px]; smaller is denser.
        noise: standard deviation of Gaussian noise added to du, dv [px].
        outlier_fraction: share of rows whose displacement is replaced by junk,
            uniform in [-outlier_range, outlier_range] px per axis.
    """
    caster = RayCaster(body)
    columns: dict[str, list[np.ndarray]] = {k: [] for k in ("frame", "camera", "uv", "duv")}
    for f in range(len(qs) - 1):
        now = [M.copy() for M in body.part_placements(qs[f])]
        later = placements_arrays(body.part_placements(qs[f + 1]))  # copied into arrays
        grids = []
        for cam in rig:
            w, h = cam.size
            off = rng.uniform(0, stride, 2)
            u, v = np.meshgrid(
                np.arange(off[0] - 0.5, w - 0.5, stride), np.arange(off[1] - 0.5, h - 0.5, stride)
            )
            grids.append(np.column_stack([u.ravel(), v.ravel()]))
        cam_idx = np.concatenate([np.full(len(g), k) for k, g in enumerate(grids)])
        pixels = np.concatenate(grids)
        hits = caster.cast_pixels(now, rig, cam_idx, pixels)
        X1 = world_points(*later, hits.part[hits.hit], hits.local[hits.hit])
        uv, cam_idx = pixels[hits.hit], cam_idx[hits.hit]
        for k, cam in enumerate(rig):
            sel = cam_idx == k
            uv_k, X1_k = uv[sel], X1[sel]
            front = cam.in_front(X1_k)
            uv_k, X1_k = uv_k[front], X1_k[front]
            uv1 = cam.project(X1_k)
            keep = cam.in_image(uv1)
            columns["frame"].append(np.full(np.count_nonzero(keep), f))
            columns["camera"].append(np.full(np.count_nonzero(keep), k))
            columns["uv"].append(uv_k[keep])
            columns["duv"].append(uv1[keep] - uv_k[keep])
    frame = np.concatenate(columns["frame"]) if columns["frame"] else np.zeros(0, int)
    uv = np.concatenate(columns["uv"]) if columns["uv"] else np.zeros((0, 2))
    duv = np.concatenate(columns["duv"]) if columns["duv"] else np.zeros((0, 2))
    camera = np.concatenate(columns["camera"]) if columns["camera"] else np.zeros(0, int)
    if noise > 0:
        duv = duv + rng.normal(0.0, noise, duv.shape)
    if outlier_fraction > 0:
        bad = rng.random(len(duv)) < outlier_fraction
        duv[bad] = rng.uniform(-outlier_range, outlier_range, (np.count_nonzero(bad), 2))
    return Observations(frame, camera, uv, duv, np.ones(len(frame)), rig.names)
