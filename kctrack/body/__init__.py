"""URDF bodies in Pinocchio and their visual meshes."""

from kctrack.body.body import Body, Coordinate
from kctrack.body.urdf_model import Part

__all__ = ["Body", "Coordinate", "Part"]
