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
from kctrack.camera.rig import Rig
from kctrack.io.observations import Observations
from kctrack.motion.point_velocity import placements_arrays, world_points


def displaced_pixels(
    caster: RayCaster,
    rig: Rig,
    q: np.ndarray,
    q_next: np.ndarray,
    camera: np.ndarray,
    pixels: np.ndarray,
    in_image: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Where the surface points that ``pixels`` see at ``q`` are in the images at ``q_next``.

    Each pixel's ray (cameras ``camera``, indices into ``rig``) is cast onto
    the body at ``q``; the point it hits is projected at ``q_next``. Returns
    the rows of ``pixels`` that hit the body and whose point stays in front of
    its camera (and, with ``in_image``, inside its image), and those points'
    pixels at ``q_next`` (M, 2): the exact displacements are their difference.
    """
    body = caster.body
    hits = caster.cast_pixels(body.part_placements(q), rig, camera, pixels)
    rows = np.flatnonzero(hits.hit)
    X1 = world_points(
        *placements_arrays(body.part_placements(q_next)), hits.part[rows], hits.local[rows]
    )
    keep = np.zeros(len(rows), bool)
    uv1 = np.zeros((len(rows), 2))
    for k, cam in enumerate(rig):
        sel = np.flatnonzero(camera[rows] == k)
        sel = sel[cam.in_front(X1[sel])]
        uv1[sel] = cam.project(X1[sel])
        keep[sel] = cam.in_image(uv1[sel]) if in_image else True
    return rows[keep], uv1[keep]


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
        rows, uv1 = displaced_pixels(caster, rig, qs[f], qs[f + 1], cam_idx, pixels, in_image=True)
        columns["frame"].append(np.full(len(rows), f))
        columns["camera"].append(cam_idx[rows])
        columns["uv"].append(pixels[rows])
        columns["duv"].append(uv1 - pixels[rows])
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
