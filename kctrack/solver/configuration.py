"""A configuration snapshot: forward kinematics at ``q`` once, then placements and Jacobians.

Every term of a frame's objective reads the same snapshot (pink's
``Configuration``), so kinematics run once per evaluated configuration,
whatever the number of terms, on a ``pin.Data`` the body hands this thread
(:meth:`kctrack.body.body.Body.kinematics`); the snapshot owns copies.
"""

from __future__ import annotations

import numpy as np

from kctrack.body.body import Body
from kctrack.motion.point_velocity import placements_arrays


class Configuration:
    r"""Kinematics of ``body`` at ``q`` (read-only).

    With ``parts``: ``part_R, part_t`` (P, 3, 3), (P, 3), :math:`{}^oM_i` of
    every part, and ``part_J`` (P, 6, nv) their WORLD joint Jacobians. With
    ``joints`` (sorted Pinocchio joint ids) the same for those joints
    (``joint_R``, ``joint_t``, ``joint_J``; joint 0 is the universe, or the
    fixed base's placement); :meth:`joint_rows` maps ids to their rows.
    """

    def __init__(
        self, body: Body, q: np.ndarray, parts: bool = True, joints: np.ndarray | None = None
    ) -> None:
        self.q = np.array(q, dtype=float)
        self.q.flags.writeable = False
        data = body.kinematics(self.q)  # this thread's; everything below is copied out
        if parts:
            self.part_R, self.part_t = placements_arrays(body.part_placements(data=data))
            self.part_J = body.part_jacobians(data)
        self.joints = joints
        if joints is not None:
            self.joint_R, self.joint_t = placements_arrays(body.joint_placements(joints, data))
            self.joint_J = body.joint_jacobians(joints, data)

    def joint_rows(self, joint_ids: np.ndarray) -> np.ndarray:
        """Rows of ``joint_R``, ``joint_t``, ``joint_J`` holding joints ``joint_ids``."""
        assert self.joints is not None
        return np.searchsorted(self.joints, joint_ids)
