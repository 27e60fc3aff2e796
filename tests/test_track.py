"""``kctrack track`` on keypoints (kctrack.commands.track): exact data, mixed-up sides."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from kctrack import Body, read_pose_csv
from kctrack.cli import main
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors
from kctrack.keypoints.keypoint_map import named_map
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections, write_detections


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
