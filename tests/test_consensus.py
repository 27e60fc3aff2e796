"""kctrack.keypoints.consensus: the detections the other cameras disagree with."""

from __future__ import annotations

import numpy as np
import pytest

from kctrack.camera.camera import Camera
from kctrack.camera.rig import Rig
from kctrack.keypoints.consensus import GATE, agreeing

DIST = np.array([-0.12, 0.05, 0.001, -0.002, 0.0])  # lens distortion, as real calibrations have


def ring(n: int, radius: float = 3.5) -> Rig:
    """``n`` cameras on a circle around the origin, 1.2 m up, looking at the body's centre."""
    angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False) + 0.3
    return Rig(
        [
            Camera.look_at(
                f"cam{i}",
                [radius * np.cos(a), radius * np.sin(a), 1.2],
                [0.0, 0.0, 1.0],
                size=(1080.0, 1920.0),
                focal=1600.0,
                distortion=DIST,
            )
            for i, a in enumerate(angles)
        ]
    )


def detections(rig: Rig, points: np.ndarray, noise: float, seed: int) -> np.ndarray:
    """(C, K, 3): every camera's pixels of ``points``, Gaussian ``noise`` [px], confidence 0.8."""
    rng = np.random.default_rng(seed)
    uv = np.stack([cam.project(points) for cam in rig]) + rng.normal(
        0, noise, (len(rig), len(points), 2)
    )
    return np.concatenate([uv, np.full((*uv.shape[:2], 1), 0.8)], axis=2)


@pytest.fixture()
def scene() -> tuple[Rig, np.ndarray]:
    rng = np.random.default_rng(0)
    return ring(5), rng.uniform([-0.3, -0.3, 0.1], [0.3, 0.3, 1.8], (25, 3))


def px_at_body(rig: Rig, c: int, point: np.ndarray, metres: float) -> float:
    """The pixels [px] that ``metres`` at ``point`` across camera ``c``'s view span."""
    depth = (rig.cameras[c].R @ point + rig.cameras[c].tvec)[2]
    return metres * rig.cameras[c].matrix[0, 0] / depth


def test_detections_that_agree_are_all_kept(scene):
    rig, points = scene
    views = detections(rig, points, 2.0, seed=1)
    assert agreeing(rig, views).all()


@pytest.mark.parametrize("wrong", [[2], [0, 3], [1, 2, 4]])
def test_the_cameras_that_disagree_are_left_out(scene, wrong):
    """One, two or three of five cameras put a keypoint far off: exactly those are left out,
    while the other keypoints stay whole."""
    rig, points = scene
    views = detections(rig, points, 2.0, seed=2)
    if len(wrong) == 3:  # three of five against two: the two agree, and three disagree among them
        shifts = {1: (60.0, 0.0), 2: (0.0, -70.0), 4: (-50.0, 55.0)}
    else:
        shifts = {c: (60.0, -40.0) if i == 0 else (-45.0, 70.0) for i, c in enumerate(wrong)}
    for c, shift in shifts.items():
        views[c, 7, :2] += shift
    agree = agreeing(rig, views)
    expected = np.ones_like(agree)
    expected[wrong, 7] = False
    np.testing.assert_array_equal(agree, expected)


def test_the_gate_is_a_distance_at_the_body(scene):
    """A detection moved by half the gate at the body is kept, by twice it is left out, whatever
    the pixels that makes in its camera."""
    rig, points = scene
    exact = detections(rig, points, 0.0, seed=3)
    for metres, kept in ((0.5 * GATE, True), (2.0 * GATE, False)):
        views = exact.copy()
        views[1, 4, 0] += px_at_body(rig, 1, points[4], metres)
        assert agreeing(rig, views)[1, 4] == kept


def test_two_cameras_never_decide_and_no_subset_leaves_all(scene):
    rig, points = scene
    views = detections(rig, points, 0.0, seed=4)
    views[2:, 5, 2] = 0.0  # keypoint 5 seen by cameras 0 and 1 only, far apart
    views[0, 5, :2] += 150.0
    # all disagree: each ray raised by another angle, so no two meet (their plan views meet at
    # the point, where their heights differ by 150 px at the body, about 30 cm)
    views[:, 6, 1] += 150.0 * np.arange(5)
    views[3, 8, 2] = 0.0  # not detected
    agree = agreeing(rig, views)
    assert agree[:2, 5].all() and not agree[2:, 5].any()
    assert agree[:, 6].all()
    assert not agree[3, 8] and np.delete(agree[:, 8], 3).all()


