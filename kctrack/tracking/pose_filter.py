r"""The pose's own uncertainty, carried from frame to frame, so displacements cannot drift.

Displacements measure the motion from image f, so an error in the pose
:math:`q_f` passes whole into :math:`q_{f+1}`: alone they drift. Keypoints
measure the pose itself, noisily. Each frame therefore minimises, in one
objective with the joint limits,

.. math::

    \tfrac12 (q \ominus q_r)^\top H' (q \ominus q_r) + F_{kp}(q),
    \qquad H' = H - H M H, \quad M = (P^{-1} + H)^{-1} = P (I + H P)^{-1}

where :math:`q_r` is the displacement-only estimate (the paper's iterative
estimator with the motion prior), :math:`H` its information (Gauss-Newton
blocks in noise units) and :math:`F_{kp}` the keypoint term. The quadratic
is the displacement terms' Laplace approximation around their minimiser with
the start pose's error :math:`\Delta \sim N(0, P)` marginalised: a relative
residual reads :math:`r(q \ominus \Delta)`, and minimising over
:math:`\Delta` leaves :math:`H' = (H^{-1} + P)^{-1}` (a Schur complement,
defined for singular :math:`H` and :math:`P` too). With :math:`P = 0` the
displacements keep their full weight.

The posterior :math:`P_{f+1} = (H' + H_{kp})^{-1}` carries on, with a random
walk of ``drift`` [rad or m per frame] added before each frame for what the
model does not explain. This is an iterated extended Kalman filter whose
prediction is the displacement step and whose update is the keypoints: the
track holds where the keypoints say, as smooth as the displacements allow.
"""

from __future__ import annotations

import numpy as np

from kctrack.tracking.spd_inverse import spd_inverse

#: variance [rad^2 or m^2] given to directions that nothing measures
UNKNOWN = 1e2


def marginalize(H: np.ndarray, P: np.ndarray) -> np.ndarray:
    """:math:`H' = H - H M H`, the information ``H`` once a start error ``N(0, P)`` is out."""
    n = len(H)
    M = P @ np.linalg.solve(np.eye(n) + H @ P, np.eye(n))
    H_out = H - H @ M @ H
    return 0.5 * (H_out + H_out.T)


class PoseFilter:
    """:math:`P` of the current pose estimate (tangent, nv x nv), see the module docstring."""

    def __init__(self, P0: np.ndarray, drift: float) -> None:
        self.P = np.array(P0, dtype=float)
        self.drift = float(drift)

    def predicted(self) -> np.ndarray:
        """:math:`P + s^2 I` for the next frame."""
        return self.P + self.drift**2 * np.eye(len(self.P))

    def update(self, H: np.ndarray, free: np.ndarray, P_pred: np.ndarray) -> None:
        r""":math:`P \leftarrow (H' + H_{kp})^{-1}` on ``free`` coordinates, others predicted."""
        if free.all():  # the common case: one inverse
            inv = spd_inverse(0.5 * (H + H.T) + np.eye(len(H)) / UNKNOWN)
            if inv is not None and np.all(np.isfinite(inv)):
                self.P = np.clip(inv, -UNKNOWN, UNKNOWN)
                return
        P = P_pred.copy()
        if free.any():
            Hf = H[np.ix_(free, free)]
            Hf = 0.5 * (Hf + Hf.T) + np.eye(int(free.sum())) / UNKNOWN
            inv = spd_inverse(Hf)
            if inv is not None and np.all(np.isfinite(inv)):
                P[np.ix_(free, free)] = inv
                P[np.ix_(free, ~free)] = 0.0
                P[np.ix_(~free, free)] = 0.0
        self.P = np.clip(P, -UNKNOWN, UNKNOWN)
