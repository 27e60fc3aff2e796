"""Calibrated cameras: projection, distortion, rays and their Jacobians."""

from kctrack.camera.calibration import Rig, read_calibration, write_calibration
from kctrack.camera.camera import Camera

__all__ = ["Camera", "Rig", "read_calibration", "write_calibration"]
