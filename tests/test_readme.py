"""The Python API example (docs/api.md) and the README's Commands run as written."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

from kctrack.cli import main

README = Path(__file__).resolve().parent.parent / "README.md"
API = Path(__file__).resolve().parent.parent / "docs" / "api.md"


def test_readme_python_example_runs(tmp_path, monkeypatch):
    code = re.search(r"```python\n(.*?)```", API.read_text(), re.S).group(1)
    assert "Tracker(" in code
    demo = tmp_path / "kctrack_demo"  # what the Quickstart's demo writes, smaller
    args = ["simulate", "--urdf", "human", "--out", str(demo), "--frames", "2", "--stride", "6"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(args) == 0
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "docs/api.md", "exec"), {})
    assert len(out.getvalue().strip().splitlines()) >= 2


def _commands() -> list[str]:
    """The README's Commands block: one command per line, continuations joined."""
    text = README.read_text().split("## Commands", 1)[1]
    block = re.search(r"```bash\n(.*?)```", text, re.S).group(1)
    lines = [line for line in block.replace("\\\n", " ").splitlines() if line.strip()]
    return [line.strip() for line in lines if not line.strip().startswith("#")]


def test_readme_commands_run_in_order_on_the_demos_outputs(tmp_path, monkeypatch):
    """Every command of the README's Commands section, in order, as written (a smaller demo)."""
    import shlex

    monkeypatch.chdir(tmp_path)
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["demo", "--frames", "4", "--trial-frames", "6", "--out", "kctrack_demo"]) == 0
    commands = _commands()
    assert commands[0].startswith("cd ") and len(commands) >= 10
    for line in commands:
        words = shlex.split(line)
        if words[0] == "cd":
            monkeypatch.chdir(words[1])
            continue
        assert words[0] == "kctrack", line
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(words[1:]) == 0, line
    assert Path("../results/poses.csv").is_file() and Path("../batch/summary.csv").is_file()
    assert Path("poses.csv").is_file() and Path("../seq/errors.png").is_file()
