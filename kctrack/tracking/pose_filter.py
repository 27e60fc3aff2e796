r"""The pose's own uncertainty, carried from frame to frame, so displacements cannot drift.

Displacements measure the motion from image f, so an error in the pose
:math:`q_f` passes whole into :math:`q_{f+1}`: alone they drift. Keypoints
measure the pose itself, noisily. Both fit in one objective once the
relative terms account for the uncertainty :math:`P_f` of the pose they
start from. Linearised, a relative term reads
:math:`r \approx r(q_{f+1}) + A \Delta_f` with :math:`\Delta_f \sim N(0, P)`
the error of :math:`q_f`; minimising over :math:`\Delta_f` leaves, with
:math:`M = (P^{-1} + H)^{-1} = P (I + H P)^{-1}`,

.. math::

    H' = H - H M H, \qquad g' = g - H M g, \qquad F' = F - \tfrac12 g^\top M g

(a Schur complement: :math:`H' = (H^{-1} + P)^{-1}`). With :math:`P = 0` the
relative terms keep their full weight; alone, their minimiser is unchanged
whatever :math:`P`. The absolute terms are added to :math:`H', g'`, and the
posterior :math:`P_{f+1} = (H' + H_{abs})^{-1}` carries on, with a random
walk of ``drift`` [rad or m per frame] added before each frame for what the
model does not explain. This is the information form of a Kalman filter
whose prediction is the displacement step: the track holds where the
keypoints say, as smooth as the displacements allow.
"""

from __future__ import annotations

import numpy as np

from kctrack.tracking.spd_inverse import spd_inverse

#: variance [rad^2 or m^2] given to directions that nothing measures
UNKNOWN = 1e2


def marginalize(
    H: np.ndarray, g: np.ndarray, cost: float, P: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """The relative terms' ``(H', g', F')`` with the start pose's covariance ``P`` out."""
    n = len(g)
    M = P @ np.linalg.solve(np.eye(n) + H @ P, np.eye(n))
    HM = H @ M
    return H - HM @ H, g - HM @ g, cost - 0.5 * float(g @ M @ g)


class PoseFilter:
    """:math:`P` of the current pose estimate (tangent, nv x nv) and its marginalisation."""

    def __init__(self, P0: np.ndarray, drift: float) -> None:
        self.P = np.array(P0, dtype=float)
        self.drift = float(drift)

    def predicted(self) -> np.ndarray:
        """:math:`P + s^2 I` for the next frame."""
        return self.P + self.drift**2 * np.eye(len(self.P))

    def update(self, H: np.ndarray, free: np.ndarray, P_pred: np.ndarray) -> None:
        r""":math:`P \leftarrow (H' + H_{abs})^{-1}` on ``free`` coordinates, others predicted."""
        n = len(H)
        P = P_pred.copy()
        if free.any():
            Hf = H[np.ix_(free, free)]
            Hf = 0.5 * (Hf + Hf.T) + np.eye(int(free.sum())) / UNKNOWN
            inv = spd_inverse(Hf)
            if inv is not None and np.all(np.isfinite(inv)):
                P[np.ix_(free, free)] = inv
                P[np.ix_(free, ~free)] = 0.0
                P[np.ix_(~free, free)] = 0.0
        self.P = np.minimum(P, UNKNOWN) if n else P
