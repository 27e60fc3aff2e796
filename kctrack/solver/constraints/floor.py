r"""Floor contact: the feet stay at or above the floor plane.

With the floor the world plane :math:`z = h` (the calibration's ground,
``h = 0`` by default), every contact point :math:`p` of a foot, at world
position :math:`{}^o p(q) = R_i\, p + t_i` on its part i, must satisfy
:math:`e_z^\top {}^o p(q \oplus \delta) \ge h`. To first order in the step,
with Pinocchio's WORLD joint Jacobian :math:`J_i = [J_v; J_\omega]` (the
velocity of the point at the world origin, then the angular velocity),

.. math::

    \dot p = J_v \delta + J_\omega \delta \times {}^o p, \qquad
    e_z^\top \dot p = \big(J_{v,z} + p_y J_{\omega,x} - p_x J_{\omega,y}\big)\,\delta
    \ge h - {}^o p_z ,

one linear row per contact point. The feet are the parts with no part below
them in the tree whose lowest point, at a reference pose standing in the
world (the track's start; the neutral pose by default), lies within
:data:`FOOT_BAND` of the body's height of its lowest point. A foot's
points are its convex hull's vertices: at each linearisation the
:data:`POINTS_PER_FOOT` lowest of them give the rows (so the hull's lowest
point is always among them, whatever the foot's orientation), and the
violation is the hull's own depth. Points higher than :data:`REACH` above
the floor cannot touch it within a step and stay inactive.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from kctrack.body.body import Body
from kctrack.exceptions import SettingsError
from kctrack.solver.constraints.base import INFINITY, Linearised

#: share of the body's neutral height above its lowest point within which a leaf part is a foot
FOOT_BAND = 0.1
#: contact points (rows) per foot at each linearisation: its lowest hull vertices
POINTS_PER_FOOT = 8
#: height above the floor [m] beyond which a point's row is left inactive
REACH = 0.3
#: feet deeper than this below the floor at the reference pose [m]: the floor is elsewhere
MISMATCH = 0.1


class FloorContact:
    """The feet at or above the floor ``z = height`` (module docstring)."""

    name = "floor"
    #: what ``--constraint`` says of it
    help = "the feet at or above z = 0, floor=H at or above z = H [m]"

    def __init__(
        self, body: Body, reference: np.ndarray | None = None, height: float = 0.0
    ) -> None:
        if not np.isfinite(height):
            raise SettingsError(f"the floor's height must be a finite length [m], got {height}")
        self.body, self.height = body, float(height)
        reference = body.neutral() if reference is None else np.asarray(reference, float)
        self.parts, self.points = contact_points(body, reference)
        if not self.parts:
            raise SettingsError(
                "the floor constraint found no foot: no part at the end of a chain lies "
                f"near {body.urdf_path.name}'s lowest point at the start pose"
            )
        self.joints = np.array([body.parts[k].joint_id for k in self.parts], dtype=int)
        self.size = int(sum(min(POINTS_PER_FOOT, len(p)) for p in self.points))
        self._data = body.model.createData()  # kinematics of its own
        depth = self.violation(reference)
        if depth > MISMATCH:
            lowest = self.height - depth
            raise SettingsError(
                f"the floor z = {self.height:g} m lies {depth:.2f} m above the feet at the start "
                f"pose: here z = {self.height:g} is not the floor (the feet are at z = "
                f"{lowest:.2f}; --constraint floor={lowest:.2f} puts it there)"
            )

    @staticmethod
    def parse(value: str | None) -> dict[str, float]:
        """The keywords of ``--constraint floor`` (z = 0) or ``floor=HEIGHT`` [m]."""
        if value is None:
            return {}
        try:
            return {"height": float(value)}
        except ValueError:
            raise SettingsError(f"floor=HEIGHT takes a height in metres, got {value!r}") from None

    def world_points(self, q: np.ndarray) -> list[np.ndarray]:
        """Each foot's hull vertices in the world (k, 3) at ``q``."""
        pin.forwardKinematics(self.body.model, self._data, q)
        return self._placed(self._data)

    def _placed(self, data: pin.Data) -> list[np.ndarray]:
        """The feet's hull vertices at the placements ``data`` holds."""
        placements = self.body.joint_placements(self.joints, data)
        return [
            local @ M.rotation.T + M.translation
            for M, local in zip(placements, self.points, strict=True)
        ]

    def contacts(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""The rows' points at ``q``: indices into the feet's stacked hull vertices, heights, rows.

        Per foot its :data:`POINTS_PER_FOOT` lowest vertices; the rows are
        :math:`e_z^\top \dot p` per unit step (m, nv).
        """
        pin.computeJointJacobians(self.body.model, self._data, q)
        world = self._placed(self._data)
        J = self.body.joint_jacobians(self.joints, self._data)  # WORLD, (n_feet, 6, nv)
        index, heights, rows = [], [], []
        offset = 0
        for p, Jf in zip(world, J, strict=True):
            k = min(POINTS_PER_FOOT, len(p))
            chosen = np.argpartition(p[:, 2], k - 1)[:k]
            c = p[chosen]
            rows.append(Jf[2] + c[:, 1:2] * Jf[3] - c[:, 0:1] * Jf[4])
            heights.append(c[:, 2])
            index.append(offset + chosen)
            offset += len(p)
        if not rows:
            return np.zeros(0, int), np.zeros(0), np.zeros((0, self.body.nv))
        return np.concatenate(index), np.concatenate(heights), np.concatenate(rows)

    def linearise(self, q: np.ndarray) -> Linearised:
        """The rows ``C delta >= h - z`` of the contact points (module docstring)."""
        _, z, C = self.contacts(q)
        gap = self.height - z
        lower = np.where(-gap > REACH, -INFINITY, gap)  # out of reach: inactive
        return Linearised(C, lower, np.full(len(lower), INFINITY))

    def violation(self, q: np.ndarray) -> float:
        """The depth of the feet's lowest hull vertex below the floor [m] (0 when none is)."""
        world = self.world_points(q)
        lowest = min((float(p[:, 2].min()) for p in world), default=np.inf)
        return max(self.height - lowest, 0.0)


def contact_points(body: Body, reference: np.ndarray) -> tuple[list[int], list[np.ndarray]]:
    """The feet's part indices; each foot's hull vertices in its part frame (module docstring)."""
    model = body.model
    data = model.createData()
    pin.forwardKinematics(model, data, reference)
    joints = [p.joint_id for p in body.parts]
    below = {j: any(k != j and j in model.supports[k] for k in joints) for j in joints}
    hulls, lowest = [], []
    for part in body.parts:
        M = data.oMi[part.joint_id] if part.joint_id else body.base_placement
        local = np.asarray(part.mesh.convex_hull.vertices, float)
        hulls.append((local, local @ M.rotation.T + M.translation))
        lowest.append(hulls[-1][1][:, 2].min())
    if not hulls:
        return [], []
    tops = [w[:, 2].max() for _, w in hulls]
    band = FOOT_BAND * (max(tops) - min(lowest))
    feet = [
        k
        for k, part in enumerate(body.parts)
        if not below[part.joint_id] and lowest[k] <= min(lowest) + band
    ]
    return feet, [hulls[k][0] for k in feet]
