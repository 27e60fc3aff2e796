"""Pixel association: casting each observed pixel's ray onto the posed body (first hit)."""

from kctrack.association.ray_caster import Hits, RayCaster

__all__ = ["Hits", "RayCaster"]
