"""kctrack: multi-view tracking of articulated bodies modelled by kinematic chains.

Implements Sundaresan, Roy-Chowdhury and Chellappa, "Multiple view tracking
of humans modelled by kinematic chains" (ICIP 2004) on URDF bodies loaded in
Pinocchio.
"""

from kctrack.body import Body, PoseTable, read_pose_csv, write_pose_csv
from kctrack.camera import Camera, Rig, read_calibration, write_calibration
from kctrack.exceptions import KctrackError
from kctrack.observations import Observations, read_observations, write_observations
from kctrack.tracking.sequence import TrackedSequence, track_sequence
from kctrack.tracking.tracker import FrameResult, Tracker, TrackerOptions

__all__ = [
    "Body",
    "Camera",
    "FrameResult",
    "KctrackError",
    "Observations",
    "PoseTable",
    "Rig",
    "TrackedSequence",
    "Tracker",
    "TrackerOptions",
    "read_calibration",
    "read_observations",
    "read_pose_csv",
    "track_sequence",
    "write_calibration",
    "write_observations",
    "write_pose_csv",
]
