"""Keypoints: the term's Jacobian, the OpenPose reader, maps, person choice, init, scale, fusion."""

from __future__ import annotations

import csv
import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import fused_sequence, load_body

from kctrack import Body, read_pose_csv
from kctrack.cli import main
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors
from kctrack.exceptions import InputError
from kctrack.fitting.scale import BodyScaling, fit_scale
from kctrack.fitting.start_pose import fit_start_pose
from kctrack.io.keypoint_map import read_keypoint_map, write_keypoint_map
from kctrack.io.openpose import KeypointError, KeypointFolders, read_openpose_json
from kctrack.keypoints.keypoint_map import KeypointMap, named_map
from kctrack.keypoints.selection import select_people
from kctrack.motion.fused_kernels import PackedRig
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections, write_detections
from kctrack.simulate.rig import ring_rig
from kctrack.solver.configuration import Configuration
from kctrack.solver.terms import KeypointTerm

H_FD = 1e-6


def standing(body, rng, yaw=None, lying=False):
    """A random pose of the bundled human, at a random heading and place."""
    q = body.random_configuration(rng, 0.3)
    roll = np.pi / 2 if lying else 0.0
    yaw = rng.uniform(-np.pi, np.pi) if yaw is None else yaw
    z = 0.3 if lying else 1.0
    M = pin.SE3(pin.rpy.rpyToMatrix(roll, 0, yaw), np.array([*rng.uniform(-0.5, 0.5, 2), z]))
    q[:7] = pin.SE3ToXYZQUAT(M)
    return q


def rig3():
    return ring_rig(3, 3.5, np.array([0.0, 0.0, 0.8]), height=0.5)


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


def write_json(path, people):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"people": [{"pose_keypoints_2d": p} for p in people]}))


def test_openpose_reader_follows_pose2sims_layout(tmp_path, body_cache):
    rig = rig3()
    root = tmp_path / "pose"
    # Pose2Sim's names: frame = the last group of digits; cam2 has no file for frame 1
    write_json(root / "cam1_json" / "trial_cam1.00000.json", [[10, 20, 0.9, 0, 0, 0]])
    write_json(root / "cam1_json" / "trial_cam1.00001.json", [])
    write_json(
        root / "cam2_json" / "cam2_000000000000_keypoints.json",
        [[1, 2, 1, 3, 4, 0.5], [5, 6, 0.7, 7, 8, 0.2]],
    )
    write_json(root / "cam2_json" / "cam2_000000000002_keypoints.json", [[1, 2, 1]])
    folders = KeypointFolders.open(root, rig)
    assert folders.pairing is None  # names match once _json is dropped
    assert folders.frames == [0, 1, 2]
    d0 = folders.detections(0)
    assert d0[0].shape == (1, 2, 3) and d0[0][0, 1, 2] == 0.0  # c = 0: not detected
    assert d0[1].shape == (2, 2, 3)
    assert d0[2].shape[0] == 0  # cam3 has no folder: no keypoints
    assert folders.detections(1)[0].shape[0] == 0  # empty people
    assert folders.detections(1)[1].shape[0] == 0  # missing file
    assert folders.cameras_with_detections(0) == 2


def test_openpose_folders_pair_in_sorted_order_when_no_name_matches(tmp_path):
    rig = rig3()
    for k in (3, 1, 2):
        write_json(tmp_path / f"view{k}_json" / "x.00000.json", [[k, k, 1.0]])
    folders = KeypointFolders.open(tmp_path, rig)
    assert "view1_json -> cam1" in folders.pairing
    assert [d[0, 0, 0] for d in folders.detections(0)] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize(
    "text", ["{not json", json.dumps({"people": [{"pose_keypoints_2d": [1, 2]}]}), "[]"]
)
def test_malformed_openpose_file_is_refused_naming_it(tmp_path, text):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(KeypointError, match="bad.json"):
        read_openpose_json(path)


