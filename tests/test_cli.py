"""``kctrack`` commands through the contract: files in, files out, exit status 2 on bad input."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from kctrack import Body, read_pose_csv, write_pose_csv
from kctrack.cli import main
from kctrack.data import body_urdf


def simulate_args(out: Path) -> list[str]:
    return ["simulate", "--urdf", "paper_chain", "--out", str(out), "--frames", "6",
            "--stride", "5", "--seed", "3"]  # fmt: skip


@pytest.fixture(scope="module")
def sequence(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("seq")
    assert main(simulate_args(out)) == 0
    return out


def track_args(seq: Path, out: Path, **over: str) -> list[str]:
    args = {
        "--urdf": "paper_chain",
        "--cameras": str(seq / "calibration.toml"),
        "--observations": str(seq / "observations.npz"),
        "--initial": str(seq / "start.csv"),
        "--out": str(out),
    }
    args.update(over)
    return ["track", *[x for kv in args.items() for x in kv], "--quiet"]


def test_simulate_writes_the_contract_files(sequence):
    for name in ("calibration.toml", "observations.npz", "truth.csv", "start.csv"):
        assert (sequence / name).is_file()
    body = Body.from_urdf(body_urdf("paper_chain"))
    assert len(read_pose_csv(sequence / "truth.csv", body).frames) == 7
    assert len(read_pose_csv(sequence / "start.csv", body).frames) == 1


def test_simulate_is_deterministic(tmp_path, sequence):
    args = simulate_args(tmp_path)
    assert main(args) == 0
    a, b = np.load(sequence / "observations.npz"), np.load(tmp_path / "observations.npz")
    for key in a.files:
        np.testing.assert_array_equal(a[key], b[key])


def test_track_recovers_the_truth(tmp_path, sequence, capsys):
    out = tmp_path / "poses.csv"
    assert main(track_args(sequence, out) + ["--std"]) == 0
    summary = capsys.readouterr().out
    assert "tracked images 0-6 (7 images)" in summary and "median residual" in summary
    body = Body.from_urdf(body_urdf("paper_chain"))
    est, truth = read_pose_csv(out, body), read_pose_csv(sequence / "truth.csv", body)
    assert est.frames.tolist() == list(range(7))
    assert np.degrees(np.abs(est.joints - truth.joints)).max() < 1e-5
    lines = out.read_text().splitlines()
    header = lines[0].split(",")
    assert "j1_x_std" in header and "base_x_std" in header
    for name in ("j1_x_std", "base_x_std", "base_rz_std"):
        column = [float(row.split(",")[header.index(name)]) for row in lines[2:]]
        # the step's covariance scales with the residual: at numerical precision on exact data
        assert all(0.0 < v < 1e-9 for v in column)


def test_track_as_a_process(tmp_path, sequence):
    out = tmp_path / "p.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "kctrack", *track_args(sequence, out, **{"--method": "linear"})],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert out.is_file()


def test_a_closed_log_pipe_ends_the_messages_not_the_work(tmp_path, sequence):
    """``kctrack track ... 2>&1 | head -0``: the reader is gone before the first line."""
    out = tmp_path / "p.csv"
    args = [a for a in track_args(sequence, out) if a != "--quiet"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "kctrack", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )
    assert proc.stdout is not None
    proc.stdout.close()
    assert proc.wait(timeout=300) == 0
    table = read_pose_csv(out, Body.from_urdf(body_urdf("paper_chain")))
    assert len(table.frames) == 7  # the start and 6 frames


def bad_inputs(seq: Path, tmp: Path) -> dict[str, tuple[dict[str, str], str]]:
    (tmp / "broken.toml").write_text("[cam1\n")
    (tmp / "bad.urdf").write_text("<robot><link name='a'></robot>")
    start = (seq / "start.csv").read_text().splitlines()
    header = start[0].split(",")
    drop = header.index("j2_x")
    (tmp / "nojoint.csv").write_text(
        "\n".join(",".join(c for k, c in enumerate(r.split(",")) if k != drop) for r in start)
    )
    cells = start[1].split(",")
    cells[drop] = "nan"
    (tmp / "nan.csv").write_text(start[0] + "\n" + ",".join(cells) + "\n")
    (tmp / "unknown_cam.csv").write_text("frame,camera,u,v,du,dv\n0,nocam,1,1,0,0\n")
    return {
        "missing file": ({"--observations": str(tmp / "none.npz")}, "none.npz"),
        "malformed TOML": ({"--cameras": str(tmp / "broken.toml")}, "broken.toml"),
        "unknown camera": ({"--observations": str(tmp / "unknown_cam.csv")}, "nocam"),
        "NaN": ({"--initial": str(tmp / "nan.csv")}, "nan.csv"),
        "URDF does not parse": ({"--urdf": str(tmp / "bad.urdf")}, "bad.urdf"),
        "missing joint column": ({"--initial": str(tmp / "nojoint.csv")}, "j2_x"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing file",
        "malformed TOML",
        "unknown camera",
        "NaN",
        "URDF does not parse",
        "missing joint column",
    ],
)
def test_bad_input_exits_2_with_one_line_and_no_output(tmp_path, sequence, capsys, case):
    over, needle = bad_inputs(sequence, tmp_path)[case]
    out = tmp_path / "out.csv"
    assert main(track_args(sequence, out, **over)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "Traceback" not in err[0]
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.csv")]


def test_failure_mid_run_leaves_no_partial_output(tmp_path, sequence, monkeypatch):
    """The output appears only once complete: a crash while writing leaves nothing."""
    import kctrack.io.pose_table as pose_table

    def explode(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(pose_table.csv, "writer", explode)
    out = tmp_path / "o.csv"
    assert main(track_args(sequence, out)) == 2
    assert list(tmp_path.iterdir()) == []


def test_track_plot(tmp_path, sequence):
    png = tmp_path / "run.png"
    assert main(track_args(sequence, tmp_path / "p.csv") + ["--plot", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_evaluate_and_plot(tmp_path, sequence, capsys):
    out = tmp_path / "poses.csv"
    assert main(track_args(sequence, out)) == 0
    png = tmp_path / "fig.png"
    assert (
        main(
            [
                "evaluate",
                "--urdf",
                "paper_chain",
                "--truth",
                str(sequence / "truth.csv"),
                "--poses",
                str(out),
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    assert "joint RMS" in capsys.readouterr().out
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_demo_runs(tmp_path, capsys):
    assert main(["demo", "--body", "paper_chain", "--frames", "5", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "iterative" in text and "linear" in text
    assert (tmp_path / "demo.png").is_file()
    assert "no bundled HALPE_26 keypoint map" in text and not (tmp_path / "trial").exists()


def test_demo_runs_a_rendered_trial_through_run(tmp_path, capsys):
    """The Quickstart's demo, smaller: its trial goes through ``kctrack run`` to every output."""
    args = ["demo", "--frames", "2", "--trial-frames", "6", "--out", str(tmp_path)]
    assert main(args) == 0
    run = tmp_path / "trial" / "run"
    outputs = ["poses.csv", "keypoints.trc", "angles.mot", "body.bvh", "viewer.html", "report.png"]
    for name in [*outputs, "subject.urdf", "segment_lengths.csv", "overlay/cam1.mp4"]:
        assert (run / name).is_file(), name
    assert len((run / "poses.csv").read_text().splitlines()) == 1 + 7
    text = capsys.readouterr().out
    mm = float(re.search(r"keypoints ([\d.]+) mm from the truth", text).group(1))
    assert mm < 8.0  # measured 3.7 mm over these 7 images


