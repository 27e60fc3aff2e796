"""Observations from images: OpenCV optical flow sampled on a grid, through `kctrack flow`."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kctrack.cli import main
from kctrack.image_flow import grid_flow
from kctrack.io.calibration import write_calibration
from kctrack.io.observations import read_observations
from kctrack.simulate.rig import ring_rig

SHIFT = np.array([2.3, -1.4])


def textured_pair(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    texture = cv2.GaussianBlur((rng.random((240, 320)) * 255).astype(np.uint8), (0, 0), 2.0)
    M = np.float32([[1, 0, SHIFT[0]], [0, 1, SHIFT[1]]])
    moved = cv2.warpAffine(
        texture, M, (320, 240), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT
    )
    return texture, moved


def test_grid_flow_recovers_a_known_shift():
    first, second = textured_pair()
    uv, duv, weight = grid_flow(first, second, stride=6)
    inner = (uv[:, 0] > 15) & (uv[:, 0] < 305) & (uv[:, 1] > 15) & (uv[:, 1] < 225)
    assert inner.sum() > 1000
    np.testing.assert_allclose(np.median(duv[inner], axis=0), SHIFT, atol=0.1)
    assert np.all((weight > 0) & (weight <= 1)) and np.median(weight) > 0.9


@pytest.mark.parametrize("seed", [0, 1])
def test_full_resolution_flow_is_the_more_accurate(seed):
    """The default finest_scale 0 errs less on a sub-pixel shift than DIS's preset level 1."""
    first, second = textured_pair(seed)
    errors = []
    for finest_scale in (0, 1):
        uv, duv, _ = grid_flow(first, second, stride=6, finest_scale=finest_scale)
        inner = (uv[:, 0] > 15) & (uv[:, 0] < 305) & (uv[:, 1] > 15) & (uv[:, 1] < 225)
        errors.append(np.median(np.linalg.norm(duv[inner] - SHIFT, axis=1)))
    assert errors[0] < 0.8 * errors[1]
    with pytest.raises(ValueError, match="finest_scale"):
        grid_flow(first, second, stride=6, finest_scale=-1)


def test_smoothness_reaches_dis_and_a_grid_wider_than_32767_points_works():
    """A 640 x 240 image at stride 2 samples 38,400 points: more than OpenCV's remap
    takes in one row (the forward-backward check once failed on such grids, as on HD
    video at the default stride)."""
    rng = np.random.default_rng(3)
    texture = cv2.GaussianBlur((rng.random((240, 640)) * 255).astype(np.uint8), (0, 0), 2.0)
    shifted = np.roll(texture, 2, axis=1)
    flows = [grid_flow(texture, shifted, stride=2, smoothness=a) for a in (0.0, 50.0)]
    for uv, duv, _ in flows:
        assert len(uv) > 32767
        np.testing.assert_allclose(np.median(duv, axis=0), [2.0, 0.0], atol=0.05)
    assert not np.array_equal(flows[0][1], flows[1][1])
    with pytest.raises(ValueError, match="smoothness"):
        grid_flow(texture, shifted, stride=2, smoothness=-1.0)


def test_a_fractional_stride_samples_whole_pixels():
    """The flow is read at whole pixels, so those are the positions reported."""
    first, second = textured_pair()
    uv, duv, _ = grid_flow(first, second, stride=2.5)
    np.testing.assert_array_equal(uv, np.rint(uv))
    assert len(np.unique(uv[:, 0])) > 100  # about 320 / 2.5 columns
    inner = (uv[:, 0] > 15) & (uv[:, 0] < 305) & (uv[:, 1] > 15) & (uv[:, 1] < 225)
    np.testing.assert_allclose(np.median(duv[inner], axis=0), SHIFT, atol=0.1)


