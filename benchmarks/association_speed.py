"""Per-frame association time: kctrack's RayCaster against trimesh's embree ray caster.

Case (issue 3): example-robot-data's 42-DoF human, 3 cameras (640x480,
f = 800 px, 3 m away), about 8,000 surface pixels per frame. kctrack keeps
one static Embree BVH per part and only moves the parts' instances, casting
8 rays at a time. The alternative a user would otherwise write: pose every
part's mesh, concatenate them, build trimesh's embree-backed
``RayMeshIntersector`` on the result and ask for the first hits
(``intersects_id``), every frame. Both get the same undistorted rays; each
frame's time is the fastest of ``--repeats`` passes, interleaved, and the
hits are compared.

    python benchmarks/association_speed.py [--frames 10] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import trimesh
from human_case import human_case  # benchmarks/, the script's folder
from trimesh.ray.ray_pyembree import RayMeshIntersector

from kctrack import Body
from kctrack.association import RayCaster
from kctrack.camera.rig import Rig
from kctrack.motion.point_velocity import placements_arrays, world_points


def trimesh_first_hits(
    body: Body, placements: list, rig: Rig, camera: np.ndarray, pixels: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Part index (-1 for a miss) and world point of each pixel's first hit, via trimesh."""
    posed = [
        p.mesh.copy().apply_transform(M.homogeneous)
        for p, M in zip(body.parts, placements, strict=True)
    ]
    first_tri = np.cumsum([0] + [len(m.faces) for m in posed])
    caster = RayMeshIntersector(trimesh.util.concatenate(posed))
    origins = np.empty((len(pixels), 3))
    directions = np.empty((len(pixels), 3))
    for c, cam in enumerate(rig):
        sel = camera == c
        origins[sel], directions[sel] = cam.rays(pixels[sel])
    tri, ray, where = caster.intersects_id(
        origins, directions, multiple_hits=False, return_locations=True
    )
    part = np.full(len(pixels), -1)
    part[ray] = np.searchsorted(first_tri, tri, side="right") - 1
    points = np.full((len(pixels), 3), np.nan)
    points[ray] = where
    return part, points


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    body, sim = human_case(args.frames)
    obs = sim.observations
    caster = RayCaster(body)
    ours = np.full((args.repeats, args.frames), np.inf)
    theirs = np.full((args.repeats, args.frames), np.inf)
    same_part, gap = [], []
    for p in range(args.repeats):
        for f in range(args.frames):
            rows = obs.rows(f)
            uv, camera = obs.uv[rows], obs.camera[rows]
            placements = body.part_placements(sim.qs[f])
            t0 = time.perf_counter()
            hits = caster.cast_pixels(placements, sim.rig, camera, uv)
            ours[p, f] = time.perf_counter() - t0
            t0 = time.perf_counter()
            part, points = trimesh_first_hits(body, placements, sim.rig, camera, uv)
            theirs[p, f] = time.perf_counter() - t0
            if p == 0:
                both = hits.hit & (part >= 0)
                same_part.append(np.mean(hits.part[both] == part[both]))
                X = world_points(*placements_arrays(placements), hits.part, hits.local)
                agree = both & (hits.part == part)
                gap.append(np.abs(X[agree] - points[agree]).max())
    a = np.median(ours.min(axis=0)) * 1e3
    b = np.median(theirs.min(axis=0)) * 1e3
    print(
        f"kctrack RayCaster.cast_pixels: median {a:.1f} ms/frame over {args.frames} frames, "
        f"{len(obs.uv) // args.frames} pixels/frame (fastest of {args.repeats} passes)"
    )
    print(
        f"trimesh RayMeshIntersector (embree; posed, concatenated and built every frame): "
        f"median {b:.1f} ms/frame; ratio {b / a:.1f}x"
    )
    print(
        f"same first part on {100 * min(same_part):.2f} % of the pixels both hit (worst frame); "
        f"hit points agree to {max(gap):.1e} m where the parts agree"
    )


if __name__ == "__main__":
    main()
