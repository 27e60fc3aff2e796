"""``kctrack run`` on the shared real trial, and bad trial folders."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from kctrack.cli import main

TRIAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "pose2sim_static_trial"
needs_trial = pytest.mark.skipif(not TRIAL.is_dir(), reason="the shared trial is not beside")


@needs_trial
def test_run_on_the_shared_static_trial_writes_every_output(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(TRIAL), "--static", str(TRIAL), "--out", str(out), "--quiet"]) == 0
    for name in (
        "poses.csv",
        "keypoints.trc",
        "angles.mot",
        "report.png",
        "subject.urdf",
        "viewer.html",
        "body.bvh",
    ):
        assert (out / name).is_file(), name
    rows = (out / "poses.csv").read_text().splitlines()
    assert len(rows) == 1 + 11  # frames 0..10: the videos hold 11 images
    trc = (out / "keypoints.trc").read_text().splitlines()
    assert trc[3].startswith("Frame#\tTime\tNose") and trc[5].startswith("1\t")
    import cv2

    for camera in ("cam_01", "cam_02", "cam_03", "cam_04"):
        video = cv2.VideoCapture(str(out / "overlay" / f"{camera}.mp4"))
        assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 11
        ok, image = video.read()
        assert ok and image.shape[0] == 960  # half size: at most 960 px
    assert not list(out.rglob(".*tmp*"))
    import csv

    with open(out / "segment_lengths.csv", newline="") as handle:
        segments = list(csv.DictReader(handle))
    assert len(segments) == 8  # the bundled human's segment groups
    assert {"pelvis", "femur", "tibia", "humerus", "ulna", "torso"} == {r["link"] for r in segments}
    for row in segments:  # the factor is the lengths' ratio; its spread is known
        model_mm, fitted_mm, factor = (float(row[k]) for k in ("model_mm", "fitted_mm", "factor"))
        assert fitted_mm == pytest.approx(model_mm * factor, abs=0.1)
        assert 0.0 < float(row["factor_std"]) < 0.15
    captured = capsys.readouterr()
    assert "least determined: " in captured.err
    assert "1080 x 1920 px against the calibration's 1088 x 1920" in captured.err
    assert "11 images" in captured.out and "keypoint residual" in captured.out


@needs_trial
def test_run_tracks_only_the_images_of_the_configs_frame_range(tmp_path, capsys):
    trial = copy_trial(tmp_path)
    config = (trial / "Config.toml").read_text()
    assert "frame_range = [] #" in config
    (trial / "Config.toml").write_text(
        config.replace("frame_range = [] #", "frame_range = [2, 7] #")
    )
    out = tmp_path / "out"
    assert main(["run", str(trial), "--no-scale", "--out", str(out), "--quiet"]) == 0
    rows = (out / "poses.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == [2, 3, 4, 5, 6]
    trc = (out / "keypoints.trc").read_text().splitlines()
    assert trc[5].startswith("3\t") and trc[-1].startswith("7\t")  # Frame# k is image k - 1
    assert "images 2 to 6 only" in capsys.readouterr().err


def copy_trial(tmp_path: Path) -> Path:
    """The shared trial as a session's trial: every folder the calibration search may see is
    inside ``tmp_path`` (Pose2Sim's look reaches the session, two levels up)."""
    trial = tmp_path / "session" / "participant" / "trial"
    shutil.copytree(TRIAL, trial)
    return trial


@needs_trial
@pytest.mark.parametrize(
    "case", ["no calibration", "no videos", "a camera without video", "unequal videos"]
)
def test_bad_trial_folders_exit_2_with_one_line_and_no_output(tmp_path, capsys, case):
    trial = copy_trial(tmp_path)
    if case == "no calibration":
        shutil.rmtree(trial / "calibration")
    elif case == "no videos":
        shutil.rmtree(trial / "videos")
    elif case == "a camera without video":
        (trial / "videos" / "cam04.mp4").unlink()
    else:  # cam04's video one image short
        import cv2

        video = cv2.VideoCapture(str(trial / "videos" / "cam04.mp4"))
        frames = [video.read()[1] for _ in range(10)]
        video.release()
        (trial / "videos" / "cam04.mp4").unlink()
        h, w = frames[0].shape[:2]
        writer = cv2.VideoWriter(
            str(trial / "videos" / "cam04.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 60, (w, h)
        )
        for image in frames:
            writer.write(image)
        writer.release()
    out = tmp_path / "out"
    assert main(["run", str(trial), "--no-scale", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    needle = {
        "no calibration": "calibration",
        "no videos": "videos/",
        "a camera without video": "cam_04",
        "unequal videos": "different numbers of images",
    }
    assert needle[case] in err[0]
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("method", ["dis", "lk"])
def test_region_flow_returns_full_image_pixels(method):
    import cv2

    from kctrack.trial.body_flow import RegionFlowSettings, region_flow

    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur((rng.random((960, 1280)) * 255).astype(np.uint8), (0, 0), 2.0)
    M = np.float32([[1, 0, 4.0], [0, 1, -2.0]])  # 4 px right, 2 px up, in full pixels
    moved = cv2.warpAffine(
        texture, M, (1280, 960), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT
    )
    box = (300, 200, 1100, 900)
    settings = RegionFlowSettings(max_side=400, method=method)
    uv, duv, w = region_flow(texture, moved, box, settings)
    assert uv[:, 0].min() >= 300 - 1 and uv[:, 0].max() <= 1100 and uv[:, 1].min() >= 200 - 1
    np.testing.assert_allclose(np.median(duv, axis=0), [4.0, -2.0], atol=0.1)


def test_region_flow_keeps_only_pixels_inside_the_eroded_silhouette_and_parts():
    from kctrack import Body
    from kctrack.association import RayCaster
    from kctrack.data import bundled_urdf
    from kctrack.simulate.render import render
    from kctrack.simulate.rig import body_center, ring_rig
    from kctrack.trial.body_flow import BodyRegions, RegionFlowSettings, region_flow

    body = Body.from_urdf(bundled_urdf("human"))
    q = body.neutral()
    q[2] = 1.0
    rig = ring_rig(1, 3.0, body_center(body, q))
    cam, caster, regions = rig.cameras[0], RayCaster(body), BodyRegions(body)
    image = render(caster, body, q, rig, 0)
    box = regions.box(q, cam, 0.15)
    x0, y0, x1, y1 = box
    mask = regions.part_labels(q, cam, box, (y1 - y0, x1 - x0))  # unscaled crop
    v, u = np.nonzero(np.ones_like(mask))
    pixels = np.column_stack([u + x0, v + y0]).astype(float)
    hits = caster.cast_pixels(body.part_placements(q), rig, np.zeros(len(pixels), int), pixels)
    hit, inside = hits.hit, mask[v, u] > 0
    # the hulls hold the body and little more (measured: all of it, 1.03 times its area)
    assert np.all(inside[hit]) and inside.sum() < 1.1 * hit.sum()
    # drawn far to near, the labels name the part a ray meets first (measured: 96.5 %; 99.0 %
    # before the zero pose was OpenSim's, whose upper arms hang nearer the trunk)
    assert np.mean(mask[v, u][hit] - 1 == hits.part[hit]) > 0.95

    def flow(edge: int, part_edges: bool = False) -> np.ndarray:
        settings = RegionFlowSettings(edge=edge, part_edges=part_edges)
        uv, _, _ = region_flow(
            image, image, box, settings, lambda s: regions.part_labels(q, cam, box, s)
        )
        return uv

    everything, outline, eroded = flow(-1), flow(0), flow(4)
    inner = flow(4, part_edges=True)
    assert len(inner) < len(eroded) < len(outline) < len(everything)
    rows = np.rint(eroded).astype(int) - [x0, y0]
    assert np.all(mask[rows[:, 1], rows[:, 0]] > 0)  # an eroded pixel is inside
    # away from part boundaries: every label within 4 px is the pixel's own
    rows = np.rint(inner).astype(int) - [x0, y0]
    own = mask[rows[:, 1], rows[:, 0]]
    assert np.all(own > 0)
    for du, dv in [(4, 0), (-4, 0), (0, 4), (0, -4), (2, 2), (-2, -2)]:
        u, v = rows[:, 0] + du, rows[:, 1] + dv
        in_crop = (u >= 0) & (u < mask.shape[1]) & (v >= 0) & (v < mask.shape[0])
        assert np.all(mask[v[in_crop], u[in_crop]] == own[in_crop])


def test_run_on_a_rendered_trial_tracks_the_body(tmp_path):
    """A rendered trial (3 cameras, image folders, keypoints, calibration): run recovers it."""
    from kctrack import Body, PoseTable, read_pose_csv
    from kctrack.data import bundled_urdf
    from kctrack.evaluation import keypoint_distances
    from kctrack.keypoints.keypoint_map import named_map
    from kctrack.simulate.keypoints import DetectorSettings
    from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation
    from kctrack.simulate.trial import write_rendered_trial

    body = Body.from_urdf(bundled_urdf("human"))
    sim = simulate(body, SimulationSettings(frames=8, stride=50.0, seed=3, amplitude=0.2))
    write_simulation(tmp_path / "session" / "calibration", body, sim)  # calibration.toml there
    detector = DetectorSettings(noise=1.0, missing=0.0, junk=0.0)
    trial = write_rendered_trial(
        tmp_path / "session" / "trial", body, sim.qs, sim.rig, "HALPE_26",
        np.random.default_rng(0), blur=0.0, noise=0.0, detector=detector,
    )  # fmt: skip
    kmap = named_map("HALPE_26", body)
    out = tmp_path / "out"
    assert main(["run", str(trial), "--no-scale", "--out", str(out), "--quiet"]) == 0
    est = read_pose_csv(out / "poses.csv", body)
    truth = PoseTable.from_configurations(body, range(len(sim.qs)), list(sim.qs))
    kp = kmap.on_body(body)
    errors = keypoint_distances(est, body, kp, truth, body, kp)
    assert list(est.frames) == list(range(9))
    # measured: 3.3 mm at the start (init from one image), 1.4-1.5 mm once fused
    assert max(errors) < 0.005 and np.mean(errors[-4:]) < 0.0025


@needs_trial
def test_a_run_failing_midway_leaves_no_output(tmp_path, monkeypatch, capsys):
    """Rows are streamed to staged files: a failure at image 4 publishes nothing."""
    from kctrack.tracking.tracker import Tracker

    step, calls = Tracker.step, []

    def failing(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 4:
            raise MemoryError("simulated")
        return step(self, *args, **kwargs)

    monkeypatch.setattr(Tracker, "step", failing)
    out = tmp_path / "out"
    assert main(["run", str(TRIAL), "--no-scale", "--out", str(out), "--quiet"]) != 0
    assert len(calls) == 4
    left = [p for p in out.rglob("*") if p.is_file()] if out.exists() else []
    assert left == []
    assert not (out / "overlay").exists()  # nor the overlay writers' folder
    assert "MemoryError" in capsys.readouterr().err


def test_a_cutoff_the_image_rate_cannot_carry_is_refused_before_any_work(tmp_path, capsys):
    """``--cutoff`` at or above half the image rate: exit 2, one line, nothing written."""
    from kctrack import Body
    from kctrack.data import bundled_urdf
    from kctrack.simulate.keypoints import DetectorSettings
    from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation
    from kctrack.simulate.trial import write_rendered_trial

    body = Body.from_urdf(bundled_urdf("human"))
    sim = simulate(body, SimulationSettings(frames=3, seed=3, amplitude=0.2))
    write_simulation(tmp_path / "session" / "calibration", body, sim)
    detector = DetectorSettings(noise=1.0, missing=0.0, junk=0.0)
    trial = write_rendered_trial(
        tmp_path / "session" / "trial", body, sim.qs, sim.rig, "HALPE_26",
        np.random.default_rng(0), blur=0.0, noise=0.0, detector=detector,
    )  # fmt: skip
    out = tmp_path / "out"
    # the rendered trial's image folders carry no rate: 30 images/s, said; 15 Hz is its Nyquist
    assert main(["run", str(trial), "--cutoff", "15", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "".join(err)
    assert len(err) == 1 and "between 0 and 15 Hz" in err[0]
    assert not out.exists() or not any(out.iterdir())
