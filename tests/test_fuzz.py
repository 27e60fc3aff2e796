"""Property-based fuzzing of the readers and of ``kctrack track`` (hypothesis).

Valid files of a small generated sequence are truncated, mutated or replaced
by random bytes. Every outcome must be a success or kctrack's own error: for
the readers a :class:`~kctrack.exceptions.KctrackError`, for the command exit
0, or exit 2 with one line and no traceback, never a partial output, never a
changed input. Each test prints how many cases it ran.
"""

from __future__ import annotations

import contextlib
import io
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kctrack.cli import main
from kctrack.exceptions import KctrackError

FILES = ("calibration.toml", "observations.csv", "observations.npz", "start.csv", "kp.json")


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """A 3-frame paper-chain sequence in both observation formats, and one keypoint file."""
    out = tmp_path_factory.mktemp("fuzz")
    args = ["simulate", "--urdf", "paper_chain", "--out", str(out), "--frames", "3",
            "--stride", "8", "--seed", "5"]  # fmt: skip
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(args) == 0
        assert main([*args[:4], str(out / "csv"), *args[5:], "--format", "csv"]) == 0
    shutil.copy(out / "csv" / "observations.csv", out / "observations.csv")
    (out / "kp.json").write_text(
        '{"people": [{"pose_keypoints_2d": [10.5, 20.0, 0.9, 0, 0, 0, 300, 200, 0.4]}]}'
    )
    return out


@st.composite
def mutated(draw, data: bytes) -> bytes:
    """``data`` truncated, with bytes flipped, inserted or deleted, or random bytes instead."""
    kind = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "random"]))
    if kind == "random":
        return draw(st.binary(max_size=512))
    if kind == "truncate":
        return data[: draw(st.integers(0, max(len(data) - 1, 0)))]
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 8))):
        at = draw(st.integers(0, max(len(out) - 1, 0)))
        if kind == "flip" and out:
            out[at] = draw(st.integers(0, 255))
        elif kind == "insert":
            out[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif out:
            del out[at : at + draw(st.integers(1, 16))]
    return bytes(out)


def read(name: str, path: Path, base: Path) -> None:
    from kctrack import Body, read_calibration, read_observations, read_pose_csv
    from kctrack.data import body_urdf
    from kctrack.io.openpose import read_openpose_json

    if name == "calibration.toml":
        read_calibration(path)
    elif name.startswith("observations"):
        read_observations(path, read_calibration(base / "calibration.toml"))
    elif name == "start.csv":
        read_pose_csv(path, Body.from_urdf(body_urdf("paper_chain")))
    else:
        read_openpose_json(path)


@pytest.mark.parametrize("name", FILES)
def test_readers_succeed_or_raise_kctracks_own_error(base, tmp_path_factory, name):
    original = (base / name).read_bytes()
    cases = []

    @settings(
        max_examples=100, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck)
    )
    @given(data=mutated(original))
    def check(data: bytes) -> None:
        folder = tmp_path_factory.mktemp("r")
        path = folder / name
        path.write_bytes(data)
        cases.append(1)
        try:
            with warnings.catch_warnings():  # a warning is a legitimate outcome
                warnings.simplefilter("ignore")
                read(name, path, base)
        except KctrackError:
            pass

    check()
    print(f"{name}: {len(cases)} mutated files read")
    assert len(cases) >= 50


def test_track_exits_0_or_2_with_one_line_no_partial_output_no_changed_input(
    base, tmp_path_factory, capsys
):
    originals = {n: (base / n).read_bytes() for n in FILES[:4]}
    cases, outcomes = [], {0: 0, 2: 0}

    @settings(
        max_examples=100, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck)
    )
    @given(name=st.sampled_from(FILES[:4]), data=st.data())
    def check(name: str, data: st.DataObject) -> None:
        folder = tmp_path_factory.mktemp("t")
        for n, content in originals.items():
            (folder / n).write_bytes(content)
        (folder / name).write_bytes(data.draw(mutated(originals[name])))
        inputs = {n: (folder / n).read_bytes() for n in originals}
        obs = "observations.csv" if name == "observations.csv" else "observations.npz"
        out = folder / "poses.csv"
        args = ["track", "--urdf", "paper_chain", "--cameras", str(folder / "calibration.toml"),
                "--observations", str(folder / obs), "--initial", str(folder / "start.csv"),
                "--out", str(out), "--quiet"]  # fmt: skip
        capsys.readouterr()
        code = main(args)
        captured = capsys.readouterr()
        cases.append(1)
        assert code in (0, 2), captured.err
        outcomes[code] += 1
        if code == 2:
            err = captured.err.strip().splitlines()
            assert len(err) == 1 and "Traceback" not in captured.err
            assert not out.exists()
        else:
            assert np.isfinite(np.loadtxt(out, delimiter=",", skiprows=1)).all()
        assert not list(folder.glob(".*.tmp"))
        assert {n: (folder / n).read_bytes() for n in originals} == inputs

    check()
    print(f"track: {len(cases)} runs on mutated inputs: {outcomes[0]} exit 0, {outcomes[2]} exit 2")
    assert len(cases) >= 50
