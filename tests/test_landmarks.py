"""Where the subject's keypoints sit on its segments (kctrack.fitting.landmarks)."""

from __future__ import annotations

import numpy as np
from conftest import load_body
from keypoint_cases import rig3, standing

from kctrack.fitting.landmarks import fitted_map, offset_jacobian, offset_spread
from kctrack.fitting.scale import BodyScaling, fit_scale
from kctrack.fitting.start_pose import fit_start_pose
from kctrack.keypoints.keypoint_map import BodyKeypoints, named_map
from kctrack.keypoints.selection import projected_keypoints
from kctrack.motion.fused_kernels import PackedRig

#: how far the poses range over the joints' limits (1: all of it)
MOTION = 0.8


def subject_images(body, offsets_std, rng, images=12, sigma=0.5):
    """A scaled subject whose BODY_25B keypoints sit ``offsets_std`` [m] off the landmarks.

    Returns the true keypoints on the subject, its factors and the detections
    of ``images`` random poses in 3 cameras with ``sigma`` px of noise.
    """
    truth = body.__class__.from_urdf(body.urdf_path)
    scaling = BodyScaling.of(truth)
    s = rng.uniform(0.92, 1.08, len(scaling.names))
    scaling.place(truth, s)
    kmap = named_map("BODY_25B", body)
    scaled = scaling.keypoints(kmap.on_body(truth), s)
    kp_true = BodyKeypoints(kmap, scaled.joint, scaled.local + rng.normal(0, offsets_std, (25, 3)))
    rig = rig3()
    detections = {}
    for f in range(images):
        q = truth.random_configuration(rng, MOTION)
        q[:7] = standing(truth, rng)[:7]
        world = kp_true.world_points(truth, q)
        views = []
        for cam in rig:
            person = np.zeros((25, 3))
            person[kmap.indices, :2] = cam.project(world) + rng.normal(0, sigma, (25, 2))
            person[kmap.indices, 2] = 1.0
            views.append(person[None])
        detections[f] = views
    return kp_true, s, rig, kmap, detections


def test_the_landmark_fit_recovers_a_subjects_keypoints_on_its_segments(body_cache):
    """Offsets of 2 cm per axis drawn per keypoint, 12 images to fit on, 4 new ones.

    What the images determine is where each keypoint sits on the kinematic
    chain (an offset in a frame whose joint no keypoint sees, a wrist's, is
    the same as that joint's angle), so the test is the one tracking needs:
    the fitted subject fits new images of it at the detector's noise.
    """
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(11)
    kp_true, s, rig, kmap, detections = subject_images(body, 0.02, rng, images=16)
    train = {f: detections[f] for f in range(12)}
    medians = {}
    for landmarks in (False, True):
        fitted = body.__class__.from_urdf(body.urdf_path)
        fit = fit_scale(fitted, rig, kmap.on_body(fitted), train, landmarks=landmarks)
        d = [np.concatenate(fit_start_pose(fit.body, rig, fit.keypoints, detections[f]).residuals)
             for f in range(12, 16)]  # fmt: skip
        medians[landmarks] = float(np.median(np.concatenate(d)))
    # 0.5 px of noise: a median distance of 0.59 px where the model is right
    # (measured: 3.25 px with the bundled landmarks, 0.68 px with the fitted ones)
    assert medians[False] > 2.5
    assert medians[True] < 0.8
    assert fit.spread > 0.01  # the images tell that the keypoints are off their landmarks


def test_keypoints_on_their_landmarks_stay_there(body_cache):
    """Offsets of zero: the spread the images give shrinks, and so do the fitted offsets."""
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(12)
    kp_true, s, rig, kmap, detections = subject_images(body, 0.0, rng, sigma=2.0)
    fitted = body.__class__.from_urdf(body.urdf_path)
    fit = fit_scale(fitted, rig, kmap.on_body(fitted), detections)
    moved = np.linalg.norm(fit.offsets, axis=1) * 1e3
    # measured: spread 2 mm (the range's floor), offsets a median 1.2 mm (2 px of noise)
    assert fit.spread < 0.005 and np.median(moved) < 2.0


def test_offset_jacobian_matches_finite_differences(body_cache):
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(2)
    kp = named_map("BODY_25B", body).on_body(body)
    q = standing(body, rng)
    rig = PackedRig.from_rig(rig3())
    J = offset_jacobian(body, kp, rig, q)
    h = 1e-6
    for k in (0, 9, 20):
        for a in range(3):
            d = np.zeros((len(kp), 3))
            d[k, a] = h
            moved = BodyKeypoints(kp.map, kp.joint, kp.local + d)
            plus = projected_keypoints(moved.world_points(body, q), rig)
            base = projected_keypoints(kp.world_points(body, q), rig)
            np.testing.assert_allclose((plus - base)[:, k] / h, J[:, k, :, a], atol=1e-3)


def test_the_fitted_map_reads_back_to_the_same_points(body_cache, tmp_path):
    from kctrack.io.keypoint_map_toml import read_keypoint_map, write_keypoint_map

    body = load_body(body_cache, "human")
    kp = named_map("BODY_25B", body).on_body(body)
    moved = BodyKeypoints(kp.map, kp.joint, kp.local + 0.01)
    write_keypoint_map(tmp_path / "map.toml", fitted_map(body, moved))
    back = read_keypoint_map(tmp_path / "map.toml").on_body(body)
    np.testing.assert_allclose(back.local, moved.local, atol=1e-12)


def test_the_spread_update_counts_only_what_the_images_determine():
    delta = np.full((10, 3), 0.01)
    # every component determined (posterior variance ~0): spread = RMS offset
    assert np.isclose(offset_spread(delta, np.eye(30) * 1e-12, 0.03), 0.01)
    # none determined (posterior = prior): the spread stays
    assert offset_spread(delta, np.eye(30) * 0.03**2, 0.03) == 0.03