def test_track_exits_2_naming_a_malformed_keypoint_file(tmp_path, capsys):
    rig = rig3()
    from kctrack import write_calibration

    write_calibration(tmp_path / "calib.toml", rig)
    write_json(tmp_path / "pose" / "cam1_json" / "a.00000.json", [[1, 2, 1]])
    (tmp_path / "pose" / "cam1_json" / "a.00001.json").write_text("{broken")
    out = tmp_path / "poses.csv"
    code = main(
        [
            "track",
            "--urdf",
            "human",
            "--cameras",
            str(tmp_path / "calib.toml"),
            "--keypoints",
            str(tmp_path / "pose"),
            "--keypoint-map",
            "BODY_25B",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not out.exists()
    assert len(err) == 1 and "a.0000" in err[0]


def test_map_with_an_unknown_frame_is_refused_with_its_name(tmp_path, body_cache):
    body = load_body(body_cache, "human")
    kmap = KeypointMap(("LKnee",), np.array([13]), ("no_such_link",), np.zeros((1, 3)), "m.toml")
    with pytest.raises(InputError, match="no_such_link"):
        kmap.on_body(body)
    # a map written and read back is the same map
    named = named_map("HALPE_26", body)
    write_keypoint_map(tmp_path / "m.toml", named)
    back = read_keypoint_map(tmp_path / "m.toml")
    assert back.names == named.names and back.frames == named.frames
    np.testing.assert_array_equal(back.indices, named.indices)
    np.testing.assert_allclose(back.offsets, named.offsets)


@pytest.mark.parametrize("skeleton", ["HALPE_26", "BODY_25B", "BODY_25", "COCO_17", "COCO_133"])
@pytest.mark.parametrize("name", ["human", "erd_human"])
def test_bundled_maps_resolve_on_their_bodies(body_cache, name, skeleton):
    body = load_body(body_cache, name)
    kmap = named_map(skeleton, body)
    assert len(kmap) >= 17 and {"LKnee", "RWrist", "Nose"} <= set(kmap.names)
    kmap.on_body(body)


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


def test_mirror_pairs_pair_each_side_with_the_other():
    kmap = named_map("COCO_133", Body.from_urdf(body_urdf("human")))
    pairs = {(kmap.names[a], kmap.names[b]) for a, b in kmap.mirror_pairs}
    assert {("LHip", "RHip"), ("LHeel", "RHeel"), ("LPinky", "RPinky")} <= pairs
    assert len(pairs) == 13 and not {"Nose"} & {n for pair in pairs for n in pair}
    from kctrack.keypoints.keypoint_map import mirror_name

    names = ("left_knee", "Right_Wrist", "RIGHT_ANKLE", "knee_l", "Neck", "Lumbar")
    assert [mirror_name(n) for n in names] == [
        "right_knee",
        "Left_Wrist",
        "LEFT_ANKLE",
        "knee_r",
        None,
        None,
    ]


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


def sides_mixed_up(
    kmap: KeypointMap, det: list[np.ndarray], legs: tuple[int, ...], whole: tuple[int, ...]
) -> list[np.ndarray]:
    """``det`` with the legs' sides swapped in cameras ``legs``, the whole person mirrored in
    cameras ``whole`` (as the simulated detector swaps them)."""
    from kctrack.simulate.keypoints import sides_swapped

    out = list(det)
    for c in (*legs, *whole):
        out[c] = np.array([sides_swapped(kmap, p, legs_only=c in legs) for p in det[c]])
    return out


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


def scaled_subject(body):
    """The body with every segment group scaled in 0.9-1.1, its factors and six standing poses."""
    truth_body = body.__class__.from_urdf(body.urdf_path)
    scaling = BodyScaling.of(truth_body)
    rng = np.random.default_rng(6)
    s = rng.uniform(0.9, 1.1, len(scaling.names))
    scaling.apply(truth_body, s)
    return truth_body, scaling, s, [standing(truth_body, rng) for _ in range(6)]


def scale_images(truth_body, scaling, s, qs, kmap, rig, noise=None, sigma=0.0):
    """COCO-WholeBody detections of ``qs`` in every camera, ``sigma`` px of noise."""
    kp_true = scaling.keypoints(kmap.on_body(truth_body), s)
    images = {}
    for f, q in enumerate(qs):
        world = kp_true.world_points(truth_body, q)
        views = []
        for cam in rig:
            person = np.zeros((int(kmap.indices.max()) + 1, 3))
            person[kmap.indices, :2] = cam.project(world)
            if noise is not None:
                person[kmap.indices, :2] += noise.normal(0.0, sigma, (len(world), 2))
            person[kmap.indices, 2] = 1.0
            views.append(person[None])
        images[f] = views
    return images


def test_scale_on_exact_keypoints_of_a_scaled_body_recovers_the_factors(body_cache):
    body = load_body(body_cache, "human")
    truth_body, scaling, s, qs = scaled_subject(body)
    kmap = named_map("COCO_133", body)
    rig = rig3()
    images = scale_images(truth_body, scaling, s, qs, kmap, rig)
    fitted_body = body.__class__.from_urdf(body.urdf_path)
    fit = fit_scale(fitted_body, rig, kmap.on_body(fitted_body), images)
    # segments that keypoints delimit come back; the lumbar / thorax split only as a sum
    for name in ("hip_flexion", "knee_angle", "ankle_angle", "elbow_flex", "wrist_flex"):
        g = scaling.names.index(name)
        assert abs(fit.factors[g] - s[g]) < 2e-3, name
    assert fit.residual_median < 0.05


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


@pytest.mark.parametrize(
    "name, canonical",
    [("Body_with_feet", "HALPE_26"), ("whole_body", "COCO_133"), ("BODY_25B", "BODY_25B")],
)
def test_pose2sims_model_names_select_the_bundled_skeletons(name, canonical):
    from kctrack.keypoints.keypoint_map import skeleton_name

    assert skeleton_name(name) == canonical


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


def test_each_skeletons_keypoint_count_names_it_back():
    from kctrack.keypoints.skeletons import KEYPOINT_COUNTS, SKELETONS, skeleton_from_count

    for name, count in KEYPOINT_COUNTS.items():
        assert max(SKELETONS[name]) < count
        # 25 is BODY_25B's and BODY_25's: the count names one of those sharing it
        assert skeleton_from_count(count) in {n for n, c in KEYPOINT_COUNTS.items() if c == count}


def test_scale_reports_how_well_each_factor_is_known(body_cache):
    """Four draws of 2 px keypoint noise on the standing images above: each factor's error
    in units of its reported standard deviation has an RMS near one, and the lumbar /
    thorax split, which no keypoint delimits, is known far less well than the limbs."""
    body = load_body(body_cache, "human")
    truth_body, scaling, s, qs = scaled_subject(body)
    kmap = named_map("COCO_133", body)
    rig = rig3()
    z, stds = [], []
    for draw in range(4):
        noise = np.random.default_rng(100 + draw)
        images = scale_images(truth_body, scaling, s, qs, kmap, rig, noise, 2.0)
        fitted_body = body.__class__.from_urdf(body.urdf_path)
        fit = fit_scale(fitted_body, rig, kmap.on_body(fitted_body), images)
        z.append((fit.factors - s) / fit.factor_std)
        stds.append(fit.factor_std)
    # 32 unit normals: RMS 1 +- 0.25 (2 sd); measured 1.18 over six draws (the robust
    # weights and the rest prior make the reported spread a little small)
    assert 0.7 < np.sqrt(np.mean(np.square(z))) < 1.6
    std = np.mean(stds, axis=0)
    trunk = std[scaling.names.index("lumbar_extension")]
    limbs = [std[scaling.names.index(n)] for n in ("knee_angle", "elbow_flex", "wrist_flex")]
    assert trunk > 5 * max(limbs)  # measured 0.06-0.10 against at most 0.009
