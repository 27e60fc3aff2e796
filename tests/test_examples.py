"""Every example runs (small settings) and writes what it says."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

CASES = {
    "paper_fig2.py": (["--frames", "12"], "paper_fig2.png"),
    "paper_fig3.py": (["--frames", "12"], "paper_fig3.png"),
    "covariance_check.py": (["--draws", "20"], "covariance_check.png"),
    "root_first.py": (["--frames", "3"], None),
    "track_files.py": (["--frames", "3", "--urdf", "paper_chain"], None),
    "video_pipeline.py": (["--frames", "3"], "video_pipeline.png"),
    "static_trial_fit.py": ([], "static_trial_fit.png"),
}


def test_an_example_without_its_data_says_where_to_get_it(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "static_trial_fit.py"), "--trial", str(tmp_path / "none"),
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2 and "Pose2Sim" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()


def test_every_example_is_covered():
    assert {p.name for p in EXAMPLES.glob("*.py")} == set(CASES)


#: examples that run on the shared real data beside the checkout (CI has it; a clone may not)
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "pose2sim_static_trial"
NEEDS_SHARED = {"static_trial_fit.py"}


@pytest.mark.parametrize("name", sorted(CASES))
def test_example_runs(tmp_path, name):
    if name in NEEDS_SHARED and not SHARED.is_dir():
        pytest.skip("the shared Pose2Sim trial is not beside the checkout")
    args, png = CASES[name]
    out = ["--out", str(tmp_path)] if png else []
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args, *out],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip()
    if png:
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
        assert f"wrote {tmp_path / png}" in proc.stdout
