"""The constraints of every step QP: the joint limits always, the others by name.

A new constraint is a new file here (:mod:`kctrack.solver.constraints.base`
says what it implements) and one line in :data:`CONSTRAINTS`; the command
line's ``--constraint NAME[=VALUE]`` then offers it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from kctrack.body.body import Body
from kctrack.exceptions import SettingsError
from kctrack.solver.constraints.base import Constraint, Linearised
from kctrack.solver.constraints.floor import FloorContact
from kctrack.solver.constraints.joint_limits import JointLimits


class Named(Protocol):
    """A constraint a user can name: its option's value parsed alone, then built on a body.

    ``reference`` is a pose of the body in the world (the track's start): what
    a constraint may read its geometry from (a floor, which parts are feet).
    """

    #: one line for the command line's help
    help: str

    def __init__(self, body: Body, reference: np.ndarray | None, **keywords: float) -> None: ...

    @staticmethod
    def parse(value: str | None) -> dict[str, float]:
        """The constructor's keywords from ``NAME=VALUE``'s value (None: NAME alone)."""
        ...


#: constraint name -> its class
CONSTRAINTS: dict[str, type[Named]] = {
    "floor": FloorContact,
}


def parse_constraint(spec: str) -> tuple[type[Named], dict[str, float]]:
    """``NAME`` or ``NAME=VALUE`` to its class and keywords; a clear error otherwise."""
    name, _, value = spec.partition("=")
    if name not in CONSTRAINTS:
        known = ", ".join(sorted(CONSTRAINTS))
        raise SettingsError(f"unknown constraint {name!r} (known: {known})")
    cls = CONSTRAINTS[name]
    return cls, cls.parse(value or None)


def build_constraints(
    body: Body, specs: Sequence[str] = (), reference: np.ndarray | None = None
) -> list[Constraint]:
    """The joint limits and the constraints named ``NAME`` or ``NAME=VALUE`` in ``specs``.

    ``reference``: the body's pose in the world that the constraints read
    their geometry from (:class:`Named`; None: the neutral pose).
    """
    out: list[Constraint] = [JointLimits(body)]
    for spec in specs:
        cls, keywords = parse_constraint(spec)
        out.append(cls(body, reference, **keywords))  # type: ignore[arg-type]
    return out


__all__ = [
    "CONSTRAINTS",
    "Constraint",
    "JointLimits",
    "Linearised",
    "build_constraints",
    "parse_constraint",
]
