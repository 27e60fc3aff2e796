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
walk :math:`Q = \mathrm{diag}(s_i^2)` added before each frame for what the
model does not explain. This is an iterated extended Kalman filter whose
prediction is the displacement step and whose update is the keypoints: the
track holds where the keypoints say, as smooth as the displacements allow.

**How far displacements drift is measured, not assumed.** Real optical
flow errs in ways no per-pixel noise model holds: its errors are correlated
over a part, biased at occlusions and on small fast parts (a hand), so
:math:`H` overstates what it knows and a fixed :math:`Q` lets a biased part
drift away from its keypoints. Each coordinate's :math:`s_i^2` is therefore
estimated from the corrections the keypoints actually make, by the
innovations' autocorrelation (Mehra 1970, 1972). For a random walk tracked
with gain :math:`k_i = 1 - P_{ii} / P^-_{ii}` (the share of an innovation the
update takes) and corrections :math:`\Delta_{i,t}`, the lag-0 and lag-1
moments :math:`c_0 = E[\Delta_t^2]`, :math:`c_1 = E[\Delta_t \Delta_{t-1}]`
give the walk that produced them,

.. math::

    s_i^2 = \mathrm{clip}\big(2\, c_1 / k_i + c_0,\; s_0^2,\; s_{max}^2\big),

both moments running means at the rate :math:`\lambda` (``drift`` =
:math:`s_0`, ``adapt`` = :math:`\lambda`). A consistent filter's
corrections are white (:math:`c_1 = 0`, and :math:`c_0 = k^2 (P^- + R)`
is the walk assumed); a filter whose displacements are biased keeps being
corrected the same way, :math:`c_1 > 0`, and its walk grows until the
keypoints hold the track. Unlike matching :math:`c_0` alone against what the
filter expects, this does not shrink with :math:`k^2`: a small gain (real
keypoints are noisy against the flow's stated precision) does not stall it.
On the shared real trial the walk grows to hold the track on the person;
on exact or rendered flow it stays at its floor (``docs/benchmarks.md``).

**What is reported.** A prior that every update adds (the rest pose,
:mod:`kctrack.solver.terms.rest_pose`) steers the estimate where no cue
sees, but its information is not a measurement: counted each frame, it would
shrink :math:`P` of a joint nobody sees as if it were measured. Beside
:math:`P`, which the estimate and the smoother use, the filter carries
:math:`P_d`, the same recursion with the cues' information only (the
posterior's less the prior's, and the displacements marginalised over
:math:`P_d`). :math:`P_d` is the covariance reported.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from kctrack.solver.spd_inverse import UNKNOWN, spd_inverse

#: largest random walk per frame the covariance matching may reach [rad or m]
MAX_DRIFT = 0.05
#: the smallest gain the covariance matching divides by (module docstring)
MIN_GAIN = 0.01
#: the covariance matching's rate per image where no image rate is known
ADAPT = 0.05
#: its memory [s] where one is (``kctrack run``): :data:`ADAPT` per image at 60 images/s
ADAPT_SECONDS = 0.325


def adapt_per_image(seconds: float, fps: float) -> float:
    r"""The running means' rate per image for a memory of ``seconds`` at ``fps`` images/s.

    :math:`1 - e^{-1 / (\tau f_s)}`: the same time to learn a drift at any image rate.
    """
    return float(-np.expm1(-1.0 / (seconds * fps)))


def marginalize(H: np.ndarray, P: np.ndarray) -> np.ndarray:
    r""":math:`H' = H - H M H`, the information ``H`` once a start error ``N(0, P)`` is out.

    As :math:`H - (HP)\,X` with :math:`(I + HP)\,X = H` (one LAPACK solve).
    """
    HP = H @ P
    _, _, X, info = lapack.dgesv(np.eye(len(H)) + HP, H)
    if info != 0:
        raise np.linalg.LinAlgError("I + H P is singular")
    H_out = H - HP @ X
    return 0.5 * (H_out + H_out.T)


