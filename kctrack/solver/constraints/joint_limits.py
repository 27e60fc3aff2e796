r"""The URDF's joint limits as a box on the step.

Revolute and prismatic coordinates integrate linearly, so
:math:`l - q_j \le \delta_j \le u - q_j` keeps the updated configuration
exactly within the limits; unbounded coordinates (the free-flyer's, continuous
joints) have infinite gaps.
"""

from __future__ import annotations

import numpy as np

from kctrack.body.body import Body
from kctrack.solver.constraints.base import Linearised


class JointLimits:
    """The body's position limits (module docstring)."""

    name = "joint_limits"
    size = 0

    def __init__(self, body: Body) -> None:
        self.body = body

    def linearise(self, q: np.ndarray) -> Linearised:
        """The box ``lower - q <= delta <= upper - q``."""
        lower, upper = self.body.limit_gaps(q)
        return Linearised(None, lower, upper)

    def violation(self, q: np.ndarray) -> float:
        """How far a bounded joint of ``q`` lies beyond its limit [rad or m]."""
        lower, upper = self.body.limit_gaps(q)
        return float(max(np.max(lower, initial=0.0), -np.min(upper, initial=0.0), 0.0))
