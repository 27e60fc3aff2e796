"""Keypoints the body hides from a camera, and the weight their detections keep.

Also the two priors that decide what keypoints hardly see on a real person:
the spine held nearer neutral, and left and right landmark offsets mirrored.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_body

from kctrack.camera.camera import Camera
from kctrack.camera.rig import Rig
from kctrack.fitting.landmarks import mirror_difference
from kctrack.keypoints.keypoint_map import named_map
from kctrack.keypoints.visibility import HIDDEN_DEPTH, KeypointVisibility, own_parts
from kctrack.solver.terms.rest_pose import REST_STD, SPINE_STD, rest_stds


def _arms_forward(body):
    """Neutral with both arms held forward, level, so that they hide no hip from the side."""
    q = body.neutral()
    for name in ("arm_flex_l", "arm_flex_r"):
        q[body.model.joints[body.model.getJointId(name)].idx_q] = 1.5
    return q


def _rig_around(body, q) -> Rig:
    """Cameras 4 m off: the pelvis's left side (+y) and front (+x), ahead of the right hand."""
    centre = body.part_placements(q)[0].translation
    left = Camera.look_at("left", centre + [0.0, 4.0, 0.0], centre)
    front = Camera.look_at("front", centre + [4.0, 0.0, 0.0], centre)
    wrist = np.array([body.model.getJointId("wrist_flex_r")])
    hand = body.joint_placements(wrist, body.scratch(q))[0].translation
    ahead = Camera.look_at("ahead", hand + [4.0, 0.0, 0.0], hand)  # along the forearm
    return Rig([left, front, ahead])


def test_the_far_hip_seen_from_the_side_is_hidden_and_no_joint_by_its_own_segment(body_cache):
    body = load_body(body_cache, "human")
    kp = named_map("BODY_25B", body).on_body(body)
    q = _arms_forward(body)
    rig = _rig_around(body, q)
    vis = KeypointVisibility(body, rig, kp)
    b, w = vis.depths(*vis.at(q)), vis.weights(*vis.at(q))
    names = list(kp.map.names)
    left, front, ahead = 0, 1, 2
    # from the left side the right hip lies behind the pelvis and the left thigh: tens of cm
    assert b[left, names.index("RHip")] > 3 * HIDDEN_DEPTH and w[left, names.index("RHip")] < 0.1
    # the near hip keeps its say; from the front both hips keep most of it (a hip centre
    # lies a few cm deeper in the pelvis seen from the front than from its own side)
    assert w[left, names.index("LHip")] > 0.95
    assert w[front, names.index("RHip")] > 0.5 and w[front, names.index("LHip")] > 0.5
    # the right knee and ankle are behind the left leg from the left, not from the front
    for name in ("RKnee", "RAnkle"):
        assert w[left, names.index(name)] < 0.1 and w[front, names.index(name)] == 1.0
    # seen along the forearm from ahead of the hand, the wrist is inside its own hand and
    # forearm only: nothing hides it
    assert b[ahead, names.index("RWrist")] == 0.0
    # the left arm hanging beside the left hip, the hand over it, hides it from the left (the
    # zero pose, OpenSim's, holds the upper arm 8 deg forward and 8 deg in, the trunk leaning
    # back 4.6 deg: here the arm hangs in the frontal plane, 4 deg forward of the vertical)
    q = body.neutral()
    for joint, value in (("arm_flex_l", -0.07), ("arm_add_l", -0.135)):
        q[body.model.idx_qs[body.model.getJointId(joint)]] = value
    assert vis.weights(*vis.at(q))[left, names.index("LHip")] < 0.5
    # the weight is the Cauchy fall-off of the depth
    np.testing.assert_allclose(w, 1.0 / (1.0 + (b / HIDDEN_DEPTH) ** 2))


def test_a_hidden_detection_keeps_its_weight_while_fewer_than_two_cameras_see_it(body_cache):
    body = load_body(body_cache, "human")
    kp = named_map("BODY_25B", body).on_body(body)
    q = _arms_forward(body)
    vis = KeypointVisibility(body, _rig_around(body, q), kp)
    hip = list(kp.map.names).index("RHip")
    pose = vis.at(q)
    every = vis.weights(*pose)[:, hip]
    assert every[0] < 0.1
    # detected in all three cameras: two see it, the left one's detection loses its say
    w = vis.detection_weights(*pose, np.array([0, 1, 2]), np.full(3, hip))
    np.testing.assert_allclose(w, every)
    # detected by the left and the front camera only: the left one is still needed for depth
    np.testing.assert_array_equal(
        vis.detection_weights(*pose, np.array([0, 1]), np.full(2, hip)), 1.0
    )


