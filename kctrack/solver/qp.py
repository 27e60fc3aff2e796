r"""Each refinement as a box-constrained QP, solved by proxsuite.

The Gauss-Newton step :math:`\delta` (tangent, nv) minimises

.. math::

    \tfrac12 \delta^\top (H + \lambda D) \delta - g^\top \delta
    \quad \text{s.t.} \quad l - q_j \le \delta_j \le u - q_j

for every bounded joint j (revolute and prismatic joints integrate
linearly, so the box on :math:`\delta` is exactly the URDF limit on the
updated configuration), and :math:`l_C \le C \delta \le u_C` for the
other constraints, linearised at q (:mod:`kctrack.solver.constraints`).
``D`` is the diagonal of ``H`` (Levenberg-Marquardt damping, which leaves
the converged estimate unbiased); joints that no pixel observes are pinned
with :math:`\delta_j = 0`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
import proxsuite

from kctrack.body.body import Body
from kctrack.exceptions import NoSolutionFound
from kctrack.solver.constraints.base import INFINITY, Constraint, Linearised
from kctrack.solver.constraints.joint_limits import JointLimits

#: how far [m or rad] a step's solution may miss a constraint row and still count as meeting it
ROW_TOLERANCE = 1e-6


@dataclass(frozen=True)
class BoxQP:
    """``min 1/2 x^T P x - q^T x`` s.t. ``lower <= x <= upper`` and ``C_lower <= C x <= C_upper``.

    P (n, n); C (m, n), or None for a box alone.
    """

    P: np.ndarray
    q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    C: np.ndarray | None = None
    C_lower: np.ndarray | None = None
    C_upper: np.ndarray | None = None

    def feasible(self, x: np.ndarray, tolerance: float = 1e-12) -> bool:
        """Whether ``x`` satisfies every bound (rows within ``tolerance``)."""
        if not (np.all(np.isfinite(x)) and np.all(x >= self.lower) and np.all(x <= self.upper)):
            return False
        if self.C is None or not len(self.C):
            return True
        Cx = self.C @ x
        inside = np.all(Cx >= self.C_lower - tolerance) and np.all(Cx <= self.C_upper + tolerance)
        return bool(inside)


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

    def __init__(
        self, n: int, eps_abs: float = 1e-10, max_iter: int = 5000, n_rows: int = 0
    ) -> None:
        self.n, self.n_rows = n, n_rows
        self._qp = proxsuite.proxqp.dense.QP(max(n, 1), 0, n_rows, True)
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
        rows: tuple = (None, None, None)
        if self.n_rows:
            if problem.C is None or problem.C.shape != (self.n_rows, self.n):
                raise ValueError(f"the step QP was built for {self.n_rows} constraint rows")
            rows = (problem.C * D, problem.C_lower, problem.C_upper)  # x = D y
        args = (P, g, None, None, *rows, lower, upper)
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
    """``solve(H, g, q, pinned) -> delta``: the step QP of ``body`` with its constraints at ``q``.

    The constraints are the joint limits (:class:`JointLimits`) unless others
    are given (:func:`kctrack.solver.constraints.build_constraints`).
    Coordinates the objective does not see at all (``diag H`` below 1e-12 of
    its largest entry) are pinned too: nothing measures them, so they stay.
    When the unconstrained minimiser of the damped model (a linear solve on
    the free coordinates) satisfies every constraint it is the QP's solution
    (no constraint is active, so the KKT conditions hold) and proxsuite is not
    called; otherwise proxsuite solves the QP. A row that no free coordinate
    moves is dropped (nothing this step can satisfy it); a QP whose rows still
    cannot be met within the box is solved on the box alone, counted in
    ``relaxed`` (and said by ``track`` and ``run``).
    """

    def __init__(
        self, body: Body, damping: float, constraints: Sequence[Constraint] | None = None
    ) -> None:
        self.body, self.damping = body, damping
        self.constraints = list(constraints) if constraints is not None else [JointLimits(body)]
        self._rows = [c for c in self.constraints if c.size]
        self.n_rows = sum(c.size for c in self._rows)
        self.solver = StepSolver(body.nv, n_rows=self.n_rows)
        self._box_solver: StepSolver | None = None
        #: steps whose rows proxsuite found infeasible, solved on the box alone
        self.relaxed = 0

    def violation(self, q: np.ndarray) -> float:
        """How far ``q`` lies outside the row constraints (the largest of their violations).

        The box needs no restoring: every step keeps within it, and a start
        beyond a limit may stay there (its gap is widened to 0).
        """
        return max((c.violation(q) for c in self._rows), default=0.0)

    def __call__(
        self, H: np.ndarray, g: np.ndarray, q: np.ndarray, pinned: np.ndarray
    ) -> np.ndarray:
        """The constrained step ``delta`` (nv,) for normal equations ``H, g`` at ``q``."""
        diag = np.diag(H)
        if not np.any(diag > 0.0):
            return np.zeros(len(g))
        unseen = diag <= 1e-12 * diag.max()
        held = pinned | unseen
        linear = [c.linearise(q) for c in self.constraints]
        lower, upper = _box([c for c in linear if c.C is None], len(g))
        problem = build_step_qp(H, g, lower, upper, self.damping, held)
        if self.n_rows:
            problem = _with_rows(problem, [c for c in linear if c.C is not None], ~held)
        free = ~held
        x = np.zeros(len(g))
        try:  # P is symmetric positive definite (H >= 0 plus the damping's floor)
            if free.all():
                x = np.linalg.solve(problem.P, problem.q)
            elif free.any():
                x[free] = np.linalg.solve(problem.P[np.ix_(free, free)], problem.q[free])
        except np.linalg.LinAlgError:
            return self._solve(problem)
        if problem.feasible(x):
            return x
        return self._solve(problem)

    def _solve(self, problem: BoxQP) -> np.ndarray:
        """The proxsuite solution of ``problem``; on the box alone if its rows cannot be met.

        proxsuite does not always say a QP is infeasible: it may stop at its
        iteration limit instead. So a solution whose rows miss by more than
        :data:`ROW_TOLERANCE` counts as infeasible too.
        """
        try:
            x = self.solver.solve(problem)
        except NoSolutionFound:
            if not self.n_rows:
                raise
        else:
            if not self.n_rows or problem.feasible(x, ROW_TOLERANCE):
                return x
        self.relaxed += 1
        if self._box_solver is None:
            self._box_solver = StepSolver(self.body.nv)
        return self._box_solver.solve(BoxQP(problem.P, problem.q, problem.lower, problem.upper))


def _box(boxes: list[Linearised], n: int) -> tuple[np.ndarray, np.ndarray]:
    """The intersection of the box constraints' gaps (unbounded without any)."""
    lower, upper = np.full(n, -np.inf), np.full(n, np.inf)
    for b in boxes:
        lower, upper = np.maximum(lower, b.lower), np.minimum(upper, b.upper)
    return lower, upper


def _with_rows(problem: BoxQP, rows: list[Linearised], free: np.ndarray) -> BoxQP:
    """``problem`` with the constraints' rows; a row no free coordinate moves is dropped."""
    C = np.concatenate([r.C for r in rows])
    lower = np.concatenate([r.lower for r in rows])
    upper = np.concatenate([r.upper for r in rows])
    C = np.where(free[None, :], C, 0.0)
    dead = np.abs(C).max(axis=1, initial=0.0) <= 1e-12
    lower = np.where(dead, -INFINITY, np.clip(lower, -INFINITY, INFINITY))
    upper = np.where(dead, INFINITY, np.clip(upper, -INFINITY, INFINITY))
    return BoxQP(problem.P, problem.q, problem.lower, problem.upper, C, lower, upper)
