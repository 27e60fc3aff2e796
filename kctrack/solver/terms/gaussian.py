r"""A Gaussian on the configuration manifold as a term.

:math:`F = \tfrac12 d^\top W d` with :math:`d = q \ominus q_0`, in the same
noise units as the other terms. Two uses:

* the filtered constant-velocity prior (:mod:`kctrack.tracking.motion_prior`):
  :math:`q_0` the prediction, :math:`W = (P^-)^{-1}`; relative, since the
  prediction moves with the previous frame's pose;
* the displacements' summary when keypoints are fused
  (:mod:`kctrack.tracking.pose_filter`): :math:`q_0` the displacement-only
  estimate, :math:`W` its information with the start pose's uncertainty
  marginalised.
"""

from __future__ import annotations

import numpy as np

from kctrack.solver.configuration import Configuration
from kctrack.solver.manifold_gaussian import ManifoldGaussian


class GaussianTerm:
    """A ``ManifoldGaussian`` around ``q_pred`` as a term; its state is the configuration."""

    needs_parts = False
    joints = None

    def __init__(self, gaussian: ManifoldGaussian, name: str = "motion prior") -> None:
        self.gaussian, self.name = gaussian, name

    def __len__(self) -> int:
        return 0

    def scaled(self, weight: float) -> GaussianTerm:
        """The term with :math:`W` times ``weight`` (a new term)."""
        g = self.gaussian
        W = None if g.W is None else g.W * weight
        return GaussianTerm(ManifoldGaussian(g.model, g.q_pred, W), self.name)

    def evaluate(self, x: Configuration) -> Configuration:
        """Nothing to evaluate beyond ``x``."""
        return x

    def rescale(self, state: Configuration) -> None:
        """The weight is fixed over the frame."""

    def cost(self, state: Configuration) -> float:
        r""":math:`\tfrac12 d^\top W d`."""
        return self.gaussian.cost(state.q)

    def normal_equations(self, state: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """``D^T W D`` and ``-D^T W d``."""
        nv = self.gaussian.model.nv
        return self.gaussian.add_to(np.zeros((nv, nv)), np.zeros(nv), state.q)

    def exact(self, state: Configuration, tolerance: float) -> bool:
        """A Gaussian never decides that data are exact."""
        return True

    def noise_ratio(self, state: Configuration) -> float:
        """A Gaussian has no data of its own."""
        return float("inf")
