"""``kctrack run`` on a stretch of the shared real balancing trial: the body fits the detections.

The trial (Pose2Sim's demo, 4 cameras, a man balancing on a beam, a
bystander in two cameras) is copied from image 60 on, where the man lifts
his arms (the left wrist was lost there before the chains were re-acquired).
Measured against each camera's detections of the man (confidence > 0.3),
median distance of the body's keypoints as ``run`` wrote them
(``poses.csv`` on ``subject.urdf``, ``keypoint_map.toml``).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from session_tree import copy_videos

from kctrack import Body, read_calibration, read_pose_csv
from kctrack.cli import main as kctrack
from kctrack.io.keypoint_map import read_keypoint_map
from kctrack.io.openpose import KeypointFolders

TRIAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "pose2sim_balancing_trial"
pytestmark = pytest.mark.skipif(not TRIAL.is_dir(), reason="the shared trial is not beside")
FIRST, COUNT = 60, 24


def stretch(target: Path) -> Path:
    """Images ``FIRST`` .. ``FIRST + COUNT - 1`` of the trial as a trial of their own."""
    shutil.copytree(TRIAL / "calibration", target / "calibration")
    shutil.copy(TRIAL / "Config.toml", target / "Config.toml")
    copy_videos(TRIAL, target, COUNT, FIRST)
    for folder in sorted((TRIAL / "pose").iterdir()):
        (target / "pose" / folder.name).mkdir(parents=True)
        for k in range(COUNT):
            name = f"{folder.name.split('_')[0]}.{FIRST + k:04d}.json"
            shutil.copy(folder / name, target / "pose" / folder.name / f"{k:04d}.json")
    return target


def camera_medians(trial: Path, out: Path) -> list[float]:
    rig = read_calibration(next((trial / "calibration").glob("*.toml")))
    body = Body.from_urdf(out / "subject.urdf")
    kmap = read_keypoint_map(out / "keypoint_map.toml")
    kp = kmap.on_body(body)
    table = read_pose_csv(out / "poses.csv", body)
    folders = KeypointFolders.open(trial / "pose", rig)
    errors: list[list[float]] = [[] for _ in rig]
    for row, f in enumerate(table.frames):
        world = kp.world_points(body, table.configuration(body, row))
        for c, (cam, people) in enumerate(zip(rig, folders.detections(int(f)), strict=True)):
            if not people.size:
                continue
            d = np.linalg.norm(kp.select(people)[:, :, :2] - cam.project(world)[None], axis=2)
            ok = kp.select(people)[:, :, 2] > 0.3
            p = int(np.argmin([np.median(d[i][ok[i]]) if ok[i].any() else np.inf
                               for i in range(len(people))]))  # fmt: skip
            errors[c] += list(d[p][ok[p]])
    return [float(np.median(e)) for e in errors]


def test_run_fits_each_cameras_detections_of_the_real_trial(tmp_path, capsys):
    trial = stretch(tmp_path / "trial")
    assert kctrack(["run", str(trial), "--out", str(tmp_path / "out")]) == 0
    medians = camera_medians(trial, tmp_path / "out")
    # measured: 17.9, 9.4, 19.6, 12.4 px (Pose2Sim's triangulation: 11.9, 8.1, 18.7, 8.9 over
    # the whole trial); the bounds are those with a quarter more
    for median, bound in zip(medians, (22.0, 12.0, 24.5, 15.5), strict=True):
        assert median < bound


def test_refined_cameras_fit_each_cameras_detections_of_the_real_trial_closer(tmp_path, capsys):
    """``--refine-cameras`` on the same stretch: the body, seen through the refined cameras
    (``OUT/calibration.toml``), lies nearer every camera's detections."""
    trial = stretch(tmp_path / "trial")
    out = tmp_path / "out"
    assert kctrack(["run", str(trial), "--refine-cameras", "--no-overlays", "--out", str(out)]) == 0
    shutil.copy(out / "calibration.toml", trial / "calibration" / "Calib_qualisys.toml")
    medians = camera_medians(trial, out)
    # measured: 8.7, 7.2, 10.2, 9.5 px (17.9, 9.4, 19.6, 12.4 with the given calibration,
    # above); the bounds are those with a quarter more
    for median, bound in zip(medians, (11.0, 9.0, 12.5, 12.0), strict=True):
        assert median < bound
