"""The tracker where a part is hidden, its pixels per camera, and the rest prior."""

from __future__ import annotations

import dataclasses

import numpy as np
from conftest import load_body
from tracker_cases import joint_error_deg, run

from kctrack.keypoints.keypoint_map import KeypointMap
from kctrack.simulate.sequence import SimulationSettings, simulate
from kctrack.tracking.options import TrackerOptions
from kctrack.tracking.tracker import Tracker


def chain_keypoints(body, sim, f):
    """A keypoint at the end of each link of the paper chain, detected exactly in image ``f``."""
    kmap = KeypointMap(
        ("p1", "p2", "p3"),
        np.arange(3),
        ("part1", "part2", "part3"),
        np.array([[0.0, 0.0, 0.36], [0.0, 0.0, 0.3], [0.0, 0.0, 0.2]]),
    )
    kp = kmap.on_body(body)
    world = kp.world_points(body, sim.qs[f])
    people = [np.c_[cam.project(world), np.ones(3)][None] for cam in sim.rig]
    return kp, people


def test_a_part_losing_most_of_its_pixels_is_left_to_the_keypoints(body_cache):
    """A part going behind another keeps a few edge pixels with the occluder's flow.

    Where a keypoint sees the part, the displacement step leaves it (pinned)
    and the keypoints estimate it; with displacements alone it is kept, so
    that exact displacements stay exact (test below).
    """
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=3, stride=5, seed=10))
    obs = sim.observations
    last = len(body.parts) - 1

    def occluded(tracker: Tracker, f: int, share: float):
        rows = obs.rows(f)
        uv, duv, cam = obs.uv[rows], obs.duv[rows].copy(), obs.camera[rows]
        hit, part, _ = tracker.associate(tracker.q, uv, cam)
        on_last = hit[part == last]
        keep_last = on_last[: max(int(share * len(on_last)), 4)]
        duv[keep_last] = 0.0  # the occluder stands still
        keep = np.union1d(np.setdiff1d(np.arange(len(uv)), on_last), keep_last)
        return uv[keep], duv[keep], cam[keep]

    kp, _ = chain_keypoints(body, sim, 0)
    outcomes = {}
    for with_keypoints in (True, False):
        kmap = kp if with_keypoints else None
        tracker = Tracker(body, sim.rig, sim.qs[0], TrackerOptions(), kmap)
        rows = obs.rows(0)
        extra = {"keypoints": chain_keypoints(body, sim, 1)[1]} if with_keypoints else {}
        tracker.step(0, obs.uv[rows], obs.duv[rows], obs.camera[rows], **extra)
        extra = {"keypoints": chain_keypoints(body, sim, 2)[1]} if with_keypoints else {}
        r = tracker.step(1, *occluded(tracker, 1, 0.1), **extra)
        outcomes[with_keypoints] = (set(r.pinned), joint_error_deg(body, r.q, sim.qs[2]).max())
    # nothing is left unestimated either way
    assert not outcomes[True][0] and not outcomes[False][0]
    # measured: 0.004 deg with the keypoints against 4.6 deg held by the occluder's still pixels
    assert outcomes[True][1] < 0.1 * outcomes[False][1]


def test_exact_displacements_stay_exact_where_a_part_is_mostly_hidden(body_cache):
    """5 cameras with distortion: a wrist hidden in most views is still tracked exactly.

    (Pinned by its share of pixels, it went 0.33 deg off on this sequence.)
    """
    body = load_body(body_cache, "human")
    settings = SimulationSettings(
        frames=80, cameras=5, size=(800.0, 600.0), distortion=(-0.1, 0.02, 0, 0, 0), seed=2
    )
    sim = simulate(body, dataclasses.replace(settings, stride=4.0))
    results = run(body, sim)
    worst = max(joint_error_deg(body, r.q, sim.qs[f + 1]).max() for f, r in enumerate(results))
    assert worst < 1e-3
    assert not any(r.pinned for r in results)


