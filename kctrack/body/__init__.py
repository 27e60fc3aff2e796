"""URDF bodies in Pinocchio and their visual meshes."""

from kctrack.body.body import Body, Coordinate, Part

__all__ = ["Body", "Coordinate", "Part"]