class PoseFilter:
    """:math:`P` of the current pose estimate (tangent, nv x nv), see the module docstring."""

    def __init__(self, P0: np.ndarray, drift: float, adapt: float = 0.0) -> None:
        self.P = np.array(P0, dtype=float)
        #: :math:`P_d`, the cues' own covariance (module docstring)
        self.P_data = self.P.copy()
        self.drift, self.adapt = float(drift), float(adapt)
        self.q = np.full(len(self.P), self.drift**2)
        n = len(self.P)
        self._c1, self._c0, self._last = np.zeros(n), np.zeros(n), np.zeros(n)

    def predicted(self) -> np.ndarray:
        """:math:`P + Q` for the next frame."""
        return self.P + np.diag(self.q)

    def predicted_data(self) -> np.ndarray:
        """:math:`P_d + Q` for the next frame."""
        return self.P_data + np.diag(self.q)

    def update(
        self,
        H: np.ndarray,
        free: np.ndarray,
        P_pred: np.ndarray,
        correction: np.ndarray | None = None,
        measured: np.ndarray | None = None,
        cues: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        r""":math:`P \leftarrow (H' + H_{kp})^{-1}` on ``free`` coordinates, others predicted.

        ``correction`` (nv,), the update's step from the displacement-only
        estimate, matches :math:`Q` (module docstring) on the ``measured``
        coordinates (default: the free ones), those the displacements estimated.
        ``cues`` = ``(H_disp, H_kp)``, the displacements' information before
        marginalisation and the keypoints', for :math:`P_d` when ``H`` holds more
        than cues (None: :math:`P_d = P`).
        """
        if cues is None:
            self.P = self.P_data = _posterior(H, free, P_pred)
        else:
            P_data_pred = self.predicted_data()
            H_data = marginalize(cues[0], P_data_pred) + cues[1]
            self.P_data = _posterior(H_data, free, P_data_pred)
            self.P = _posterior(H, free, P_pred)
        if correction is not None and self.adapt > 0.0:
            matched = free if measured is None else free & measured
            expected = np.maximum(np.diag(P_pred) - np.diag(self.P), 0.0)
            gain = np.maximum(expected / np.maximum(np.diag(P_pred), 1e-30), MIN_GAIN)
            lam = self.adapt
            c1 = (1.0 - lam) * self._c1 + lam * correction * self._last
            c0 = (1.0 - lam) * self._c0 + lam * correction**2
            self._c1 = np.where(matched, c1, self._c1)
            self._c0 = np.where(matched, c0, self._c0)
            self._last = np.where(matched, correction, 0.0)
            target = np.clip(2.0 * self._c1 / gain + self._c0, self.drift**2, MAX_DRIFT**2)
            q = self.q + lam * (target - self.q)  # the walk follows its estimate smoothly
            self.q = np.where(matched, q, self.q)


def _posterior(H: np.ndarray, free: np.ndarray, P_pred: np.ndarray) -> np.ndarray:
    """:math:`H^{-1}` on ``free`` coordinates (``P_pred`` elsewhere), clipped to ``UNKNOWN``."""
    if free.all():  # the common case: one inverse
        inv = spd_inverse(0.5 * (H + H.T) + np.eye(len(H)) / UNKNOWN)
        if inv is not None and np.all(np.isfinite(inv)):
            return np.clip(inv, -UNKNOWN, UNKNOWN)
    P = P_pred.copy()
    if free.any():
        Hf = H[np.ix_(free, free)]
        Hf = 0.5 * (Hf + Hf.T) + np.eye(int(free.sum())) / UNKNOWN
        inv = spd_inverse(Hf)
        if inv is not None and np.all(np.isfinite(inv)):
            P[np.ix_(free, free)] = inv
            P[np.ix_(free, ~free)] = 0.0
            P[np.ix_(~free, free)] = 0.0
    return np.clip(P, -UNKNOWN, UNKNOWN)
