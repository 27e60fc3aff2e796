"""Calibrated cameras: projection, distortion, rays and their Jacobians; the rig."""

from kctrack.camera.camera import Camera
from kctrack.camera.rig import Rig

__all__ = ["Camera", "Rig"]
