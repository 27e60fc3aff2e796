"""Resolution of mesh URIs (``package://``, ``file://``, relative paths)."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=1)
def example_robot_data_share() -> Path | None:
    """The ``share`` folder holding the installed ``example-robot-data`` robots.

    example-robot-data 6 ships its robots as data under
    ``site-packages/cmeel.prefix/share/example-robot-data/robots`` and no
    Python loader; giving this folder as a package dir makes
    ``package://example-robot-data/...`` resolve.
    """
    for entry in sys.path:
        share = Path(entry) / "cmeel.prefix" / "share"
        if (share / "example-robot-data" / "robots").is_dir():
            return share
    return None


def default_package_dirs(extra: Sequence[str | Path] = ()) -> list[Path]:
    """User-given package dirs first, then the installed example-robot-data."""
    dirs = [Path(d) for d in extra]
    share = example_robot_data_share()
    if share is not None:
        dirs.append(share)
    return dirs


def resolve_uri(uri: str, urdf_dir: Path, package_dirs: Sequence[Path]) -> Path | None:
    """Return the file a URDF mesh ``uri`` names, or ``None`` if none exists.

    ``package://pkg/rest`` is looked up as ``DIR/pkg/rest`` and, for a dir that
    is itself the package (``DIR`` named ``pkg``), as ``DIR/rest``.
    """
    if uri.startswith("package://"):
        package, _, rest = uri[len("package://") :].partition("/")
        for d in package_dirs:
            for candidate in (d / package / rest, d / rest if d.name == package else None):
                if candidate is not None and candidate.is_file():
                    return candidate
        return None
    if uri.startswith("file://"):
        path = Path(uri[len("file://") :])
    else:
        path = Path(uri)
    if not path.is_absolute():
        path = urdf_dir / path
    return path if path.is_file() else None