def test_start_frame_is_honoured(tmp_path, sequence):
    body = Body.from_urdf(body_urdf("paper_chain"))
    truth = (sequence / "truth.csv").read_text().splitlines()
    (tmp_path / "start3.csv").write_text(truth[0] + "\n" + truth[4] + "\n")
    out = tmp_path / "p.csv"
    assert main(track_args(sequence, out, **{"--initial": str(tmp_path / "start3.csv")})) == 0
    assert read_pose_csv(out, body).frames.tolist() == [3, 4, 5, 6]


def test_output_starts_as_the_start_pose_was_written(tmp_path, sequence):
    """A start quaternion with qw < 0 keeps its sign in the output, and the track stays exact."""
    body = Body.from_urdf(body_urdf("paper_chain"))
    start = read_pose_csv(sequence / "start.csv", body)
    start.base[0, 3:] *= -1.0  # the same rotation
    write_pose_csv(tmp_path / "start.csv", body, start)
    out = tmp_path / "p.csv"
    assert main(track_args(sequence, out, **{"--initial": str(tmp_path / "start.csv")})) == 0
    poses, truth = read_pose_csv(out, body), read_pose_csv(sequence / "truth.csv", body)
    np.testing.assert_array_equal(poses.base[0], start.base[0])
    quat = poses.base[:, 3:]
    assert np.all(np.einsum("ij,ij->i", quat[1:], quat[:-1]) > 0.0)
    for r in range(len(poses.frames)):  # the same poses as the truth's, on the manifold
        q, q_true = poses.configuration(body, r), truth.configuration(body, r)
        assert np.abs(pin.difference(body.model, q, q_true)).max() < 1e-6


def test_unforeseen_errors_are_one_line_too(tmp_path, sequence, capsys, monkeypatch):
    import kctrack.tracking.sequence as sequence_module

    def boom(*args, **kwargs):
        raise RuntimeError("something unforeseen")

    monkeypatch.setattr(sequence_module, "track_sequence", boom)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    out = tmp_path / "o.csv"
    assert main(track_args(sequence, out)) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("kctrack: internal error (RuntimeError: something unforeseen)")
    assert "a bug in kctrack" in err[0]
    log = next(tmp_path.glob("kctrack-error-*.log"))
    assert str(log) in err[0] and "RuntimeError: something unforeseen" in log.read_text()
    assert not out.exists()


def test_a_bug_raising_valueerror_is_an_internal_error_not_bad_input(
    tmp_path, sequence, capsys, monkeypatch
):
    import kctrack.tracking.sequence as sequence_module

    def bug(*args, **kwargs):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(sequence_module, "track_sequence", bug)
    assert main(track_args(sequence, tmp_path / "o.csv")) == 1
    assert "internal error" in capsys.readouterr().err


def test_version_is_the_installed_distributions(capsys):
    import importlib.metadata

    from kctrack import __version__
    from kctrack.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"kctrack {__version__}"
    assert __version__ == importlib.metadata.version("kctrack")
