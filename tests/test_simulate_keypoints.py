"""The simulated detector (kctrack.simulate.keypoints): what it gets wrong, as told."""

from __future__ import annotations

import numpy as np
from conftest import load_body
from keypoint_cases import rig3, standing

from kctrack.keypoints.keypoint_map import named_map
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections


def test_a_detector_that_swaps_sides_swaps_the_legs_or_the_whole_person(body_cache):
    body = load_body(body_cache, "human")
    rig = rig3()
    q = standing(body, np.random.default_rng(4), yaw=0.3)
    kmap = named_map("HALPE_26", body)
    world = kmap.on_body(body).world_points(body, q)
    settings = DetectorSettings(noise=0.0, missing=0, junk=0, swap=1.0, distractor=False)
    frames = simulate_detections(body, rig, np.repeat(q[None], 8, 0), kmap,
                                 np.random.default_rng(0), settings)  # fmt: skip
    name = {n: k for k, n in enumerate(kmap.names)}
    kinds = set()
    for det in frames:
        for c, cam in enumerate(rig):
            uv = cam.project(world)
            got = det[c][0, kmap.indices, :2]
            np.testing.assert_allclose(got[name["LKnee"]], uv[name["RKnee"]], atol=1e-9)
            np.testing.assert_allclose(got[name["Nose"]], uv[name["Nose"]], atol=1e-9)
            whole = np.allclose(got[name["LWrist"]], uv[name["RWrist"]], atol=1e-9)
            assert whole or np.allclose(got[name["LWrist"]], uv[name["LWrist"]], atol=1e-9)
            kinds.add(whole)
    assert kinds == {True, False}  # both kinds over 24 views
