"""The distribution ships every package of the source tree (pyproject.toml's list)."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_under_kctrack_is_in_the_distribution():
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for init in (ROOT / "kctrack").rglob("__init__.py")
        if "__pycache__" not in init.parts
    }
    assert found <= listed, f"not shipped by pip install: {sorted(found - listed)}"
