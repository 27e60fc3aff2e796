"""The README's Python example runs as written (on a generated sequence)."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

from kctrack.cli import main

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_python_example_runs(tmp_path, monkeypatch):
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    assert "Tracker(" in code
    demo = tmp_path / "kctrack_demo"  # what the Quickstart's demo writes, smaller
    args = ["simulate", "--urdf", "human", "--out", str(demo), "--frames", "2", "--stride", "6"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(args) == 0
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    assert len(out.getvalue().strip().splitlines()) >= 2
