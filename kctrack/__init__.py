"""kctrack: multi-view tracking of articulated bodies modelled by kinematic chains.

Implements Sundaresan, Roy-Chowdhury and Chellappa, "Multiple view tracking
of humans modelled by kinematic chains" (ICIP 2004) on URDF bodies loaded in
Pinocchio, with 2D keypoints fused. The names below are imported on first
use (PEP 562), so ``import kctrack`` and the command line start at once.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

_WHERE = {
    "Body": "kctrack.body",
    "PoseTable": "kctrack.io.pose_table",
    "read_pose_csv": "kctrack.io.pose_table",
    "write_pose_csv": "kctrack.io.pose_table",
    "Camera": "kctrack.camera",
    "Rig": "kctrack.camera",
    "read_calibration": "kctrack.io.calibration",
    "write_calibration": "kctrack.io.calibration",
    "KctrackError": "kctrack.exceptions",
    "Observations": "kctrack.io.observations",
    "read_observations": "kctrack.io.observations",
    "write_observations": "kctrack.io.observations",
    "TrackedSequence": "kctrack.tracking.sequence",
    "track_sequence": "kctrack.tracking.sequence",
    "FrameResult": "kctrack.tracking.tracker",
    "Tracker": "kctrack.tracking.tracker",
    "TrackerOptions": "kctrack.tracking.tracker",
    "KeypointFolders": "kctrack.io.openpose",
    "load_keypoint_map": "kctrack.io.keypoint_map_toml",
    "fit_start_pose": "kctrack.fitting.start_pose",
    "fit_scale": "kctrack.fitting.scale",
}

try:  # the installed distribution's version, one place: pyproject.toml
    from importlib.metadata import PackageNotFoundError, version

    __version__ = version("kctrack")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "__version__",
    "Body",
    "Camera",
    "FrameResult",
    "KctrackError",
    "KeypointFolders",
    "Observations",
    "PoseTable",
    "Rig",
    "TrackedSequence",
    "Tracker",
    "TrackerOptions",
    "fit_scale",
    "fit_start_pose",
    "load_keypoint_map",
    "read_calibration",
    "read_observations",
    "read_pose_csv",
    "track_sequence",
    "write_calibration",
    "write_observations",
    "write_pose_csv",
]

if TYPE_CHECKING:
    from kctrack.body import Body
    from kctrack.camera import Camera, Rig
    from kctrack.exceptions import KctrackError
    from kctrack.fitting.scale import fit_scale
    from kctrack.fitting.start_pose import fit_start_pose
    from kctrack.io.calibration import read_calibration, write_calibration
    from kctrack.io.keypoint_map_toml import load_keypoint_map
    from kctrack.io.observations import Observations, read_observations, write_observations
    from kctrack.io.openpose import KeypointFolders
    from kctrack.io.pose_table import PoseTable, read_pose_csv, write_pose_csv
    from kctrack.tracking.frame_result import FrameResult
    from kctrack.tracking.options import TrackerOptions
    from kctrack.tracking.sequence import TrackedSequence, track_sequence
    from kctrack.tracking.tracker import Tracker


def __getattr__(name: str) -> object:
    if name not in _WHERE:
        raise AttributeError(f"module 'kctrack' has no attribute {name!r}")
    value = getattr(importlib.import_module(_WHERE[name]), name)
    globals()[name] = value
    return value
