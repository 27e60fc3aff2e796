"""The constraints of every step QP: the joint limits always, the others by name.

A new constraint is a new file here (:mod:`kctrack.solver.constraints.base`
says what it implements) and one line in :data:`CONSTRAINTS`; the command
line's ``--constraint NAME[=VALUE]`` then offers it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from kctrack.body.body import Body
from kctrack.exceptions import SettingsError
from kctrack.solver.constraints.base import Constraint, Linearised
from kctrack.solver.constraints.floor import FloorContact
from kctrack.solver.constraints.joint_limits import JointLimits

#: constraint name -> its builder from the body and the option's value (None: none given)
CONSTRAINTS: dict[str, Callable[[Body, str | None], Constraint]] = {
    "floor": FloorContact.from_option,
}


def build_constraints(body: Body, specs: Sequence[str] = ()) -> list[Constraint]:
    """The joint limits and the constraints named ``NAME`` or ``NAME=VALUE`` in ``specs``."""
    out: list[Constraint] = [JointLimits(body)]
    for spec in specs:
        name, _, value = spec.partition("=")
        if name not in CONSTRAINTS:
            known = ", ".join(sorted(CONSTRAINTS))
            raise SettingsError(f"unknown constraint {name!r} (known: {known})")
        out.append(CONSTRAINTS[name](body, value or None))
    return out


__all__ = ["CONSTRAINTS", "Constraint", "JointLimits", "Linearised", "build_constraints"]
