"""Keypoints: the term's Jacobian, the OpenPose reader, maps, person choice, init, scale, fusion."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from conftest import fused_sequence, load_body
from keypoint_cases import rig3, sides_mixed_up, standing

from kctrack import Body, read_pose_csv
from kctrack.cli import main
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors
from kctrack.io.keypoint_map import read_keypoint_map
from kctrack.keypoints.keypoint_map import named_map
from kctrack.keypoints.selection import select_people
from kctrack.motion.fused_kernels import PackedRig
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections, write_detections
from kctrack.simulate.rig import ring_rig
from kctrack.solver.configuration import Configuration
from kctrack.solver.terms import KeypointTerm

H_FD = 1e-6


@pytest.mark.parametrize("name", ["human", "panda"])
def test_keypoint_term_jacobian_matches_finite_differences_on_the_manifold(body_cache, name):
    body = load_body(body_cache, name)
    rng = np.random.default_rng(3)
    q = body.random_configuration(rng, 0.5)
    joints = np.arange(1, body.model.njoints)
    local = rng.normal(0, 0.1, (len(joints), 3))
    rig = ring_rig(3, 4.0, np.zeros(3), height=0.5, distortion=np.array([-0.1, 0.02, 1e-3, -1e-3]))
    cams = np.arange(len(joints)) % len(rig)
    # targets a few pixels off the projections, so the residuals are not zero
    x0 = Configuration(body, q, parts=False, joints=np.unique(joints))
    term = KeypointTerm(
        joints,
        local,
        cams,
        np.zeros((len(joints), 2)),
        np.ones(len(joints)),
        PackedRig.from_rig(rig),
        "none",
        np.inf,
        1.0,
    )
    term.target = -term.evaluate(x0).points.residual + rng.normal(0, 3, (len(joints), 2))
    state = term.evaluate(x0)
    H, g = term.normal_equations(state)

    def residuals(qq):
        return term.evaluate(Configuration(body, qq, False, np.unique(joints))).points.residual

    J = np.empty((2 * len(joints), body.nv))
    for k in range(body.nv):
        e = np.zeros(body.nv)
        e[k] = H_FD
        J[:, k] = -(residuals(body.integrate(q, e)) - residuals(body.integrate(q, -e))).ravel()
    J /= 2 * H_FD
    r = state.points.residual.ravel()
    np.testing.assert_allclose(H, J.T @ J, rtol=1e-5, atol=1e-6 * np.abs(H).max())
    np.testing.assert_allclose(g, J.T @ r, rtol=1e-5, atol=1e-6 * np.abs(g).max())


def test_the_person_who_agrees_with_the_body_is_chosen(body_cache):
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(4)
    rig = rig3()
    q = standing(body, rng, yaw=0.3)
    q[:2] = 0.0
    kmap = named_map("COCO_133", body)
    kp = kmap.on_body(body)
    det = simulate_detections(
        body, rig, q[None], kmap, rng, DetectorSettings(noise=0.0, missing=0, junk=0)
    )[0]
    assert all(len(d) == 2 for d in det)  # the distractor is in every view, in random order
    camera, index, uv, _, exchanged = select_people(
        kp, kp.world_points(body, q), PackedRig.from_rig(rig), det
    )
    truth = [
        rig.cameras[c].project(kp.world_points(body, q)[[i]])[0]
        for c, i in zip(camera, index, strict=True)
    ]
    np.testing.assert_allclose(uv, truth, atol=1e-9)
    assert set(camera) == {0, 1, 2} and not exchanged.any()


def test_left_and_right_come_back_as_the_body_has_them(body_cache):
    """Camera 0 has the legs' sides swapped, camera 1 the whole person mirrored (seen as if
    from behind): both come back as the body's sides. With 3 px of noise, only pairs that
    lie within the noise of each other may come back either way."""
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(4)
    rig = rig3()
    q = standing(body, rng, yaw=0.3)
    q[:2] = 0.0
    q[body.model.joints[body.model.getJointId("hip_flexion_r")].idx_q] = 0.5  # legs apart
    kmap = named_map("COCO_133", body)
    kp = kmap.on_body(body)
    packed = PackedRig.from_rig(rig)
    world = kp.world_points(body, q)
    for noise in (0.0, 3.0):
        settings = DetectorSettings(noise=noise, missing=0, junk=0, distractor=False)
        det = simulate_detections(body, rig, q[None], kmap, np.random.default_rng(5), settings)[0]
        camera, index, uv, _, exchanged = select_people(
            kp, world, packed, sides_mixed_up(kmap, det, legs=(0,), whole=(1,))
        )
        if noise == 0.0:  # the legs' 6 pairs in camera 0, all 13 in camera 1, none in 2
            assert exchanged.tolist() == [6, len(kmap.mirror_pairs), 0]
        truth = np.array(
            [rig.cameras[c].project(world[[i]])[0] for c, i in zip(camera, index, strict=True)]
        )
        mate = {int(a): int(b) for pair in kmap.mirror_pairs for a, b in (pair, pair[::-1])}
        apart = np.array([
            np.linalg.norm(truth[r] - rig.cameras[c].project(world[[mate[i]]])[0])
            if i in mate else np.inf
            for r, (c, i) in enumerate(zip(camera, index, strict=True))
        ])  # fmt: skip
        clear = apart > 4 * noise
        assert clear.mean() > 0.9
        err = np.linalg.norm(uv - truth, axis=1)[clear]
        assert err.max() <= 5 * noise + 1e-9  # each detection back on its own side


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


@pytest.fixture(scope="module")
def keypoint_sequence(tmp_path_factory):
    """The bundled human, 8 frames, exact displacements and exact keypoints (+ a distractor)."""
    from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation

    body = Body.from_urdf(body_urdf("human"))
    out = tmp_path_factory.mktemp("kp")
    sim = simulate(body, SimulationSettings(frames=8, seed=3))
    paths = write_simulation(out, body, sim)
    kmap = named_map("COCO_133", body)
    rng = np.random.default_rng(0)
    det = simulate_detections(
        body, sim.rig, sim.qs, kmap, rng, DetectorSettings(noise=0.0, missing=0.1, junk=0.0)
    )
    write_detections(out / "pose", sim.rig, det)
    return out, paths


def keypoint_track_args(seq, paths, out, *extra: str) -> list[str]:
    """``kctrack track`` on the keypoint sequence with the COCO_133 map, and ``extra``."""
    cams = ["--cameras", str(paths["calibration"]), "--keypoints", str(seq / "pose")]
    return [
        "track",
        "--urdf",
        "human",
        *cams,
        "--keypoint-map",
        "COCO_133",
        "--out",
        str(out),
        "--quiet",
        *extra,
    ]


def test_track_through_exact_keypoints_with_every_views_sides_mixed_up(tmp_path, capsys):
    """Exact data with the sides of every view mixed up (the legs' or the whole person's):
    taken the other way round, the track stays exact, and ``track`` says so."""
    from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation

    body = Body.from_urdf(body_urdf("human"))
    sim = simulate(body, SimulationSettings(frames=6, seed=3))
    paths = write_simulation(tmp_path, body, sim)
    settings = DetectorSettings(noise=0.0, missing=0.0, junk=0.0, swap=1.0)
    det = simulate_detections(
        body, sim.rig, sim.qs, named_map("COCO_133", body), np.random.default_rng(0), settings
    )
    write_detections(tmp_path / "pose", sim.rig, det)
    out = tmp_path / "poses.csv"
    extra = ["--observations", str(paths["observations"]), "--initial", str(paths["start"])]
    assert main(keypoint_track_args(tmp_path, paths, out, *extra)) == 0
    err = pose_errors(read_pose_csv(paths["truth"], body), read_pose_csv(out, body))
    assert np.degrees(err.joint_worst) < 1e-5
    assert "taken the other way round in 100.0% of the views" in capsys.readouterr().err


@pytest.mark.parametrize("smooth", [[], ["--smooth", "4"]])
def test_fused_tracking_of_exact_data_stays_exact(tmp_path, keypoint_sequence, capsys, smooth):
    seq, paths = keypoint_sequence
    out = tmp_path / "poses.csv"
    extra = ["--observations", str(paths["observations"]), "--initial", str(paths["start"])]
    assert main(keypoint_track_args(seq, paths, out, *extra, "--fit", *smooth)) == 0
    assert "keypoint residuals" in capsys.readouterr().out
    body = Body.from_urdf(body_urdf("human"))
    err = pose_errors(read_pose_csv(paths["truth"], body), read_pose_csv(out, body))
    assert np.degrees(err.joint_worst) < 1e-5 and err.base_position.max() < 1e-7
    # the fit's columns: nothing on the start row, residuals at numerical precision after it
    with open(out) as handle:
        rows = list(csv.DictReader(handle))
    assert rows[0]["keypoints_used"] == "nan"
    used = [float(r["keypoints_used"]) for r in rows[1:]]
    assert min(used) > 40  # 27 keypoints x 3 cameras, 10 % missing
    assert max(float(r["keypoint_residual_cam2_px"]) for r in rows[1:]) < 1e-6
    assert max(float(r["pixel_residual_px"]) for r in rows[1:]) < 1e-6


def test_track_without_a_start_pose_fits_one_to_the_keypoints(tmp_path, keypoint_sequence):
    seq, paths = keypoint_sequence
    out = tmp_path / "poses.csv"
    assert main(keypoint_track_args(seq, paths, out, "--plot", str(tmp_path / "run.png"))) == 0
    body = Body.from_urdf(body_urdf("human"))
    est = read_pose_csv(out, body)
    assert list(est.frames) == list(range(9))  # from the first frame with keypoints
    err = pose_errors(read_pose_csv(paths["truth"], body), est)
    assert err.base_position.max() < 1e-6 and (tmp_path / "run.png").is_file()


def test_init_and_scale_commands_write_their_files(tmp_path, keypoint_sequence):
    seq, paths = keypoint_sequence
    common = [
        "--urdf",
        "human",
        "--cameras",
        str(paths["calibration"]),
        "--keypoints",
        str(seq / "pose"),
        "--keypoint-map",
        "COCO_133",
    ]
    assert main(["init", *common, "--frame", "2", "--out", str(tmp_path / "start.csv")]) == 0
    body = Body.from_urdf(body_urdf("human"))
    start = read_pose_csv(tmp_path / "start.csv", body)
    truth = read_pose_csv(paths["truth"], body)
    assert list(start.frames) == [2]
    assert pose_errors(truth, start).base_position.max() < 1e-6
    assert main(["scale", *common, "--out", str(tmp_path / "subject.urdf")]) == 0
    subject = Body.from_urdf(tmp_path / "subject.urdf")
    assert subject.joint_names == body.joint_names
    np.testing.assert_allclose(subject.lower, body.lower)
    # the data are of the unscaled body: every factor comes back 1
    for a, b in zip(subject.model.jointPlacements, body.model.jointPlacements, strict=True):
        np.testing.assert_allclose(a.translation, b.translation, atol=2e-3)
    # beside it, the keypoints where the fit placed them: on exact data, at their landmarks
    placed = read_keypoint_map(tmp_path / "subject.keypoints.toml").on_body(subject)
    bundled = named_map("COCO_133", subject).on_body(subject)
    assert placed.map.names == bundled.map.names
    np.testing.assert_allclose(placed.local, bundled.local, atol=2e-3)


def test_a_body_nobody_agrees_with_is_fitted_afresh(body_cache):
    """A track started 1 m from the person: no keypoint agrees, so after ``PATIENCE``
    images the start fit is run again and the track holds the person from there."""
    from kctrack.io.pose_table import PoseTable
    from kctrack.tracking.reacquire import PATIENCE
    from kctrack.tracking.sequence import track_sequence

    body = load_body(body_cache, "human")
    sim, kp, folders = fused_sequence(body, 24)
    q0 = sim.qs[0].copy()
    q0[0] += 1.0
    seq = track_sequence(
        body,
        sim.rig,
        sim.observations,
        PoseTable.from_configurations(body, [0], [q0]),
        keypoints=folders,
        keypoint_map=kp,
    )
    truth = PoseTable.from_configurations(body, range(len(sim.qs)), list(sim.qs))
    err = pose_errors(truth, seq.table).base_position
    assert seq.restarts == [PATIENCE]
    assert err[:PATIENCE].min() > 0.5  # nobody agreed: the keypoints could not pull it back
    assert err[PATIENCE:].max() < 0.02


def test_tracking_through_detections_with_their_sides_mixed_up(body_cache):
    """Every view's sides mixed up (the legs' or the whole person's): the track holds, and
    each frame says, per camera, how many pairs it took the other way round."""
    from conftest import DetectionFolders

    from kctrack.io.pose_table import PoseTable
    from kctrack.tracking.sequence import sides_exchanged_share, track_sequence

    body = load_body(body_cache, "human")
    sim, kp, _ = fused_sequence(body, 12)
    settings = DetectorSettings(swap=1.0, distractor=False)
    det = simulate_detections(body, sim.rig, sim.qs, kp.map, np.random.default_rng(1), settings)
    seq = track_sequence(
        body,
        sim.rig,
        sim.observations,
        PoseTable.from_configurations(body, [0], [sim.qs[0]]),
        keypoints=DetectionFolders(det),
        keypoint_map=kp,
    )
    truth = PoseTable.from_configurations(body, range(len(sim.qs)), list(sim.qs))
    assert np.degrees(pose_errors(truth, seq.table).joint_rms) < 1.0  # 0.37; sides unknown 2.1
    share = sides_exchanged_share(seq.results, len(sim.rig))
    assert share.min() > 0.9  # each camera's mixed-up views seen as such
