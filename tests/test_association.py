"""First-hit association against trimesh's float64 ray-triangle reference."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from trimesh.ray.ray_triangle import RayMeshIntersector

from kctrack.association import RayCaster
from kctrack.motion.point_velocity import placements_arrays, world_points
from kctrack.simulate.rig import ring_rig


@pytest.mark.parametrize("name", ["human", "paper_chain", "panda"])
def test_first_hits_match_a_brute_force_caster(body_cache, name):
    from conftest import load_body

    body = load_body(body_cache, name)
    rng = np.random.default_rng(4)
    q = body.random_configuration(rng, scale=0.4)
    placements = body.part_placements(q)
    rig = ring_rig(3, distance=3.0, distortion=np.array([-0.15, 0.0, 0.0, 0.0, 0.0]))
    # pixels on the body (some hidden behind other parts) and pixels anywhere (most miss)
    part, local = body.sample_surface(40, 2)
    X = world_points(*placements_arrays(placements), part, local)
    camera = rng.integers(0, 3, len(X) + 300)
    pixels = np.empty((len(camera), 2))
    for c, cam in enumerate(rig):
        on_body = np.flatnonzero(camera[: len(X)] == c)
        pixels[on_body] = cam.project(X[on_body])
        anywhere = len(X) + np.flatnonzero(camera[len(X) :] == c)
        pixels[anywhere] = rng.uniform(0, cam.size, (len(anywhere), 2))

    hits = RayCaster(body).cast_pixels(placements, rig, camera, pixels)

    posed = [
        p.mesh.copy().apply_transform(M.homogeneous)
        for p, M in zip(body.parts, placements, strict=True)
    ]
    first_tri = np.cumsum([0] + [len(m.faces) for m in posed])
    reference = RayMeshIntersector(trimesh.util.concatenate(posed))
    origins = np.array([rig.cameras[c].center for c in camera])
    directions = np.empty((len(camera), 3))
    for c, cam in enumerate(rig):
        directions[camera == c] = cam.rays(pixels[camera == c])[1]
    where, ray, tri = reference.intersects_location(origins, directions, multiple_hits=False)
    ref_hit = np.zeros(len(camera), bool)
    ref_hit[ray] = True
    ref_part = np.searchsorted(first_tri, tri, side="right") - 1

    agree = hits.hit == ref_hit
    assert agree.mean() > 0.99  # rays grazing a silhouette may differ in float32
    assert ref_hit.sum() > 0.3 * len(X) and (~ref_hit).sum() > 50  # both kinds occur
    both = hits.hit[ray]
    same_part = hits.part[ray][both] == ref_part[both]
    assert same_part.mean() > 0.99  # where parts interpenetrate, first hits are ties
    got = world_points(*placements_arrays(placements), hits.part[ray], hits.local[ray])
    np.testing.assert_allclose(got[both][same_part], where[both][same_part], atol=1e-6)
