"""Synthetic sequences: motion, camera rigs and observations from any URDF."""
