"""Benchmarks that run on the shared real trial say so when it is not there (a user's clone)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
#: benchmarks that take the shared trial as ``--trial``
WITH_TRIAL = ["camera_refinement.py", "input_probe.py", "real_trial.py", "run_speed.py",
              "sync_cameras.py"]  # fmt: skip


@pytest.mark.parametrize("name", WITH_TRIAL)
def test_a_missing_trial_is_a_usage_error(tmp_path, name):
    proc = subprocess.run(
        [sys.executable, str(BENCHMARKS / name), "--trial", str(tmp_path / "none")],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and str(tmp_path / "none") in proc.stderr
    assert not proc.stdout.strip()  # refused before any work


@pytest.mark.parametrize("name", ["opensim_conventions.py", "real_trial.py"])
def test_a_missing_pose2sim_interpreter_is_a_usage_error(tmp_path, name):
    args = ["--pose2sim-python", str(tmp_path / "no-python")]
    if name == "real_trial.py":
        trial = tmp_path / "trial"
        (trial / "calibration").mkdir(parents=True)
        (trial / "calibration" / "calibration.toml").write_text("")
        args += ["--trial", str(trial)]
    proc = subprocess.run([sys.executable, str(BENCHMARKS / name), *args],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and str(tmp_path / "no-python") in proc.stderr
    assert not proc.stdout.strip()