def test_rays_that_meet_behind_their_cameras_do_not_agree():
    """Two cameras side by side whose detections' rays part in front of them meet behind
    them, within the gate: no agreement (their distance there counts as infinite)."""
    from kctrack.keypoints.consensus import _worst

    rig = Rig(
        [
            Camera.look_at(f"cam{i}", [x, -3.0, 1.0], [x, 0.0, 1.0], size=(1080.0, 1920.0))
            for i, x in enumerate((-0.5, 0.5))
        ]
    )
    behind = np.array([[0.0, -4.0, 1.0]])  # a point behind both, seen through their backs
    P = np.array([np.hstack([c.R, c.tvec[:, None]]) for c in rig])
    xy = np.stack([(c.R @ behind[0] + c.tvec)[:2] / (c.R @ behind[0] + c.tvec)[2] for c in rig])
    conf = np.ones((2, 1))
    worst = _worst(P, xy[:, None], conf, np.ones((1, 2), bool), np.array([0]))
    assert np.isinf(worst).all()
    in_front = np.array([[0.0, 2.0, 1.0]])  # the same cameras on a point before them agree
    xy = np.stack([(c.R @ in_front[0] + c.tvec)[:2] / (c.R @ in_front[0] + c.tvec)[2] for c in rig])
    assert _worst(P, xy[:, None], conf, np.ones((1, 2), bool), np.array([0]))[0] < 1e-9


def test_a_pixel_that_is_no_number_has_no_vote(scene):
    """A NaN or an absurd pixel from a caller's detector neither breaks the vote nor sways it."""
    rig, points = scene
    views = detections(rig, points, 1.0, seed=6)
    views[1, 2, 0] = np.nan
    views[2, 3, :2] = 1e12
    views[0, 3, :2] += 80.0
    agree = agreeing(rig, views)
    assert agree[1, 2] and np.delete(agree[:, 2], [1]).all()  # the NaN not tested, no harm
    # the absurd pixel and the one 80 px off are outvoted by the other three
    assert not agree[0, 3] and not agree[2, 3] and np.delete(agree[:, 3], [0, 2]).all()


def test_a_camera_that_misplaces_a_keypoint_moves_the_track_less(body_cache, monkeypatch):
    """One camera of three puts the right wrist 40 px off in every image (a detector's habit
    in one view): with the vote the track's wrist stays nearer the truth than when every
    detection counts (the gate at infinity), in ``track_sequence`` end to end. Measured: 12.4
    against 20.2 mm (4.0 with no wrist misplaced); where only two cameras see the wrist,
    nothing can outvote the wrong one."""
    from conftest import DetectionFolders, load_body

    from kctrack.io.pose_table import PoseTable
    from kctrack.keypoints import consensus
    from kctrack.keypoints.keypoint_map import named_map
    from kctrack.simulate.keypoints import DetectorSettings, simulate_detections
    from kctrack.simulate.sequence import SimulationSettings, simulate
    from kctrack.tracking.sequence import track_sequence

    body = load_body(body_cache, "human")
    sim = simulate(body, SimulationSettings(frames=20, noise=0.5, seed=5))
    assert len(sim.rig) >= 3
    kmap = named_map("COCO_17", body)
    kp = kmap.on_body(body)
    det = simulate_detections(
        body, sim.rig, sim.qs, kmap, np.random.default_rng(2), DetectorSettings(distractor=False)
    )
    wrist = list(kmap.names).index("RWrist")
    for people in (d[0] for d in det):
        if people.size:
            people[:, kmap.indices[wrist], 0] += 40.0
    start = PoseTable.from_configurations(body, [0], [sim.qs[0]])
    error, vote = {}, consensus.GATE
    for gate in (vote, np.inf):
        monkeypatch.setattr(consensus, "GATE", gate)
        seq = track_sequence(body, sim.rig, sim.observations, start,
                             keypoints=DetectionFolders(det), keypoint_map=kp)  # fmt: skip
        error[gate] = np.mean([
            np.linalg.norm(kp.world_points(body, seq.table.configuration(body, f))[wrist]
                           - kp.world_points(body, q)[wrist])
            for f, q in enumerate(sim.qs)
        ])  # fmt: skip
    assert error[vote] < 0.7 * error[np.inf]
