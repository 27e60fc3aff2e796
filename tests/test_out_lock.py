"""One run at a time in an output folder, and nothing left behind when a run is stopped."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from session_tree import TRIAL, copy_trial

from kctrack.cli import main
from kctrack.out_lock import LOCK_NAME, locked


def test_a_second_run_into_a_locked_folder_is_refused_at_once(tmp_path, capsys):
    out = tmp_path / "out"
    with locked(out):
        t0 = time.perf_counter()
        assert main(["run", str(tmp_path / "trial"), "--out", str(out)]) == 2
        assert time.perf_counter() - t0 < 5.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"process {os.getpid()}" in err[0] and str(out) in err[0]
    assert not (out / LOCK_NAME).exists()  # released and removed on the way out


@pytest.mark.parametrize("inside", [".", "videos"])
def test_out_inside_the_trial_is_refused(tmp_path, capsys, inside):
    trial = tmp_path / "trial"
    (trial / "videos").mkdir(parents=True)
    assert main(["run", str(trial), "--out", str(trial / inside)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "inside the trial" in err[0]
    assert sorted(p.name for p in trial.iterdir()) == ["videos"]


@pytest.mark.skipif(not TRIAL.is_dir(), reason="the shared trial is not beside")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_stopped_run_leaves_nothing_in_its_folder(tmp_path, sig):
    trial = copy_trial(tmp_path / "trial", 11)
    (trial / "calibration").mkdir()
    for toml in (TRIAL / "calibration").glob("*.toml"):
        (trial / "calibration" / toml.name).write_bytes(toml.read_bytes())
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "kctrack", "run", str(trial), "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.time() + 60
    while time.time() < deadline and not any(Path(out).glob(".subject.urdf.*.tmp")):
        time.sleep(0.05)  # until the run has staged its first file
    assert any(Path(out).glob(".subject.urdf.*.tmp")), "the run staged nothing"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted; no output written" in err
    assert not out.exists()  # the run made the folder: it took it away again


def test_an_interrupt_a_library_swallows_is_still_an_interruption(tmp_path, monkeypatch, capsys):
    """SIGINT while a library reads a file it then reports unreadable (trimesh does so)."""
    import kctrack.commands.run as run_command

    def swallowing_run(args) -> int:
        with locked(tmp_path / "out"):
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1.0)
            except BaseException:
                raise ValueError("string is not a file") from None  # what trimesh made of it
        return 0

    monkeypatch.setattr(run_command, "run", swallowing_run)
    assert main(["run", str(tmp_path / "trial"), "--out", str(tmp_path / "out")]) == 130
    assert "interrupted; no output written" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
