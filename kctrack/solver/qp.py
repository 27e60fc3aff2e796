r"""Each refinement as a box-constrained QP, solved by proxsuite.

The Gauss-Newton step :math:`\delta` (tangent, nv) minimises

.. math::

    \tfrac12 \delta^\top (H + \lambda D) \delta - g^\top \delta
    \quad \text{s.t.} \quad l - q_j \le \delta_j \le u - q_j

for every bounded joint j (revolute and prismatic joints integrate
linearly, so the box on :math:`\delta` is exactly the URDF limit on the
updated configuration). ``D`` is the diagonal of ``H`` (Levenberg-Marquardt
damping, which leaves the converged estimate unbiased); joints that no pixel
observes are pinned with :math:`\delta_j = 0`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import proxsuite

from kctrack.body.body import Body
from kctrack.exceptions import NoSolutionFound

#: proxsuite's stand-in for an infinite bound.
INFINITY = 1e20


@dataclass(frozen=True)
class BoxQP:
    """``min 1/2 x^T P x - q^T x`` subject to ``lower <= x <= upper``; P (n, n)."""

    P: np.ndarray
    q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def build_step_qp(
    H: np.ndarray,
    g: np.ndarray,
    q_lower_gap: np.ndarray,
    q_upper_gap: np.ndarray,
    damping: float,
    pinned: np.ndarray,
) -> BoxQP:
    """The refinement QP from normal equations ``H, g`` and the distances to the limits.

    Args:
        H, g: Gauss-Newton normal equations (nv, nv), (nv,).
        q_lower_gap, q_upper_gap: ``lower - q`` and ``upper - q`` per tangent
            coordinate (-inf / +inf where unbounded).
        damping: Levenberg-Marquardt factor lambda (dimensionless).
        pinned: mask (nv,) of coordinates held fixed.
    """
    P, lower, upper = _damped_box(
        np.asarray(H, dtype=float),
        np.asarray(q_lower_gap, dtype=float),
        np.asarray(q_upper_gap, dtype=float),
        float(damping),
        np.asarray(pinned, dtype=np.bool_),
    )
    return BoxQP(P, g, lower, upper)


_F8_1, _F8_2 = numba.float64[:], numba.float64[:, :]


@numba.njit(
    (_F8_2, _F8_1, _F8_1, numba.float64, numba.boolean[:]), cache=True, nogil=True
)  # compiled at import (cached), not in the first frame's step
def _damped_box(H, lower_gap, upper_gap, damping, pinned):  # pragma: no cover - compiled
    """Symmetrised ``H + lambda max(diag H, floor) + floor`` and the clipped, pinned box."""
    n = len(lower_gap)
    top = 0.0
    for j in range(n):
        top = max(top, H[j, j])
    floor = 1e-9 * max(top, 1e-12)
    P = np.empty((n, n))
    lower, upper = np.empty(n), np.empty(n)
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.5 * (H[i, j] + H[j, i])
        P[i, i] += damping * max(H[i, i], floor) + floor
        lower[i] = 0.0 if pinned[i] else min(max(lower_gap[i], -INFINITY), 0.0)
        upper[i] = 0.0 if pinned[i] else max(min(upper_gap[i], INFINITY), 0.0)
    return P, lower, upper


@numba.njit((_F8_2, _F8_1, _F8_1, _F8_1), cache=True, nogil=True)  # compiled at import (cached)
def _jacobi_scaled(P, q, lower, upper):  # pragma: no cover - compiled
    """Whether P is usable, then ``D P D``, ``-D q``, the box over ``D``, ``D = diag(P)^-1/2``.

    Usable: a positive diagonal and finite entries.
    Unbounded stays exactly +-INFINITY (proxsuite's "no bound"), whatever D is.
    """
    n = len(q)
    ok = True
    D = np.empty(n)
    for i in range(n):
        ok &= P[i, i] > 0.0
        D[i] = 1.0 / np.sqrt(P[i, i]) if P[i, i] > 0.0 else 1.0
    scaled = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            ok &= np.isfinite(P[i, j])
            scaled[i, j] = P[i, j] * D[i] * D[j]
    g, lo, hi = -q * D, np.empty(n), np.empty(n)
    for i in range(n):
        lo[i] = -INFINITY if lower[i] <= -INFINITY else lower[i] / D[i]
        hi[i] = INFINITY if upper[i] >= INFINITY else upper[i] / D[i]
    return ok, scaled, g, lo, hi, D


class StepSolver:
    r"""A proxsuite dense QP with box constraints, warm-started across solves.

    The problem is Jacobi-scaled before solving: with :math:`x = D y`,
    :math:`D = \mathrm{diag}(P)^{-1/2}`, the scaled cost has a unit diagonal,
    so its conditioning is bounded by the damping whatever the units of the
    coordinates (metres, radians) and ``eps_abs`` is a relative accuracy.
    """

    def __init__(self, n: int, eps_abs: float = 1e-10, max_iter: int = 5000) -> None:
        self.n = n
        self._qp = proxsuite.proxqp.dense.QP(max(n, 1), 0, 0, True)
        self._qp.settings.eps_abs = eps_abs
        self._qp.settings.eps_rel = 0.0
        self._qp.settings.max_iter = max_iter
        self._initialised = False
        #: solves that stopped at ``max_iter`` (their iterate is used, then line-searched)
        self.inexact_solves = 0

    def solve(self, problem: BoxQP) -> np.ndarray:
        """The minimiser of ``problem``; :class:`NoSolutionFound` if proxsuite fails."""
        qp = self._qp
        ok, P, g, lower, upper, D = _jacobi_scaled(
            *(
                np.asarray(a, dtype=float)
                for a in (problem.P, problem.q, problem.lower, problem.upper)
            )
        )
        if not ok:
            raise NoSolutionFound("step QP has a non-finite or non-positive diagonal cost")
        args = (P, g, None, None, None, None, None, lower, upper)
        if self._initialised:
            # the Jacobi scaling gives every problem a unit diagonal: the equilibration
            # proxsuite computed at init still fits
            qp.update(*args, update_preconditioner=False)
        else:
            qp.init(*args)
        qp.solve()
        if not self._initialised:  # from now on, start from the last solution
            warm = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            qp.settings.initial_guess = warm
            self._initialised = True
        status = qp.results.info.status
        x = qp.results.x * D
        if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            if status != proxsuite.proxqp.QPSolverOutput.PROXQP_MAX_ITER_REACHED or not np.all(
                np.isfinite(x)
            ):
                raise NoSolutionFound(
                    f"proxsuite returned {status} after {qp.results.info.iter} iterations "
                    f"on the {self.n}-variable step QP"
                )
            self.inexact_solves += 1
        return np.clip(x, problem.lower, problem.upper)


class LimitedStep:
    """``solve(H, g, q, pinned) -> delta``: the step QP of ``body`` with its joint limits at ``q``.

    Coordinates the objective does not see at all (``diag H`` below 1e-12 of
    its largest entry) are pinned too: nothing measures them, so they stay.
    When the unconstrained minimiser of the damped model (a linear solve on
    the free coordinates) lies inside the box it is the QP's solution (no
    constraint is active, so the KKT conditions hold) and proxsuite is not
    called; otherwise proxsuite solves the box QP.
    """

    def __init__(self, body: Body, damping: float) -> None:
        self.body, self.damping = body, damping
        self.solver = StepSolver(body.nv)

    def __call__(
        self, H: np.ndarray, g: np.ndarray, q: np.ndarray, pinned: np.ndarray
    ) -> np.ndarray:
        """The limited step ``delta`` (nv,) for normal equations ``H, g`` at ``q``."""
        diag = np.diag(H)
        if not np.any(diag > 0.0):
            return np.zeros(len(g))
        unseen = diag <= 1e-12 * diag.max()
        lower, upper = self.body.limit_gaps(q)
        problem = build_step_qp(H, g, lower, upper, self.damping, pinned | unseen)
        free = ~(pinned | unseen)
        x = np.zeros(len(g))
        try:  # P is symmetric positive definite (H >= 0 plus the damping's floor)
            if free.all():
                x = np.linalg.solve(problem.P, problem.q)
            elif free.any():
                x[free] = np.linalg.solve(problem.P[np.ix_(free, free)], problem.q[free])
        except np.linalg.LinAlgError:
            return self.solver.solve(problem)
        if np.all(np.isfinite(x)) and np.all(x >= problem.lower) and np.all(x <= problem.upper):
            return x
        return self.solver.solve(problem)
