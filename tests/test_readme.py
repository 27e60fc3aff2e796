"""The README's Python example runs as written (on a generated sequence)."""

from __future__ import annotations

import contextlib
import io
import os
import re
from pathlib import Path

from kctrack.cli import main
from kctrack.data import bundled_urdf

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_python_example_runs(tmp_path, monkeypatch):
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    assert "Tracker(" in code
    with contextlib.redirect_stdout(io.StringIO()):
        assert (
            main(
                [
                    "simulate",
                    "--urdf",
                    "paper_chain",
                    "--out",
                    str(tmp_path),
                    "--frames",
                    "2",
                    "--stride",
                    "6",
                ]
            )
            == 0
        )
    monkeypatch.chdir(tmp_path)
    code = code.replace('"my_body.urdf"', repr(os.fspath(bundled_urdf("paper_chain"))))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    assert len(out.getvalue().strip().splitlines()) >= 2
