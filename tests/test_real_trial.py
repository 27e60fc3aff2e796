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
from kctrack.io.keypoint_map_toml import read_keypoint_map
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


def camera_medians(trial: Path, out: Path, points: np.ndarray | None = None) -> list[float]:
    """Each camera's median distance [px] of the body's keypoints to the man's detections.

    ``points`` (F, K, 3): world points in the map's order instead of the body's (NaN: none).
    """
    rig = read_calibration(next((trial / "calibration").glob("*.toml")))
    body = Body.from_urdf(out / "subject.urdf")
    kmap = read_keypoint_map(out / "keypoint_map.toml")
    kp = kmap.on_body(body)
    table = read_pose_csv(out / "poses.csv", body)
    folders = KeypointFolders.open(trial / "pose", rig)
    errors: list[list[float]] = [[] for _ in rig]
    for row, f in enumerate(table.frames):
        world = (
            kp.world_points(body, table.configuration(body, row)) if points is None else points[row]
        )
        for c, (cam, people) in enumerate(zip(rig, folders.detections(int(f)), strict=True)):
            if not people.size:
                continue
            d = np.linalg.norm(kp.select(people)[:, :, :2] - cam.project(world)[None], axis=2)
            ok = (kp.select(people)[:, :, 2] > 0.3) & np.isfinite(d)
            p = int(np.argmin([np.median(d[i][ok[i]]) if ok[i].any() else np.inf
                               for i in range(len(people))]))  # fmt: skip
            errors[c] += list(d[p][ok[p]])
    return [float(np.median(e)) for e in errors]


def pose2sim_points(names: tuple[str, ...]) -> np.ndarray:
    """Pose2Sim's filtered TRC of the stretch (F, K, 3) in the calibration world, map order."""
    lines = next((TRIAL / "pose-3d").glob("*_filt_butterworth.trc")).read_text().splitlines()
    markers = [n for n in lines[3].split("\t")[2:] if n]
    rows = [np.array(line.split("\t")[2 : 2 + 3 * len(markers)], float) for line in lines[5:]]
    trc = np.array(rows[FIRST : FIRST + COUNT]).reshape(COUNT, len(markers), 3)[..., [2, 0, 1]]
    out = np.full((COUNT, len(names), 3), np.nan)  # TRC is Y-up: world = (Z, X, Y)
    for k, name in enumerate(names):
        if name in markers:
            out[:, k] = trc[:, markers.index(name)]
    return out


def test_run_fits_each_cameras_detections_of_the_real_trial(tmp_path, capsys):
    """Each camera's detections within a quarter more than Pose2Sim's triangulation's (its
    filtered TRC, shipped with the trial), the real-person issue's bound."""
    trial = stretch(tmp_path / "trial")
    out = tmp_path / "out"
    assert kctrack(["run", str(trial), "--out", str(out)]) == 0
    medians = camera_medians(trial, out)
    theirs = camera_medians(
        trial, out, pose2sim_points(read_keypoint_map(out / "keypoint_map.toml").names)
    )
    # measured: 13.3, 8.7, 26.3, 9.1 px against Pose2Sim's 12.3, 8.5, 22.4, 8.6 (cam_03 is
    # outvoted by the other three, as in Pose2Sim's triangulation)
    for median, bound in zip(medians, theirs, strict=True):
        assert median < 1.25 * bound


def test_refined_cameras_fit_each_cameras_detections_of_the_real_trial_closer(tmp_path, capsys):
    """``--refine-cameras`` on the same stretch: the body, seen through the refined cameras
    (``OUT/calibration.toml``), lies nearer every camera's detections."""
    trial = stretch(tmp_path / "trial")
    out = tmp_path / "out"
    assert kctrack(["run", str(trial), "--refine-cameras", "--no-overlays", "--out", str(out)]) == 0
    shutil.copy(out / "calibration.toml", trial / "calibration" / "Calib_qualisys.toml")
    medians = camera_medians(trial, out)
    # measured: 8.6, 7.3, 11.2, 9.4 px (13.3, 8.7, 26.3, 9.1 with the given calibration,
    # above); the bounds are those with a quarter more
    for median, bound in zip(medians, (11.0, 9.0, 14.0, 12.0), strict=True):
        assert median < bound
