"""The start pose from keypoints (kctrack.fitting.start_pose, ``kctrack init``)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_body
from keypoint_cases import rig3, sides_mixed_up, standing

from kctrack.fitting.start_pose import fit_start_pose
from kctrack.keypoints.keypoint_map import named_map
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections


@pytest.mark.parametrize(
    "lying, legs, whole",
    [(False, (), ()), (True, (), ()), (False, (0,), ()), (False, (), (1,)), (False, (), (0, 1))],
)
def test_init_on_exact_keypoints_recovers_the_pose(body_cache, lying, legs, whole):
    """Also when one camera of three has the sides mixed up (``sides_mixed_up``): its sides
    are taken as the other two see them; and when two of three see the whole person
    mirrored, the body's shape outvotes them."""
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(5)
    rig = rig3()
    kmap = named_map("COCO_133", body)
    kp = kmap.on_body(body)
    for _ in range(2):
        q = standing(body, rng, lying=lying)
        if legs or whole:  # legs apart, so that their sides show
            q[body.model.joints[body.model.getJointId("hip_flexion_r")].idx_q] = 0.5
        det = simulate_detections(
            body, rig, q[None], kmap, rng, DetectorSettings(noise=0.0, missing=0, junk=0)
        )[0]
        fit = fit_start_pose(body, rig, kp, sides_mixed_up(kmap, det, legs, whole))
        err = np.linalg.norm(kp.world_points(body, fit.q) - kp.world_points(body, q), axis=1)
        assert err.max() < 1e-6
