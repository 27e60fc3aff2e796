"""Where a trial's calibration is found: ``calibration/``, else as Pose2Sim finds it."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from kctrack.trial.layout import Trial, TrialError


def trial_tree(root: Path) -> Path:
    trial = root / "S00_P00_SingleParticipant" / "S00_P00_T01_BalancingTrial"
    for sub in ("videos", "pose"):
        (trial / sub).mkdir(parents=True)
    return trial


def toml(path: Path, mtime: float) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("")
    os.utime(path, (mtime, mtime))
    return path


def test_the_pose2sim_demo_layout_finds_the_newest_toml_of_its_calib_folder(tmp_path):
    trial = trial_tree(tmp_path)
    toml(tmp_path / "S00_Calibration" / "Calib_board.toml", 1_000_000)
    newest = toml(tmp_path / "S00_Calibration" / "Calib_qualisys.toml", 2_000_000)
    (tmp_path / "calib_notes.py").write_text("")  # a file, not a folder: never taken
    assert Trial.discover(trial).calibration == newest


def test_a_calibration_folder_is_preferred_and_the_nearest_wins(tmp_path):
    trial = trial_tree(tmp_path)
    toml(tmp_path / "S00_Calibration" / "far.toml", 3_000_000)
    near = toml(trial.parent / "calibration" / "near.toml", 1_000_000)
    toml(trial.parent / "old_calib" / "other.toml", 4_000_000)
    assert Trial.discover(trial).calibration == near


def test_a_calib_folder_without_a_toml_or_above_the_session_is_no_calibration(tmp_path):
    trial = trial_tree(tmp_path / "session")
    (tmp_path / "session" / "S00_Calibration" / "intrinsics").mkdir(parents=True)
    toml(tmp_path / "old_calib" / "elsewhere.toml", 1_000_000)  # above the session
    with pytest.raises(TrialError, match="calibration"):
        Trial.discover(trial)


def test_config_keys_come_from_the_trial_else_the_nearest_level_above(tmp_path):
    trial = trial_tree(tmp_path)
    toml(tmp_path / "calibration" / "calib.toml", 1_000_000)
    (tmp_path / "Config.toml").write_text(
        "[project]\nframe_rate = 60\n[pose]\npose_model = 'Body_with_feet'\n"
    )
    (trial.parent / "Config.toml").write_text("[project]\nframe_rate = 'auto'\n")
    (trial / "Config.toml").write_text("# [pose]\n# pose_model = 'BODY_25B'\n[filtering]\n")
    found = Trial.discover(trial)
    assert found.skeleton == "HALPE_26"  # the session's, under Pose2Sim's alias
    assert found.frame_rate is None  # the participant's "auto": the videos' rate


@pytest.mark.parametrize(
    "value, expected",
    [
        ("[10, 300]", (10, 300)),
        ("'auto'", None),
        ("[]", None),
        ("[5, 2]", "bad"),
        ("[0.5, 2]", "bad"),
    ],
)
def test_the_frame_range_is_read_as_pose2sim_reads_it(tmp_path, value, expected):
    trial = trial_tree(tmp_path)
    toml(tmp_path / "calibration" / "calib.toml", 1_000_000)
    (trial / "Config.toml").write_text(f"[project]\nframe_range = {value}\n")
    if expected == "bad":
        with pytest.raises(TrialError, match="frame_range"):
            Trial.discover(trial)
    else:
        assert Trial.discover(trial).frame_range == expected
