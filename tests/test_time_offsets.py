"""Time offsets from the person (:mod:`kctrack.fitting.time_offsets`) and ``run --sync``."""

from __future__ import annotations

import csv
import functools
import re

import numpy as np
import pytest
from conftest import load_body

from kctrack.fitting.time_offsets import SyncError, estimate_offsets, offset_residuals
from kctrack.keypoints.keypoint_map import named_map
from kctrack.keypoints.shifted import ShiftedKeypoints
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections
from kctrack.simulate.motion import smooth_motion
from kctrack.simulate.rig import ring_rig

DISTORTION = np.array([-0.12, 0.03, 4e-4, -3e-4, 0.01])
SUB = 20  # the motion is sampled SUB times finer than the images


def test_the_offset_derivative_is_the_pixel_velocity_and_matches_finite_differences():
    rng = np.random.default_rng(0)
    camera = ring_rig(1, 3.0, np.zeros(3), height=0.4, distortion=DISTORTION).cameras[0]
    track = np.cumsum(rng.normal(0, 0.02, (12, 5, 3)), axis=0)
    image = rng.uniform(1.2, 9.7, 40)
    index = rng.integers(0, 5, 40)
    uv = rng.uniform(200, 400, (40, 2))
    r, dr = offset_residuals(camera, track, image, index, uv, 0.3)
    h = 1e-6
    ahead, behind = (
        offset_residuals(camera, track, image, index, uv, d)[0] for d in (0.3 + h, 0.3 - h)
    )
    numeric = (ahead - behind) / (2 * h)
    assert np.isfinite(r).all()
    np.testing.assert_allclose(dr, numeric, rtol=1e-6, atol=1e-4)  # px per image


def test_shifted_keypoints_interpolate_each_person_between_two_images():
    a = np.array(
        [[[10.0, 20.0, 0.9], [30.0, 40.0, 0.8]], [[500.0, 500.0, 0.9], [510.0, 505.0, 0.7]]]
    )
    b = a.copy()
    b[:, :, :2] += 4.0
    b = b[::-1]  # the people listed the other way round
    b[1, 1, 2] = 0.0  # the first person's second keypoint missed in image 1
    shifted = ShiftedKeypoints(lambda c, j: [a, b][j], [2, 2], np.array([0.0, -0.25]))
    people = shifted.camera(1, 0)  # image 0.25 of camera 1: nearer image 0
    np.testing.assert_allclose(people[0, 0, :2], [11.0, 21.0])
    np.testing.assert_allclose(people[0, 1, :2], [30.0, 40.0])  # only in image 0: as it is
    np.testing.assert_allclose(people[1, :, :2], a[1, :, :2] + 1.0)
    np.testing.assert_allclose(shifted.camera(0, 1), b)  # whole images are read as they are
    np.testing.assert_allclose(shifted.camera(1, 1), b)  # image 1.25: the last, nearest
    assert shifted.frames == [0, 1]


@functools.cache
def _motion(seed: int, frames: int, still: bool):
    from kctrack import Body
    from kctrack.data import bundled_urdf

    body = Body.from_urdf(bundled_urdf("human"))
    rng = np.random.default_rng(seed)
    if still:
        q = smooth_motion(body, 1, 30.0, rng)[0]
        return body, np.repeat(q[None], (frames + 12) * SUB, axis=0)
    return body, smooth_motion(body, (frames + 12) * SUB, 30.0 * SUB, rng, amplitude=0.4,
                               base_speed=0.4)  # fmt: skip


def _source(body, qs, rig, kmap, offsets, noise):
    """Camera ``c``'s image ``j`` shows the first camera's moment ``j + offsets[c]``."""
    settings = DetectorSettings(noise=noise, missing=0.0, junk=0.0)

    @functools.cache
    def source(c: int, j: int) -> np.ndarray:
        f = int(round((j + offsets[c] + 6) * SUB))
        rng = np.random.default_rng(1000 * c + j)
        return simulate_detections(body, rig, qs[f][None], kmap, rng, settings)[0][c]

    return source