def test_own_parts_are_the_joints_segment_and_the_one_it_ends(body_cache):
    body = load_body(body_cache, "human")
    part = {body.model.names[p.joint_id]: i for i, p in enumerate(body.parts)}
    jid = body.model.getJointId
    own, trunk = own_parts(body, jid("hip_flexion_r"))  # the femur hangs at the hip's origin
    assert own == {part["hip_rotation_r"]} and trunk == part["root_joint"]  # the pelvis
    own, trunk = own_parts(body, jid("wrist_flex_r"))  # the hand, and the forearm it ends
    assert own == {part["wrist_dev_r"], part["pro_sup_r"]} and trunk is None
    own, trunk = own_parts(body, jid("arm_flex_l"))
    assert own == {part["arm_rot_l"]} and trunk == part["lumbar_rotation"]  # the torso


@pytest.mark.parametrize("name", ["human", "erd_human"])
def test_the_bundled_landmarks_are_mirror_images_and_a_one_sided_shift_is_not(body_cache, name):
    body = load_body(body_cache, name)
    kp = named_map("BODY_25B", body).on_body(body)
    D = mirror_difference(body, kp)
    assert D.shape == (3 * len(kp.map.mirror_pairs), 3 * len(kp))
    np.testing.assert_allclose(D @ kp.local.ravel(), 0.0, atol=1e-12)
    # one hip's offset moved by 2 cm: the pair's difference is that move, nothing else
    shift = np.zeros((len(kp), 3))
    shift[list(kp.map.names).index("LHip")] = [0.02, 0.0, 0.0]
    d = (D @ shift.ravel()).reshape(-1, 3)
    assert np.isclose(np.linalg.norm(d, axis=1).max(), 0.02)
    assert np.count_nonzero(np.linalg.norm(d, axis=1) > 1e-12) == 1


@pytest.mark.parametrize("name", ["human", "erd_human"])
def test_the_spine_is_held_nearer_neutral_than_the_other_joints(body_cache, name):
    body = load_body(body_cache, name)
    stds = rest_stds(body)
    for c in body.coordinates:
        spine = any(w in c.name for w in ("lumbar", "thoracic"))
        assert stds[c.idx_v] == (SPINE_STD if spine else REST_STD), c.name
    assert sum(1 for c in body.coordinates if stds[c.idx_v] == SPINE_STD) >= 3


def test_a_hidden_hips_biased_detections_move_the_track_less(body_cache, monkeypatch):
    """A detector guesses a hip it cannot see: 10 px off where the body hides it by 15 cm.

    The other detections have 3 px of noise, so the guess is no outlier to the
    robust loss; only the body's own geometry tells it apart. Measured (30
    frames, 38 of 186 hip detections hidden): the hips 2.84 mm from the truth
    with the weights, 3.39 without (before the cameras' consensus, which
    leaves out some of the guesses too: 3.20 and 4.70).
    """
    from conftest import DetectionFolders

    from kctrack.io.pose_table import PoseTable
    from kctrack.keypoints import visibility
    from kctrack.simulate.keypoints import DetectorSettings, simulate_detections
    from kctrack.simulate.sequence import SimulationSettings, simulate
    from kctrack.tracking.sequence import track_sequence

    body = load_body(body_cache, "human")
    sim = simulate(body, SimulationSettings(frames=30, noise=0.5, seed=4))
    kmap = named_map("COCO_17", body)
    kp = kmap.on_body(body)
    rng = np.random.default_rng(1)
    det = simulate_detections(body, sim.rig, sim.qs, kmap, rng, DetectorSettings(distractor=False))
    hips = [list(kmap.names).index(n) for n in ("LHip", "RHip")]
    truth_depths = KeypointVisibility(body, sim.rig, kp)
    hidden = 0
    for f, q in enumerate(sim.qs):
        b = truth_depths.depths(*truth_depths.at(q))
        for c, people in enumerate(det[f]):
            for k in hips:
                if b[c, k] > 0.15 and people.size:
                    people[:, kmap.indices[k], 0] += 10.0
                    hidden += 1
    assert hidden > 20
    start = PoseTable.from_configurations(body, [0], [sim.qs[0]])
    error = {}
    for depth in (HIDDEN_DEPTH, np.inf):  # inf: every detection keeps its weight
        monkeypatch.setattr(visibility, "HIDDEN_DEPTH", depth)
        seq = track_sequence(body, sim.rig, sim.observations, start,
                             keypoints=DetectionFolders(det), keypoint_map=kp)  # fmt: skip
        error[depth] = np.mean([
            np.linalg.norm(kp.world_points(body, seq.table.configuration(body, f))[hips]
                           - kp.world_points(body, q)[hips], axis=1)
            for f, q in enumerate(sim.qs)
        ])  # fmt: skip
    assert error[HIDDEN_DEPTH] < 0.9 * error[np.inf] and error[HIDDEN_DEPTH] < 0.0032
