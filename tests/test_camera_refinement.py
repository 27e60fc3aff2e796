"""Cameras refined from the person (:mod:`kctrack.fitting.cameras`): derivatives and recovery."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_body
from keypoint_cases import standing

from kctrack.camera.projection_jacobian import pixel_jacobian_wrt_camera
from kctrack.camera.rig import Rig
from kctrack.fitting.cameras import CameraRefinementError, refine_cameras
from kctrack.fitting.start_pose import fit_start_pose
from kctrack.keypoints.keypoint_map import named_map
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections
from kctrack.simulate.rig import ring_rig

DISTORTION = np.array([-0.12, 0.03, 4e-4, -3e-4, 0.01])


def test_pixel_jacobian_wrt_the_camera_motion_matches_finite_differences():
    rng = np.random.default_rng(0)
    camera = ring_rig(1, 3.0, np.zeros(3), height=0.4, distortion=DISTORTION).cameras[0]
    points = rng.uniform(-0.6, 0.6, (20, 3))
    J = pixel_jacobian_wrt_camera(camera, points)
    h = 1e-6
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        numeric = (camera.moved(e).project(points) - camera.moved(-e).project(points)) / (2 * h)
        np.testing.assert_allclose(J[:, :, k], numeric, rtol=1e-6, atol=1e-5)  # px/rad, px/m


def test_moving_a_camera_composes():
    camera = ring_rig(1, 3.0, np.zeros(3)).cameras[0]
    a, b = np.r_[0.01, -0.02, 0.005, 0.03, 0.0, -0.01], np.r_[-0.004, 0.0, 0.01, 0.0, 0.02, 0.0]
    twice = camera.moved(a).moved(b)
    points = np.random.default_rng(1).uniform(-0.5, 0.5, (5, 3))
    # X_c'' = exp(b) (exp(a) X_c + t_a) + t_b
    Xc = camera.to_camera(points)
    Ra, Rb = (camera.moved(np.r_[v[:3], 0, 0, 0]).R @ camera.R.T for v in (a, b))
    expected = (Xc @ Ra.T + a[3:]) @ Rb.T + b[3:]
    np.testing.assert_allclose(twice.to_camera(points), expected, atol=1e-12)
    np.testing.assert_allclose(camera.moved(np.zeros(6)).to_camera(points), Xc, atol=1e-12)


def _rendered(body_cache, images: int = 8, seed: int = 3):
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(seed)
    rig = ring_rig(4, 3.5, np.array([0.0, 0.0, 0.9]), height=0.6, distortion=DISTORTION)
    kmap = named_map("BODY_25B", body)
    qs = [standing(body, rng) for _ in range(images)]
    exact = DetectorSettings(noise=0.0, missing=0, junk=0)
    detections = [simulate_detections(body, rig, q[None], kmap, rng, exact)[0] for q in qs]
    return body, rig, kmap.on_body(body), qs, detections


def _fit(body, rig, kp, detections):
    starts = [fit_start_pose(body, rig, kp, d, starts=2).q for d in detections]
    mapped = [
        [kp.select(p) if p.size else np.zeros((0, len(kp), 3)) for p in d] for d in detections
    ]
    return refine_cameras(body, rig, kp, mapped, starts)


def _change(a, b):
    """The rotation [deg] from camera ``a`` to ``b`` and how far the centre moved [mm]."""
    angle = np.degrees(np.arccos(np.clip((np.trace(b.R @ a.R.T) - 1) / 2, -1, 1)))
    return angle, np.linalg.norm(b.center - a.center) * 1000


def test_a_turned_and_shifted_camera_is_recovered_from_exact_keypoints(body_cache):
    """One camera of four off by 1.5 deg and 40 mm: back within 0.01 deg and 1 mm, the others
    left within the same (the robust gauge keeps the world of the cameras that did not move)."""
    body, rig, kp, qs, detections = _rendered(body_cache)
    given = list(rig)
    given[2] = rig.cameras[2].moved(np.r_[np.radians([1.0, -1.1, 0.3]), 0.02, -0.03, 0.015])
    assert _change(rig.cameras[2], given[2])[0] > 1.4
    result = _fit(body, Rig(given), kp, detections)
    for true, refined in zip(rig, result.rig, strict=True):
        angle, shift = _change(true, refined)
        assert angle < 0.01 and shift < 1.0
    assert result.rotation_deg[2] > 1.4 and result.rotation_deg[[0, 1, 3]].max() < 0.01
    assert result.after_px.max() < 0.05 < result.before_px[2]
    for q, true in zip(result.poses, qs, strict=True):  # the poses in the given world
        np.testing.assert_allclose(kp.world_points(body, q), kp.world_points(body, true), atol=1e-3)


def test_the_given_calibration_stays_when_it_is_right(body_cache):
    body, rig, kp, _, detections = _rendered(body_cache, images=6, seed=4)
    result = _fit(body, rig, kp, detections)
    assert result.rotation_deg.max() < 1e-3 and result.translation_mm.max() < 0.05


def test_a_camera_that_sees_the_person_too_little_is_refused_by_name(body_cache):
    body, rig, kp, _, detections = _rendered(body_cache, images=6, seed=5)
    for d in detections[2:]:  # cam_3 sees the person in two images only
        d[3] = np.zeros((0, *d[3].shape[1:]))
    with pytest.raises(CameraRefinementError, match=rf"camera {rig.names[3]}: .* 2 of the 6"):
        _fit(body, rig, kp, detections)


def _rendered_trial(tmp_path, frames: int):
    from kctrack import Body
    from kctrack.data import bundled_urdf
    from kctrack.simulate.sequence import SimulationSettings, simulate
    from kctrack.simulate.trial import write_rendered_trial

    body = Body.from_urdf(bundled_urdf("human"))
    sim = simulate(body, SimulationSettings(frames=frames, stride=50.0, seed=3, amplitude=0.3))
    detector = DetectorSettings(noise=1.0, missing=0.0, junk=0.0)
    trial = write_rendered_trial(
        tmp_path / "session" / "trial", body, sim.qs, sim.rig, "HALPE_26",
        np.random.default_rng(0), blur=0.0, noise=0.0, detector=detector,
    )  # fmt: skip
    return trial, sim.rig


def test_run_refine_cameras_turns_a_camera_back_and_writes_its_files(tmp_path, capsys):
    """A rendered trial whose calibration has camera 1 turned by 1 deg: ``run --refine-cameras``
    finds it, writes calibration.toml (read back) and cameras.csv, and leaves the input alone."""
    import csv

    from kctrack.cli import main
    from kctrack.io.calibration import read_calibration, write_calibration

    trial, rig = _rendered_trial(tmp_path, frames=9)
    given = list(rig)
    given[1] = rig.cameras[1].moved(np.r_[np.radians([0.0, 1.0, 0.0]), 0.0, 0.0, 0.0])
    calibration = tmp_path / "session" / "calibration" / "calibration.toml"
    write_calibration(calibration, Rig(given))
    before = calibration.read_bytes()
    out = tmp_path / "out"
    argv = ["run", str(trial), "--no-scale", "--refine-cameras", "--no-overlays", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0
    assert calibration.read_bytes() == before
    refined = read_calibration(out / "calibration.toml")
    assert refined.names == rig.names
    for true, r in zip(rig, refined, strict=True):
        angle, shift = _change(true, r)
        # measured: 0.08, 0.16, 0.15 deg and 2, 7, 3 mm from the truth (3 cameras, 10 images,
        # 1 px detector noise; with exact keypoints 0.002 deg, 0.07 mm)
        assert angle < 0.25 and shift < 10.0
    with (out / "cameras.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [r["camera"] for r in rows] == rig.names
    # the contract's columns, then kctrack's extension
    assert list(rows[0]) == ["camera", "rotation_deg", "translation_mm", "reprojection_before_px",
                             "reprojection_after_px", "focal_change_percent"]  # fmt: skip
    assert all(float(r["focal_change_percent"]) == 0.0 for r in rows)
    assert 0.8 < float(rows[1]["rotation_deg"]) < 1.2
    assert float(rows[1]["reprojection_after_px"]) < float(rows[1]["reprojection_before_px"])
    assert "cameras refined on 10 images" in capsys.readouterr().err


def test_run_refine_cameras_on_too_few_images_exits_2_with_one_line(tmp_path, capsys):
    from kctrack.cli import main

    trial, rig = _rendered_trial(tmp_path, frames=3)
    from kctrack.io.calibration import write_calibration

    write_calibration(tmp_path / "session" / "calibration" / "calibration.toml", rig)
    out = tmp_path / "out"
    argv = ["run", str(trial), "--no-scale", "--refine-cameras", "--no-overlays", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot refine the cameras: 4 image(s) with keypoints" in err[0]
    assert not out.exists()


def test_pixel_jacobian_wrt_the_focal_scale_matches_finite_differences():
    from kctrack.camera.projection_jacobian import pixel_jacobian_wrt_focal_scale

    camera = ring_rig(1, 3.0, np.zeros(3), height=0.4, distortion=DISTORTION).cameras[0]
    points = np.random.default_rng(2).uniform(-0.6, 0.6, (20, 3))
    h = 1e-6
    numeric = (camera.with_focal_scale(np.exp(h)).project(points)
               - camera.with_focal_scale(np.exp(-h)).project(points)) / (2 * h)  # fmt: skip
    np.testing.assert_allclose(pixel_jacobian_wrt_focal_scale(camera, points), numeric, atol=1e-5)


def test_a_wrong_focal_length_is_recovered_with_the_focal_option(body_cache):
    """Camera 2's focal lengths 3 % long and it turned by 0.5 deg: both back from exact keypoints
    (without the option the focal error stays, spread over the pose of the camera). The given
    calibration's prior keeps a trace of the error: 0.02 % of the focal length on these 8 poses."""
    body, rig, kp, qs, detections = _rendered(body_cache, images=8, seed=6)
    given = list(rig)
    given[2] = (
        rig.cameras[2].moved(np.r_[np.radians([0.0, 0.5, 0.0]), 0, 0, 0]).with_focal_scale(1.03)
    )
    starts = [fit_start_pose(body, Rig(given), kp, d, starts=2).q for d in detections]
    empty = np.zeros((0, len(kp), 3))
    mapped = [[kp.select(p) if p.size else empty for p in d] for d in detections]
    result = refine_cameras(body, Rig(given), kp, mapped, starts, focal=True)
    np.testing.assert_allclose(result.rig.cameras[2].matrix, rig.cameras[2].matrix, rtol=3e-4)
    assert abs(result.focal_percent[2] + 100 * (1 - 1 / 1.03)) < 0.03
    for true, refined in zip(rig, result.rig, strict=True):
        angle, shift = _change(true, refined)
        assert angle < 0.01 and shift < 1.0
    assert result.after_px.max() < 0.05


def test_run_refine_focal_finds_a_focal_length_that_is_off(tmp_path, capsys):
    import csv

    from kctrack.cli import main
    from kctrack.io.calibration import read_calibration, write_calibration

    trial, rig = _rendered_trial(tmp_path, frames=9)
    given = list(rig)
    given[1] = rig.cameras[1].with_focal_scale(1.02)
    write_calibration(tmp_path / "session" / "calibration" / "calibration.toml", Rig(given))
    out = tmp_path / "out"
    argv = ["run", str(trial), "--no-scale", "--refine-focal", "--no-overlays", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0
    with (out / "cameras.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    refined = read_calibration(out / "calibration.toml")
    # measured: 2 % off, back within 0.6 % (-1.36 % against -1.96 %; 1 px noise, 10 images, 3
    # cameras: a focal error is nearly a move along the optical axis, and this rendered motion,
    # from the body's zero pose, shows the cameras little depth)
    np.testing.assert_allclose(refined.cameras[1].matrix[0, 0], rig.cameras[1].matrix[0, 0],
                               rtol=7e-3)  # fmt: skip
    assert abs(float(rows[1]["focal_change_percent"]) + 100 * (1 - 1 / 1.02)) < 0.7
    assert "focal" in capsys.readouterr().err
