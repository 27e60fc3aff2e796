"""A configuration snapshot: forward kinematics at ``q`` once, then placements and Jacobians.

Every term of a frame's objective reads the same snapshot (pink's
``Configuration``), so the body's Pinocchio data is touched once per
evaluated configuration, whatever the number of terms.
"""

from __future__ import annotations

import numpy as np

from kctrack.body.body import Body
from kctrack.motion.point_velocity import placements_arrays


class Configuration:
    r"""Kinematics of ``body`` at ``q`` (read-only).

    ``part_R, part_t`` (P, 3, 3), (P, 3): :math:`{}^oM_i` of every part;
    ``part_J`` (P, 6, nv) their WORLD joint Jacobians. With ``with_joints``
    the same for every Pinocchio joint (``joint_R``, ``joint_t``,
    ``joint_J``; index 0 is the universe, or the fixed base's placement).
    """

    def __init__(self, body: Body, q: np.ndarray, with_joints: bool = False) -> None:
        self.q = np.array(q, dtype=float)
        self.q.flags.writeable = False
        body.forward(self.q)
        self.part_R, self.part_t = placements_arrays(body.part_placements())
        self.part_J = body.part_jacobians()
        if with_joints:
            self.joint_R, self.joint_t = placements_arrays(body.joint_placements())
            self.joint_J = body.joint_jacobians()
