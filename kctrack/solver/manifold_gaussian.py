r"""A Gaussian on the manifold: :math:`\tfrac12 d^\top W d` with :math:`d = q \ominus q_0`.

:math:`q \ominus q_0` is Pinocchio's ``difference`` (the tangent step from
:math:`q_0` to :math:`q`), :math:`W` an information matrix (nv, nv) in the
objective's noise units. The tracker's constant-velocity prior
(:mod:`kctrack.tracking.motion_prior`), the displacements' summary in the
keypoint update (:mod:`kctrack.tracking.pose_filter`) and the rest-pose
prior (:mod:`kctrack.solver.terms.rest_pose`) are all one of these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class ManifoldGaussian:
    """``1/2 d^T W d``, ``d = difference(q_pred, q)``; ``W`` (nv, nv) [1 / rad^2] or None."""

    model: pin.Model
    q_pred: np.ndarray
    W: np.ndarray | None

    def cost(self, q: np.ndarray) -> float:
        """The prior's share of the objective at ``q`` (noise units)."""
        if self.W is None:
            return 0.0
        d = pin.difference(self.model, self.q_pred, q)
        return 0.5 * float(d @ self.W @ d)

    def add_to(self, H: np.ndarray, g: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""Gauss-Newton terms added: ``H + D^T W D`` and ``g - D^T W d`` at ``q``.

        ``D = d d(q (+) delta) / d delta`` at 0 (``pin.dDifference``, the
        identity on joints), so the step minimises the prior's linearisation
        together with the pixels'.
        """
        if self.W is None:
            return H, g
        d = pin.difference(self.model, self.q_pred, q)
        D = pin.dDifference(self.model, self.q_pred, q, pin.ARG1)
        WD = self.W @ D
        return H + D.T @ WD, g - WD.T @ d
