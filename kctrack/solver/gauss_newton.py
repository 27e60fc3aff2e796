r"""The common loop: Gauss-Newton on the configuration manifold over a sum of terms.

Each step minimises the terms' quadratic model as a QP with the joint
limits and the other constraints (:mod:`kctrack.solver.qp`), then a
backtracking line search accepts the largest fraction of it that does not
raise the objective. From a start outside the constraints (a prediction
through the floor) the first steps are taken whole while they lead inside:
feasibility first, then descent within the feasible set (a step that cannot
restore it, its coordinates all held, is line-searched as any other). The robust
scales are re-estimated over the first ``scale_iterations`` steps, then
frozen, so the frame minimises one fixed objective. The loop stops when the
step vanishes, when it lowers the cost by less than ``cost_tolerance`` of
it, when every term's residual is at numerical precision, or when every
coordinate's step is below ``step_sigma_tolerance`` of its standard
deviation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from kctrack.body.body import Body
from kctrack.solver.configuration import Configuration
from kctrack.solver.spd_inverse import spd_inverse_diagonal
from kctrack.solver.terms.base import Term

#: a configuration this far outside its constraints [m or rad] counts as inside: a
#: linearised step that ends on a constraint misses it by its second-order error, and
#: restoring that with whole, unsearched steps would cost the descent its safeguard
FEASIBLE = 1e-3


class StepSolve(Protocol):
    """The step QP with the constraints (:class:`kctrack.solver.qp.LimitedStep`)."""

    def __call__(
        self, H: np.ndarray, g: np.ndarray, q: np.ndarray, pinned: np.ndarray
    ) -> np.ndarray:
        """The constrained step ``delta`` (nv,) for normal equations ``H, g`` at ``q``."""
        ...

    def violation(self, q: np.ndarray) -> float:
        """How far ``q`` lies outside the constraints."""
        ...


@dataclass
class LoopSettings:
    """The stopping rule and the scale schedule.

    Attributes:
        max_iterations: Gauss-Newton steps (per stage when root-first).
        step_tolerance: stop when the step's largest component is below [rad|m].
        cost_tolerance: stop when a step lowers the cost by less than this fraction.
        step_sigma_tolerance: stop when every coordinate's last step is below
            this many of its standard deviations (sigma^2 H^-1, sigma the
            residual scale at the new iterate, not floored, so exact data still
            converge to numerical precision). IRLS converges linearly, about
            tenfold per step here, so the estimate is then within ~1 % of a
            standard deviation of its limit; steps beyond that only cost time.
        residual_tolerance: stop when the RMS residual is below this [px].
        scale_iterations: the robust scales are re-estimated at the start of this
            many first steps, then frozen, so that each frame minimises one
            fixed objective (whose values ``Solution.costs`` records).
    """

    max_iterations: int = 15
    step_tolerance: float = 1e-9
    cost_tolerance: float = 1e-6
    step_sigma_tolerance: float = 0.1
    residual_tolerance: float = 1e-6
    scale_iterations: int = 2


@dataclass
class Solution:
    """Where the loop ended: the configuration, each term's state, the objective's blocks."""

    x: Configuration
    states: list
    iterations: int
    costs: list[float] = field(default_factory=list)
    H: np.ndarray | None = None


class Objective:
    """The terms of one frame, evaluated together on one snapshot per configuration."""

    def __init__(self, body: Body, terms: Sequence[Term]) -> None:
        self.body, self.terms = body, list(terms)
        self.parts = any(t.needs_parts for t in self.terms)
        joints = [t.joints for t in self.terms if t.joints is not None]
        self.joints = np.unique(np.concatenate(joints)) if joints else None

    def evaluate(self, q: np.ndarray, x: Configuration | None = None) -> tuple[Configuration, list]:
        """The snapshot at ``q`` (or ``x``, one the caller made there) and every term's state."""
        if x is None:
            x = Configuration(self.body, q, self.parts, self.joints)
        return x, [t.evaluate(x) for t in self.terms]

    def rescale(self, states: list) -> None:
        """Re-estimate every term's robust scale."""
        for t, s in zip(self.terms, states, strict=True):
            t.rescale(s)

    def cost(self, states: list) -> float:
        """The objective's value."""
        return sum(t.cost(s) for t, s in zip(self.terms, states, strict=True))

    def blocks(self, states: list) -> tuple[np.ndarray, np.ndarray]:
        """``(H, g)`` of the whole objective."""
        nv = self.body.nv
        H, g = np.zeros((nv, nv)), np.zeros(nv)
        for t, s in zip(self.terms, states, strict=True):
            Ht, gt = t.normal_equations(s)
            H, g = H + Ht, g + gt
        return H, g

    def exact(self, states: list, tolerance: float) -> bool:
        """Whether every term with residuals has them at numerical precision.

        False without any such term: priors alone say nothing of the data, and
        their minimum is found by the other stopping rules.
        """
        data = [(t, s) for t, s in zip(self.terms, states, strict=True) if len(t)]
        return bool(data) and all(t.exact(s, tolerance) for t, s in data)

    def noise_ratio(self, states: list) -> float:
        """The smallest unfloored-to-used scale ratio over the terms with data."""
        ratios = [t.noise_ratio(s) for t, s in zip(self.terms, states, strict=True)]
        finite = [r for r in ratios if np.isfinite(r)]
        return min(finite) if finite else 0.0


