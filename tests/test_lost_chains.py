"""A lost limb put back on its keypoints within the image (kctrack.tracking.lost_chains)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import fused_sequence, load_body

import kctrack.tracking.lost_chains as lost_chains
from kctrack.simulate.observe import observe
from kctrack.tracking.tracker import Tracker


def arm_lost_and_tracked(body, frames=12, lose_at=4):
    """The fused sequence, its displacements those of a ghost whose arm jumps 1 rad at ``lose_at``.

    The keypoints are the person's; the flow follows the ghost's arm, as real
    flow on a fast, untextured arm follows the background the body model
    covers. Returns each step's result and the arm's error [deg] per frame.
    """
    sim, kp, folders = fused_sequence(body, frames)
    shoulder = body.model.joints[body.model.getJointId("arm_flex_r")].idx_q
    ghost = sim.qs.copy()
    ghost[lose_at:, shoulder] += 1.0
    ghost = np.array([body.clip(q) for q in ghost])
    obs = observe(body, sim.rig, ghost, np.random.default_rng(3), stride=3.0, noise=0.5)
    tracker = Tracker(body, sim.rig, sim.qs[0], keypoints=kp)
    results, errors = [], []
    for f in range(frames):
        rows = obs.rows(f)
        r = tracker.step(
            f, obs.uv[rows], obs.duv[rows], obs.camera[rows], obs.weight[rows],
            keypoints=folders.detections(f + 1),
        )  # fmt: skip
        results.append(r)
        errors.append(np.degrees(abs(r.q[shoulder] - sim.qs[f + 1][shoulder])))
    return results, np.array(errors)


def test_a_lost_arm_is_refitted_in_the_same_image_and_said(body_cache):
    body = load_body(body_cache, "human")
    results, errors = arm_lost_and_tracked(body)
    said = [(f, r.reacquired) for f, r in enumerate(results) if r.reacquired]
    # the image the arm jumps to (step 3 -> image 4): its elbow and wrist, said there
    assert said == [(3, ["RElbow", "RWrist"])]
    # measured: 0.1-2.6 deg from that image on (57 deg without, below)
    assert errors[3:].max() < 4.0


def test_without_it_the_arm_stays_lost(body_cache, monkeypatch):
    monkeypatch.setattr(lost_chains, "find_lost", lambda *a, **k: None)
    body = load_body(body_cache, "human")
    results, errors = arm_lost_and_tracked(body)
    # measured: 57 deg off at the jump, 49 deg eight images later
    assert errors[3:].min() > 40.0


def test_a_single_camera_far_off_is_a_detector_mistake_not_a_lost_limb():
    from kctrack.simulate.rig import ring_rig

    rig = ring_rig(3, 3.5, np.array([0.0, 0.0, 0.8]), height=0.5)
    point = np.array([[0.1, 0.2, 1.2]])
    target = np.concatenate([cam.project(point) for cam in rig])
    residual = np.array([200.0, 5.0, 4.0])  # only camera 0 is far from the body
    found = lost_chains.find_lost(
        rig, 1, np.arange(3), np.zeros(3, np.int64), target, residual, 3.0, 30.0
    )
    assert found is None
    residual = np.array([200.0, 180.0, 4.0])  # two agreeing cameras far off: lost
    found = lost_chains.find_lost(
        rig, 1, np.arange(3), np.zeros(3, np.int64), target, residual, 3.0, 30.0
    )
    assert found is not None and list(found.lost) == [0]


@pytest.mark.parametrize("k", [0, 5])
def test_moving_coordinates_are_those_of_the_chain_above(body_cache, k):
    from kctrack.keypoints.keypoint_map import named_map

    body = load_body(body_cache, "human")
    kp = named_map("COCO_17", body).on_body(body)
    q = body.random_configuration(np.random.default_rng(k), 0.3)
    moves = lost_chains.moving_coordinates(body, kp, q)
    # a keypoint moves exactly with the coordinates whose joints support its frame,
    # less its own joint's rotation when it sits at the joint's origin
    support = body.joint_support()[kp.joint]
    assert np.all(moves <= support)
    assert np.all(moves[:, :6])  # the free-flyer moves every keypoint
