"""Paths of the bodies kctrack ships and of example-robot-data's models."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from kctrack.body.packages import example_robot_data_share
from kctrack.exceptions import KctrackError, UnknownName

#: example-robot-data models kctrack knows by a short name.
EXAMPLE_ROBOTS = {
    "erd_human": "human_description/robots/human.urdf",
    "panda": "panda_description/urdf/panda.urdf",
}


def urdf_dir() -> Path:
    """The folder of the bundled URDFs (``kctrack.urdf`` once installed)."""
    try:
        path = Path(str(resources.files("kctrack.urdf")))
        if (path / "human.urdf").is_file():
            return path
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parent.parent / "urdf"  # a source checkout


def bundled_urdf(name: str) -> Path:
    """Path of a bundled URDF by stem: ``"human"`` or ``"paper_chain"``."""
    path = urdf_dir() / f"{name}.urdf"
    if not path.is_file():
        known = [p.stem for p in urdf_dir().glob("*.urdf")]
        raise UnknownName("bundled URDF", name, known)
    return path


def example_robot_urdf(name: str) -> Path:
    """Path of an example-robot-data URDF by short name (see :data:`EXAMPLE_ROBOTS`)."""
    if name not in EXAMPLE_ROBOTS:
        raise UnknownName("example-robot-data model", name, EXAMPLE_ROBOTS)
    share = example_robot_data_share()
    if share is None:
        raise KctrackError("example-robot-data is not installed (pip install example-robot-data)")
    return share / "example-robot-data" / "robots" / EXAMPLE_ROBOTS[name]


def body_urdf(name_or_path: str) -> Path:
    """A URDF path from a path, a bundled name or an example-robot-data short name."""
    if name_or_path in EXAMPLE_ROBOTS:
        return example_robot_urdf(name_or_path)
    if Path(name_or_path).suffix == "" and (urdf_dir() / f"{name_or_path}.urdf").is_file():
        return bundled_urdf(name_or_path)
    return Path(name_or_path)