def minimize(
    objective: Objective,
    q0: np.ndarray,
    solve: StepSolve,
    settings: LoopSettings,
    pinned: np.ndarray,
    stages: Sequence[np.ndarray] | None = None,
    start: Configuration | None = None,
) -> Solution:
    """Minimise ``objective`` from ``q0`` (module docstring); ``stages`` free masks in turn.

    ``start`` is a snapshot at ``q0`` the caller already has (it must hold the
    kinematics the terms read).
    """
    body = objective.body
    x, states = objective.evaluate(q0, start)
    iterations = 0
    # with scales to re-estimate, the record starts after the first estimate
    costs = [] if settings.scale_iterations else [objective.cost(states)]
    H = None
    n = max(sum(len(t) for t in objective.terms), 1)
    for free in stages or [np.ones(body.nv, bool)]:
        stage_pinned = pinned | ~free
        for _ in range(settings.max_iterations):
            if iterations < settings.scale_iterations:
                # re-estimate the robust scales; the objective changes, so restart its record
                objective.rescale(states)
                costs = [objective.cost(states)]
            cost = costs[-1]
            H, g = objective.blocks(states)
            delta = solve(H, g, x.q, stage_pinned)
            iterations += 1
            if np.abs(delta).max(initial=0.0) < settings.step_tolerance:
                break
            outside = solve.violation(x.q)
            if outside > FEASIBLE:  # outside: the whole step, if it leads towards inside
                trial_x, trial_states = objective.evaluate(body.integrate(x.q, delta))
                if solve.violation(trial_x.q) < outside:
                    x, states = trial_x, trial_states
                    costs = [objective.cost(states)]  # a new start for the cost test
                    continue
            # backtracking: accept the largest step that does not increase the cost
            alpha = 1.0
            for _ in range(8):
                trial_x, trial_states = objective.evaluate(body.integrate(x.q, alpha * delta))
                c_try = objective.cost(trial_states)
                if c_try <= cost * (1.0 + 1e-12) + 1e-20 * n:
                    break
                alpha *= 0.5
            else:
                break  # no decrease along the step: converged to numerical precision
            x, states = trial_x, trial_states
            costs.append(c_try)
            if np.abs(alpha * delta).max() < settings.step_tolerance:
                break
            if cost - c_try < settings.cost_tolerance * cost:
                break
            if objective.exact(states, settings.residual_tolerance):
                break  # exact data: the residuals are at numerical precision
            ratio = objective.noise_ratio(states)
            if within_sigma(alpha * delta, H, ratio, ~stage_pinned, settings.step_sigma_tolerance):
                break
    if iterations == 0:  # nothing was fitted: scales for the record only
        objective.rescale(states)
    return Solution(x, states, iterations, costs, H)


def within_sigma(
    step: np.ndarray, H: np.ndarray, ratio: float, free: np.ndarray, tolerance: float
) -> bool:
    r"""Whether ``|step_j| < tolerance * ratio * sqrt((H^-1)_jj)`` for every free coordinate.

    ``H`` is in noise units, so :math:`H^{-1}` is the covariance at the scales
    in use; ``ratio`` rescales it to the unfloored noise (on exact data it
    tends to 0 and the rule never fires).
    """
    if tolerance <= 0.0 or not free.any() or not ratio > 0.0:
        return False
    cov_diag = spd_inverse_diagonal(H if free.all() else H[np.ix_(free, free)])
    if cov_diag is None:
        return False
    return bool(np.all(np.abs(step[free]) < tolerance * ratio * np.sqrt(cov_diag)))
