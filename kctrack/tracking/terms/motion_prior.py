r"""The filtered constant-velocity prior as a term (:mod:`kctrack.tracking.motion_prior`).

:math:`F = \tfrac12 d^\top W d` with :math:`d = q \ominus q_{pred}` and
:math:`W = (P^-)^{-1}`, in the same noise units as the other terms. It is
relative: the prediction moves with the previous frame's pose.
"""

from __future__ import annotations

import numpy as np

from kctrack.tracking.configuration import Configuration
from kctrack.tracking.motion_prior import MotionPrior


class MotionPriorTerm:
    """The prior of one frame as a term; its state is the configuration itself."""

    name = "motion prior"
    relative = True
    needs_joints = False

    def __init__(self, prior: MotionPrior) -> None:
        self.prior = prior

    def evaluate(self, x: Configuration) -> Configuration:
        """Nothing to evaluate beyond ``x``."""
        return x

    def rescale(self, state: Configuration) -> None:
        """The prior's weight is fixed over the frame."""

    def cost(self, state: Configuration) -> float:
        r""":math:`\tfrac12 d^\top W d`."""
        return self.prior.cost(state.q)

    def normal_equations(self, state: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """``D^T W D`` and ``-D^T W d``."""
        nv = self.prior.model.nv
        return self.prior.add_to(np.zeros((nv, nv)), np.zeros(nv), state.q)

    def exact(self, state: Configuration, tolerance: float) -> bool:
        """The prior never decides that data are exact."""
        return True

    def noise_ratio(self, state: Configuration) -> float:
        """The prior has no data of its own."""
        return float("inf")
