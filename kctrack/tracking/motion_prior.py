r"""A constant-velocity prior on each frame's step, filtered over the frames.

The paper's estimator uses the displacements alone, so a direction they
barely constrain (two axes of a 3-DoF shoulder lining up near gimbal lock, a
part seen edge-on by every camera) gets an estimate as wild as its variance:
with 0.5 px noise a shoulder angle can jump by tens of degrees for a frame.

The tracker therefore filters the per-frame step :math:`\delta_f` (the
tangent motion from image f to f + 1) as a random walk,
:math:`\delta_f = \delta_{f-1} + a_f` with :math:`a_f \sim N(0, s^2 I)`
(``s`` [rad or m per frame] the departure from constant velocity one frame
allows). Before frame f the prediction is the last step, with covariance
:math:`P^- = P_{f-1} + s^2 I`; the frame's objective (in noise units, as
every term of :mod:`kctrack.solver.terms`) gets

.. math::

    \tfrac12\, d(q)^\top W d(q), \qquad d(q) = q \ominus q_{pred}, \qquad
    W = (P^-)^{-1}

with :math:`q_{pred}` the constant-velocity prediction. The pixel term is
its negative log-likelihood, so each frame is an iterated extended Kalman
update, and the step's posterior covariance
:math:`P_f = (H / \sigma^2 + (P^-)^{-1})^{-1}` carries over (:math:`\sigma`
the pixel noise the frame ended with [px], not floored).

Against the pixels of a visible part the prior weighs next to nothing (on
the erd human at 0.5 px noise, diag(W) / diag(H) is 8e-6 at the median
joint and 8e-4 at the least seen one), and on exact data
(:math:`\sigma \to 0`) it vanishes, so the estimate stays exact. Where the
pixels say almost nothing, the prediction wins; where the last steps were
themselves uncertain, :math:`P_{f-1}` makes the prediction count for less.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from kctrack.solver.manifold_gaussian import ManifoldGaussian
from kctrack.solver.spd_inverse import spd_inverse

#: prior variance of a step nothing has measured yet [rad^2 or m^2 per frame^2]
UNKNOWN_STEP = 1e4


class StepFilter:
    """The step's covariance ``P`` across frames (module docstring); ``std`` = s, 0 disables.

    ``sigma`` is the pixel noise [px] the last update ended with (0 before the
    first: no prior). Noise below ``exact`` [px] (the tracker's residual
    tolerance) means exact data: the step is then known (P = 0) and no prior
    is needed.
    """

    def __init__(self, nv: int, std: float, exact: float = 0.0) -> None:
        self.std, self.exact = std, exact
        self.sigma = 0.0
        self.P = np.eye(nv) * UNKNOWN_STEP  # nothing known of the first step
        self._Q = std**2 * np.eye(nv)
        self._predicted_inverse: np.ndarray | None = None  # inv(P + Q), kept for update()

    def _inverse_predicted(self) -> np.ndarray:
        if self._predicted_inverse is None:
            self._predicted_inverse = spd_inverse(self.P + self._Q)  # P >= 0, Q > 0
        return self._predicted_inverse

    def prior(self, model: pin.Model, q_pred: np.ndarray) -> ManifoldGaussian:
        """The next frame's prior around ``q_pred`` (none after exact data)."""
        if self.std <= 0.0 or not self.sigma > self.exact:
            return ManifoldGaussian(model, q_pred, None)
        return ManifoldGaussian(model, q_pred, self._inverse_predicted())

    def update(self, H: np.ndarray, sigma: float, free: np.ndarray) -> None:
        """Fold in a frame's pixel information ``H / sigma^2`` on the ``free`` coordinates.

        ``sigma`` [px] is the frame's final pixel noise scale, not floored.
        """
        self.sigma = sigma
        if self.std <= 0.0:
            return
        if not sigma > self.exact and free.all():  # exact data: the step is known
            self.P = np.zeros_like(self.P)
            self._predicted_inverse = None
            return
        predicted_inverse = self._inverse_predicted()
        self._predicted_inverse = None  # P changes below
        sigma = max(sigma, 1e-9)
        if free.all():
            information = predicted_inverse + H / sigma**2
        else:
            information = predicted_inverse.copy()
            information[np.ix_(free, free)] += H[np.ix_(free, free)] / sigma**2
        P = spd_inverse(0.5 * (information + information.T))
        # None only if the information is not positive definite (non-finite H): predict only
        self.P = P if P is not None and np.all(np.isfinite(P)) else self.P + self._Q