@pytest.mark.parametrize("offsets", [(0.0, 0.0, 0.0, 0.0), (0.0, 0.3, -2.4, 4.0)])
def test_offsets_are_recovered_on_rendered_keypoints(offsets):
    """Four cameras, 40 images at 30 images/s, 1 px keypoint noise: each offset within 0.05."""
    body, qs = _motion(0, 40, still=False)
    rig = ring_rig(4, 3.5, np.array([0.0, 0.0, 0.9]), height=0.6, distortion=DISTORTION)
    kmap = named_map("BODY_25B", body)
    truth = np.array(offsets)
    found = estimate_offsets(body, rig, kmap.on_body(body),
                             _source(body, qs, rig, kmap, truth, 1.0), [40] * 4)  # fmt: skip
    # measured: within 0.003-0.03 of the truth (std 0.005-0.02)
    assert np.abs(found.offsets - truth).max() < 0.05
    assert found.offsets[0] == 0.0 and found.std[0] == 0.0 and (found.std[1:] > 0).all()


def test_an_offset_is_recovered_with_two_cameras():
    """Two cameras: the measured one lends its poses a tenth of its confidence."""
    body, qs = _motion(0, 40, still=False)
    rig = ring_rig(2, 3.5, np.array([0.0, 0.0, 0.9]), height=0.6, distortion=DISTORTION)
    kmap = named_map("BODY_25B", body)
    truth = np.array([0.0, 1.3])
    found = estimate_offsets(body, rig, kmap.on_body(body),
                             _source(body, qs, rig, kmap, truth, 1.0), [40] * 2)  # fmt: skip
    # measured: 1.261 (1.205 with the camera's whole confidence in its poses)
    assert abs(found.offsets[1] - 1.3) < 0.05


def test_a_person_who_does_not_move_is_refused_by_camera():
    body, qs = _motion(1, 40, still=True)
    rig = ring_rig(3, 3.5, np.array([0.0, 0.0, 0.9]), height=0.6)
    kmap = named_map("BODY_25B", body)
    source = _source(body, qs, rig, kmap, np.zeros(3), 1.0)
    with pytest.raises(SyncError, match=r"cannot synchronise camera cam\d: .*barely moves"):
        estimate_offsets(body, rig, kmap.on_body(body), source, [40] * 3)


def test_too_few_images_in_common_are_refused():
    body, qs = _motion(0, 40, still=False)
    rig = ring_rig(3, 3.5, np.array([0.0, 0.0, 0.9]), height=0.6)
    kmap = named_map("BODY_25B", body)
    source = _source(body, qs, rig, kmap, np.zeros(3), 1.0)
    with pytest.raises(SyncError, match="15 images overlap in time; synchronising needs 20"):
        estimate_offsets(body, rig, kmap.on_body(body), source, [15, 40, 40])


def test_run_sync_finds_a_camera_that_started_late_and_tracks_where_all_overlap(
    tmp_path, capsys, body_cache
):
    """A rendered 3-camera trial whose cam3 lost its first 2 images (video and keypoints)."""
    import shutil

    from kctrack.cli import main
    from kctrack.io.calibration import write_calibration
    from kctrack.io.pose_table import read_pose_csv
    from kctrack.simulate.sequence import SimulationSettings, simulate
    from kctrack.simulate.trial import write_rendered_trial

    body = load_body(body_cache, "human")
    sim = simulate(body, SimulationSettings(frames=29, stride=50.0, seed=3, amplitude=0.4))
    write_calibration(tmp_path / "session" / "calibration" / "calibration.toml", sim.rig)
    detector = DetectorSettings(noise=1.0, missing=0.0, junk=0.0)
    trial = write_rendered_trial(
        tmp_path / "session" / "trial", body, sim.qs, sim.rig, "HALPE_26",
        np.random.default_rng(0), blur=0.0, noise=0.0, detector=detector,
    )  # fmt: skip
    for folder in (trial / "videos" / "cam3", trial / "pose" / "cam3_json"):
        files = sorted(folder.iterdir())
        for k, path in enumerate(files):
            if k < 2:
                path.unlink()
            else:
                shutil.move(path, path.with_name(files[k - 2].name))
    out = tmp_path / "out"
    argv = ["run", str(trial), "--no-scale", "--sync", "--no-overlays", "--quiet", "--out"]
    assert main([*argv, str(out)]) == 0
    with (out / "sync.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == ["camera", "offset_images", "std_images"]
    assert [r["camera"] for r in rows] == ["cam1", "cam2", "cam3"]
    offsets = [float(r["offset_images"]) for r in rows]
    assert offsets[0] == 0.0 and abs(offsets[1]) < 0.1 and abs(offsets[2] - 2.0) < 0.1
    table = read_pose_csv(out / "poses.csv", body)
    assert list(table.frames) == list(range(2, 30))  # where every camera has images
    said = capsys.readouterr().err
    assert re.search(rf"cam3 \+{offsets[2]:.2f} \+- \d\.\d\d", said), said
