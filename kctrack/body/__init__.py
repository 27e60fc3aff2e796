"""URDF bodies in Pinocchio, their visual meshes and the pose table."""

from kctrack.body.body import Body, Coordinate, Part
from kctrack.body.pose_table import PoseTable, read_pose_csv, write_pose_csv

__all__ = ["Body", "Coordinate", "Part", "PoseTable", "read_pose_csv", "write_pose_csv"]