def test_inconsistent_flow_is_dropped():
    first, _ = textured_pair(1)
    noise = np.random.default_rng(2).integers(0, 255, first.shape, dtype=np.uint8)
    uv, _, weight = grid_flow(first, noise, stride=6, max_fb_error=0.5)
    assert len(uv) < 0.5 * (240 // 6) * (320 // 6)  # most of it fails the forward-backward check


def test_flow_command_writes_the_observation_table(tmp_path, capsys):
    rig = ring_rig(2, size=(320.0, 240.0))
    write_calibration(tmp_path / "calib.toml", rig)
    first, second = textured_pair()
    for name in rig.names:
        folder = tmp_path / name
        folder.mkdir()
        cv2.imwrite(str(folder / "000.png"), first)
        cv2.imwrite(str(folder / "001.png"), second)
    out = tmp_path / "obs.npz"
    args = [
        "flow",
        "--cameras",
        str(tmp_path / "calib.toml"),
        "--out",
        str(out),
        "--quiet",
        "--stride",
        "8",
    ]
    for name in rig.names:
        args += ["--input", f"{name}={tmp_path / name}"]
    assert main(args) == 0
    obs = read_observations(out, rig)
    assert set(np.unique(obs.camera)) == {0, 1} and np.all(obs.frame == 0)
    np.testing.assert_allclose(np.median(obs.duv, axis=0), SHIFT, atol=0.15)
    assert "flow vectors" in capsys.readouterr().out


@pytest.mark.parametrize(
    "bad, needle", [("cam9=x", "cam9"), ("cam1", "CAMERA=PATH"), ("cam1=/nonexistent", "not found")]
)
def test_flow_bad_input(tmp_path, capsys, bad, needle):
    write_calibration(tmp_path / "calib.toml", ring_rig(1))
    args = [
        "flow",
        "--cameras",
        str(tmp_path / "calib.toml"),
        "--out",
        str(tmp_path / "o.npz"),
        "--input",
        bad,
        "--quiet",
    ]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert not (tmp_path / "o.npz").exists()


@pytest.mark.parametrize(
    "option, needle", [("--smoothness=-1", "smoothness"), ("--finest-scale=-1", "finest_scale")]
)
def test_flow_bad_settings_exit_2(tmp_path, capsys, option, needle):
    write_calibration(tmp_path / "calib.toml", ring_rig(1, size=(320.0, 240.0)))
    first, second = textured_pair()
    (tmp_path / "cam1").mkdir()
    for k, image in enumerate((first, second)):
        cv2.imwrite(str(tmp_path / "cam1" / f"{k}.png"), image)
    args = ["flow", "--cameras", str(tmp_path / "calib.toml"), "--out", str(tmp_path / "o.npz")]
    assert main([*args, "--input", f"cam1={tmp_path / 'cam1'}", option, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert not (tmp_path / "o.npz").exists()


def test_video_files_are_read_frame_by_frame(tmp_path):
    from kctrack.image_flow import read_frames

    first, second = textured_pair()
    path = tmp_path / "cam.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (320, 240), False)
    if not writer.isOpened():
        pytest.skip("this OpenCV build writes no MJPG video")
    for image in (first, second, first):
        writer.write(image)
    writer.release()
    frames = list(read_frames(path))
    assert len(frames) == 3 and frames[0].shape == (240, 320)
    assert np.abs(frames[0].astype(float) - first).mean() < 10  # MJPG is lossy


def test_image_folders_are_read_in_natural_order(tmp_path):
    """frame2 comes before frame10, with or without zero padding."""
    from kctrack.image_flow import read_frames

    for k in (10, 2, 1):
        cv2.imwrite(str(tmp_path / f"frame{k}.png"), np.full((4, 5), 10 * k, np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    assert [int(image[0, 0]) for image in read_frames(tmp_path)] == [10, 20, 100]


def write_images(folder, images):
    folder.mkdir()
    for k, image in enumerate(images):
        cv2.imwrite(str(folder / f"{k}.png"), image)


@pytest.mark.parametrize("case", ["twice", "size", "counts"])
def test_flow_refuses_inputs_that_do_not_fit_the_calibration(tmp_path, capsys, case):
    rig = ring_rig(2, size=(320.0, 240.0))
    write_calibration(tmp_path / "calib.toml", rig)
    first, second = textured_pair()
    write_images(tmp_path / "cam1", (first, second))
    if case == "size":
        big = cv2.resize(first, (640, 480))
        write_images(tmp_path / "cam2", (big, big))
    elif case == "counts":
        write_images(tmp_path / "cam2", (first, second, first))
    else:
        write_images(tmp_path / "cam2", (first, second))
    second_input = "cam1" if case == "twice" else "cam2"
    out = tmp_path / "o.npz"
    args = ["flow", "--cameras", str(tmp_path / "calib.toml"), "--out", str(out), "--quiet",
            "--input", f"cam1={tmp_path / 'cam1'}",
            "--input", f"{second_input}={tmp_path / second_input}"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    needle = {"twice": "given twice", "size": "calibrated for", "counts": "numbers of images"}
    assert len(err) == 1 and needle[case] in err[0]
    assert not out.exists()


def test_lucas_kanade_at_the_body_pixels_against_dis_and_the_truth():
    """A rendered pair (the bundled human moving, blurred and noisy): the same pixels.

    Exact displacements: each pixel's ray cast at the first pose, its point
    projected at the second. Measured: Lucas-Kanade median 0.121 px (90th
    percentile 0.310), DIS 0.145 (0.315), on 1358 pixels.
    """
    import cv2

    from kctrack import Body
    from kctrack.association import RayCaster
    from kctrack.data import bundled_urdf
    from kctrack.simulate.motion import smooth_motion
    from kctrack.simulate.observe import displaced_pixels
    from kctrack.simulate.render import render
    from kctrack.simulate.rig import body_center, ring_rig
    from kctrack.trial.body_flow import BodyRegions, RegionFlowSettings, region_flow

    body = Body.from_urdf(bundled_urdf("human"))
    rng = np.random.default_rng(0)
    q0 = body.neutral()
    q0[2] = 1.0
    qs = smooth_motion(body, 2, 60.0, rng, amplitude=0.3, q_start=q0)
    rig = ring_rig(1, 3.5, body_center(body, qs[0]), size=(1088.0, 1920.0), focal=1700.0)
    caster, regions, cam = RayCaster(body), BodyRegions(body), rig.cameras[0]
    pair = []
    for q in qs:
        image = cv2.GaussianBlur(render(caster, body, q, rig, 0).astype(float), (0, 0), 0.7)
        pair.append(np.clip(image + rng.normal(0, 3.0, image.shape), 0, 255).astype(np.uint8))
    box = regions.box(qs[0], cam, 0.15)

    def errors(method: str) -> np.ndarray:
        uv, duv, _ = region_flow(
            pair[0], pair[1], box, RegionFlowSettings(method=method),
            lambda shape: regions.part_labels(qs[0], cam, box, shape),
        )  # fmt: skip
        rows, uv1 = displaced_pixels(caster, rig, qs[0], qs[1], np.zeros(len(uv), int), uv)
        return np.linalg.norm(duv[rows] - (uv1 - uv[rows]), axis=1)

    lk, dis = errors("lk"), errors("dis")
    assert len(lk) > 0.9 * len(dis) > 500
    assert np.median(lk) < 0.14 and np.percentile(lk, 90) < 0.34
    assert np.median(lk) <= np.median(dis)
    assert np.percentile(lk, 90) <= 1.05 * np.percentile(dis, 90)


def test_a_video_backend_that_takes_no_thread_count_still_opens(tmp_path, monkeypatch):
    """``read_frames(threads=...)`` asks for a decoder thread count; a backend that refuses
    the request gets the video opened as before, every image read."""
    import kctrack.image_flow as flow

    path = tmp_path / "v.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (64, 48))
    for k in range(5):
        writer.write(np.full((48, 64, 3), 40 * k, np.uint8))
    writer.release()
    real = cv2.VideoCapture
    asked = []

    class Refusing:
        def __new__(cls, *args):  # noqa: ANN002, ANN204
            asked.append(len(args))
            if len(args) == 3 and args[2]:  # with parameters: as a backend that takes none
                return real()  # not opened
            return real(*args)

    monkeypatch.setattr(flow.cv2, "VideoCapture", Refusing)
    frames = list(flow.read_frames(path, threads=1))
    assert len(frames) == 5 and asked == [3, 1]
