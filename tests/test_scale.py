"""The subject's size from keypoints (kctrack.fitting.scale, ``kctrack scale``; init too)."""

from __future__ import annotations

import numpy as np
from conftest import load_body
from keypoint_cases import rig3, standing

from kctrack import Body, read_pose_csv
from kctrack.cli import main
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors
from kctrack.fitting.scale import BodyScaling, fit_scale
from kctrack.io.keypoint_map_toml import read_keypoint_map
from kctrack.keypoints.keypoint_map import named_map


def scaled_subject(body):
    """The body with every segment group scaled in 0.9-1.1, its factors and six standing poses."""
    truth_body = body.__class__.from_urdf(body.urdf_path)
    scaling = BodyScaling.of(truth_body)
    rng = np.random.default_rng(6)
    s = rng.uniform(0.9, 1.1, len(scaling.names))
    scaling.place(truth_body, s)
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


def exact_case(body):
    """A scaled subject's exact keypoints: its scaling, factors, the map, the rig, the images."""
    truth_body, scaling, s, qs = scaled_subject(body)
    kmap = named_map("COCO_133", body)
    rig = rig3()
    return scaling, s, kmap, rig, scale_images(truth_body, scaling, s, qs, kmap, rig)


def test_scale_on_exact_keypoints_of_a_scaled_body_recovers_the_factors(body_cache):
    body = load_body(body_cache, "human")
    scaling, s, kmap, rig, images = exact_case(body)
    fitted_body = body.__class__.from_urdf(body.urdf_path)
    fit = fit_scale(fitted_body, rig, kmap.on_body(fitted_body), images)
    # segments that keypoints delimit come back; the lumbar / thorax split only as a sum
    for name in ("hip_flexion", "knee_angle", "ankle_angle", "elbow_flex", "wrist_flex"):
        g = scaling.names.index(name)
        assert abs(fit.factors[g] - s[g]) < 2e-3, name
    assert fit.residual_median < 0.05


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


def test_the_size_fit_leaves_the_body_it_fits_alone(body_cache):
    """fit_scale returns the subject as a new body; the one given keeps the model's lengths."""
    body = load_body(body_cache, "human")
    scaling, s, kmap, rig, images = exact_case(body)
    given = body.__class__.from_urdf(body.urdf_path)
    before = [given.model.jointPlacements[j].translation.copy() for j in range(given.model.njoints)]
    fit = fit_scale(given, rig, kmap.on_body(given), images)
    for j, t in enumerate(before):
        np.testing.assert_array_equal(given.model.jointPlacements[j].translation, t)
    assert fit.body is not None and fit.body is not given
    for j, g, t in zip(scaling.joints, scaling.group, scaling.t0, strict=True):
        np.testing.assert_allclose(
            fit.body.model.jointPlacements[int(j)].translation, fit.factors[g] * t
        )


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
