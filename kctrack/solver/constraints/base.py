r"""The interface every constraint of the step QP implements.

Each refinement (:mod:`kctrack.solver.qp`) minimises the terms' quadratic
model over the tangent step :math:`\delta` subject to every constraint,
linearised at the current configuration :math:`q`:

.. math::

    l(q) \le C(q)\, \delta \le u(q)

A constraint with ``C`` None bounds :math:`\delta` itself (a box: the joint
limits), which proxsuite treats natively; any other gives ``m`` rows, the
same number at every ``q`` (proxsuite's problem keeps its size; a row that
cannot become active has infinite bounds). ``violation`` says how far ``q``
itself lies outside, in the constraint's units, so that the loop can restore
feasibility before it compares costs (:mod:`kctrack.solver.gauss_newton`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

#: proxsuite's stand-in for an infinite bound (a row or a box side that cannot bind)
INFINITY = 1e20


@dataclass(frozen=True)
class Linearised:
    """``lower <= C delta <= upper`` at one configuration; ``C`` None: a box on delta."""

    C: np.ndarray | None
    lower: np.ndarray
    upper: np.ndarray


class Constraint(Protocol):
    """One constraint of the step QP (module docstring)."""

    name: str
    #: rows it adds to the QP (0 for a box)
    size: int

    def linearise(self, q: np.ndarray) -> Linearised:
        """The constraint on the tangent step at ``q``."""
        ...

    def violation(self, q: np.ndarray) -> float:
        """How far ``q`` lies outside (0 inside) [m or rad]."""
        ...
