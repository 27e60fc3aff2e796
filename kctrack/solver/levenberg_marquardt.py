r"""Levenberg-Marquardt over stacked unknowns: a damped step, kept only when it lowers the cost.

The per-frame loop (:mod:`kctrack.solver.gauss_newton`) works on one
configuration with its QP. A fit over many images at once (the subject's
size: segment factors, keypoint offsets and every image's pose, stacked)
has no such QP; it takes, from its Gauss-Newton system :math:`A \delta = b`,
the damped step (Marquardt 1963)

.. math::

    (A + \mu\, \mathrm{diag}(A) + \epsilon I)\, \delta = b ,

evaluates the cost at the state the caller builds from :math:`\delta`
(each part retracted on its own manifold), and keeps it when the cost does
not rise. Otherwise :math:`\mu` grows tenfold and the step is solved again,
at most :data:`TRIES` times; after a kept step :math:`\mu` shrinks tenfold,
down to :data:`MIN_DAMPING`. No step that lowers the cost means converged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

#: damped solves tried per step before the fit counts as converged
TRIES = 12
#: the smallest damping factor a run of kept steps comes down to
MIN_DAMPING = 1e-9
#: the ridge that keeps a singular system solvable
RIDGE = 1e-9

State = TypeVar("State")


@dataclass
class Damping:
    r"""The damping factor :math:`\mu`, carried from step to step."""

    mu: float = 1e-6


@dataclass
class Step(Generic[State]):
    """A kept step: the step itself, the state it leads to and that state's cost."""

    delta: np.ndarray
    state: State
    cost: float


def damped_step(
    A: np.ndarray,
    b: np.ndarray,
    cost: float,
    evaluate: Callable[[np.ndarray], tuple[State, float]],
    damping: Damping,
) -> Step[State] | None:
    """The first damped step whose state costs no more than ``cost`` (module docstring).

    ``evaluate(delta)`` returns the state the step leads to and its cost.
    None when no step of :data:`TRIES` does: the fit has converged.
    """
    ridge = RIDGE * np.eye(len(A))
    for _ in range(TRIES):
        delta = np.linalg.solve(A + damping.mu * np.diag(np.diag(A)) + ridge, b)
        state, trial_cost = evaluate(delta)
        if trial_cost <= cost:
            damping.mu = max(damping.mu / 10.0, MIN_DAMPING)
            return Step(delta, state, trial_cost)
        damping.mu *= 10.0
    return None
