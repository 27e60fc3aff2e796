"""kctrack: multi-view tracking of articulated bodies modelled by kinematic chains.

Implements Sundaresan, Roy-Chowdhury and Chellappa, "Multiple view tracking
of humans modelled by kinematic chains" (ICIP 2004) on URDF bodies loaded in
Pinocchio.
"""

from kctrack.body import Body, PoseTable, read_pose_csv, write_pose_csv
from kctrack.camera import Camera, Rig, read_calibration, write_calibration
from kctrack.exceptions import KctrackError

__all__ = [
    "Body",
    "Camera",
    "KctrackError",
    "PoseTable",
    "Rig",
    "read_calibration",
    "read_pose_csv",
    "write_calibration",
    "write_pose_csv",
]
