"""``kctrack batch`` on a generated session tree, on a local Dask cluster (loopback only)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from session_tree import TRIAL, make_session

from kctrack.cli import main
from kctrack.trial.batch import discover

pytest.importorskip("distributed")
needs_trial = pytest.mark.skipif(not TRIAL.is_dir(), reason="the shared trial is not beside")


def test_discovery_finds_trials_their_participant_and_static(tmp_path):
    for rel in ("P01/P01_Static/videos", "P01/P01_Static/pose", "P01/T01/videos", "P01/T01/pose",
                "P02/run_a/videos", "P02/run_a/pose", "P02/notes"):  # fmt: skip
        (tmp_path / rel).mkdir(parents=True)
    (tmp_path / "P01" / "calibration").mkdir()
    jobs = {str(j.relative): j for j in discover(tmp_path)}
    assert set(jobs) == {"P01/P01_Static", "P01/T01", "P02/run_a"}
    assert jobs["P01/P01_Static"].is_static and jobs["P01/T01"].static is jobs["P01/P01_Static"]
    assert jobs["P02/run_a"].static is None  # no static trial: scaled on itself
    named = {str(j.relative): j for j in discover(tmp_path, static_name="T01")}
    assert named["P01/T01"].is_static and named["P01/P01_Static"].static is named["P01/T01"]


def read_summary(out: Path) -> dict[str, dict[str, str]]:
    with open(out / "summary.csv") as handle:
        return {row["trial"]: row for row in csv.DictReader(handle)}


@needs_trial
def test_batch_runs_isolates_failures_resumes_and_summarises(tmp_path, capsys):
    root = make_session(tmp_path / "session", participants=1, trials=2, frames=3)
    (root / "P01" / "T02" / "videos" / "cam02.mp4").write_bytes(b"not a video")  # corrupt
    out = tmp_path / "out"
    args = ["batch", str(root), "--out", str(out), "--workers", "2"]
    assert main(args) == 0
    rows = read_summary(out)
    assert set(rows) == {"P01/P01_static", "P01/T01", "P01/T02"}
    assert rows["P01/P01_static"]["status"] == "ok" and rows["P01/T01"]["status"] == "ok"
    assert rows["P01/T02"]["status"] == "failed" and "cam02.mp4" in rows["P01/T02"]["reason"]
    assert Path(rows["P01/T02"]["log"]).is_file()
    assert int(rows["P01/T01"]["frames"]) == 3 and float(rows["P01/T01"]["seconds"]) > 0
    assert (out / "P01" / "T01" / "poses.csv").is_file() and (out / "summary.html").is_file()
    # T01 tracked with the static trial's subject, not scaled again
    assert not (out / "P01" / "T01" / "subject.urdf").exists()
    assert (out / "P01" / "P01_static" / "subject.urdf").is_file()
    capsys.readouterr()
    assert main(args) == 0  # again: nothing to redo but the failed trial
    rows = read_summary(out)
    assert rows["P01/T01"]["status"] == "skipped" and rows["P01/P01_static"]["status"] == "skipped"
    assert rows["P01/T02"]["status"] == "failed"
    # the skipped rows keep the earlier run's figures
    assert (
        int(rows["P01/T01"]["frames"]) == 3 and float(rows["P01/T01"]["keypoint_residual_px"]) > 0
    )
    # the session's Config.toml shaped every result: changing it redoes them all
    config = root / "Config.toml"
    config.write_text(config.read_text().replace("frame_rate = 60", "frame_rate = 50"))
    capsys.readouterr()
    assert main(args) == 0
    rows = read_summary(out)
    assert rows["P01/T01"]["status"] == "ok" and rows["P01/P01_static"]["status"] == "ok"
    (root / "P01" / "T02").rename(tmp_path / "gone")  # only good trials left: no work at all
    capsys.readouterr()
    assert main(args) == 0
    assert "nothing to do" in capsys.readouterr().err


@needs_trial
def test_batch_refuses_outputs_among_the_trials_inputs(tmp_path, capsys):
    root = make_session(tmp_path / "session", participants=1, trials=1, frames=3)
    for out in (root, root / "P01" / "T01" / "results"):
        assert main(["batch", str(root), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "among its inputs" in err[0]
    assert not (root / "P01" / "T01" / "results").exists()