def test_pixel_residuals_are_reported_per_camera(body_cache):
    body = load_body(body_cache, "paper_chain")
    sim = simulate(body, SimulationSettings(frames=1, stride=5, seed=4, noise=0.5))
    obs = sim.observations
    rows = obs.rows(0)
    keep = np.arange(rows.start, rows.stop)
    keep = keep[obs.camera[keep] != 1]  # camera 1 sends nothing this frame
    r = Tracker(body, sim.rig, sim.qs[0]).step(0, obs.uv[keep], obs.duv[keep], obs.camera[keep])
    per_camera = r.pixel_residual_per_camera
    assert per_camera.shape == (len(sim.rig),) and np.isnan(per_camera[1])
    seen = np.delete(per_camera, 1)
    # 0.5 px noise per axis: the median norm of a 2-D Gaussian is 0.5 * 1.1774 px
    assert np.all((seen > 0.4) & (seen < 0.8))
    assert np.min(seen) <= r.residual_median <= np.max(seen)


def test_rest_prior_decides_what_no_keypoint_sees_and_leaves_the_rest(body_cache):
    """A forearm's pronation, which COCO_17 does not see, starts 0.4 rad off and unknown.

    Without the rest prior (``rest`` 0) the track keeps the offset; with it
    the pronation is taken to the pose nearest rest over the frames, as in
    the start fit (the truth moves around rest). The joints the keypoints
    see are tracked as well either way.
    """
    from kctrack.keypoints.keypoint_map import named_map
    from kctrack.simulate.keypoints import DetectorSettings, simulate_detections

    body = load_body(body_cache, "human")
    sim = simulate(body, SimulationSettings(frames=20, seed=2, amplitude=0.1))
    kp = named_map("COCO_17", body)
    rng = np.random.default_rng(0)
    detections = simulate_detections(
        body, sim.rig, sim.qs, kp, rng, DetectorSettings(noise=2.0, missing=0.0, junk=0.0)
    )
    names = body.joint_names
    j = names.index("pro_sup_l")
    v = body.model.joints[body.model.getJointId("pro_sup_l")].idx_v
    q0 = sim.qs[0].copy()
    q0[body.model.joints[body.model.getJointId("pro_sup_l")].idx_q] += 0.4
    P0 = np.eye(body.nv) * 0.02**2
    P0[v, v] = 1.0  # what a start fit on COCO_17 knows of it: nothing
    errors, stds = {}, {}
    for rest in (0.0, 1.0):
        tracker = Tracker(body, sim.rig, q0, TrackerOptions(rest=rest), kp.on_body(body), P0)
        obs = sim.observations
        est = []
        for f in range(len(sim.qs) - 1):
            rows = obs.rows(f)
            r = tracker.step(
                f, obs.uv[rows], obs.duv[rows], obs.camera[rows], None, detections[f + 1]
            )
            est.append(joint_error_deg(body, r.q, sim.qs[f + 1]))
        errors[rest] = np.array(est)
        stds[rest] = np.sqrt(np.diag(r.covariance))
    seen = [names.index(n) for n in ("elbow_flex_l", "knee_angle_r", "hip_flexion_l")]
    truth_pronation = np.degrees(np.abs([body.joint_values(q)[j] for q in sim.qs[1:]]))
    assert errors[0.0][-1, j] > 20.0  # 0.4 rad = 23 deg kept
    assert errors[1.0][-1, j] < truth_pronation.max() + 1.0
    np.testing.assert_allclose(errors[1.0][:, seen].mean(), errors[0.0][:, seen].mean(), atol=0.05)
    # the prior decides the pronation but is no measurement: its reported std stays that of
    # the cues alone, as without the prior, and so do the others' (to the few percent by which
    # the cues' Jacobians differ where the prior moved the pose: the spine held nearer rest)
    np.testing.assert_allclose(stds[1.0], stds[0.0], rtol=0.03)
    assert stds[1.0][v] > 0.5
