"""WORLD Jacobians of a body's joints and parts, and which coordinates move what.

Mixed into :class:`kctrack.body.body.Body` (its kinematics' half): Pinocchio's
``getJointJacobian(WORLD)`` read off ``data.J`` on each joint's supporting
columns, with the body's mimic couplings folded in by the chain rule.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from kctrack.body.urdf_model import MimicCoupling, Part


class BodyJacobians:
    """The Jacobian half of :class:`~kctrack.body.body.Body` (module docstring)."""

    model: pin.Model
    _jacobian_width: int
    parts: tuple[Part, ...]
    mimics: tuple[MimicCoupling, ...]
    nv: int
    _jacobian_columns: np.ndarray | None
    _joint_columns: np.ndarray | None

    #: the body's seeded random configuration inside its limits (:class:`Body`)
    random_configuration: Callable[[np.random.Generator], np.ndarray]

    def _support_of(self, joint_ids: Sequence[int], columns: np.ndarray | None) -> np.ndarray:
        """The WORLD Jacobians' nonzero pattern of ``joint_ids`` at a seeded random pose.

        A generic pose, where no column vanishes by accident.
        """
        data = self.model.createData()
        q = self.random_configuration(np.random.default_rng(0))
        pin.computeJointJacobians(self.model, data, q)
        return np.any(self._world_jacobians(joint_ids, columns, data) != 0.0, axis=1)

    def part_support(self) -> np.ndarray:
        """Mask ``(n_parts, nv)``: which tangent coordinates move each part."""
        return self._support_of([p.joint_id for p in self.parts], self._jacobian_columns)

    def coordinates_without_geometry(self) -> list[str]:
        """Pose-table joints that move no part with geometry: no pixel can ever show them."""
        moves = self.part_support().any(axis=0)
        return [c.name for c in self.coordinates if not moves[c.idx_v]]

    def _supporting_columns(self, joint_ids: Sequence[int] | None = None) -> np.ndarray | None:
        """Mask ``(n, nv)`` of the tangent columns of each joint's support.

        ``joint_ids`` default to the parts' joints. None when Pinocchio models
        mimic joints itself (its ``data.J`` then spans the extended tangent,
        not ``nv`` columns).
        """
        if self._jacobian_width != self.nv:
            return None
        ids = [p.joint_id for p in self.parts] if joint_ids is None else list(joint_ids)
        mask = np.zeros((len(ids), self.nv))
        for k, joint_id in enumerate(ids):
            for j in self.model.supports[joint_id] if joint_id else ():
                joint = self.model.joints[j]
                mask[k, joint.idx_v : joint.idx_v + joint.nv] = 1.0
        return mask

    def part_jacobians(self, data: pin.Data) -> np.ndarray:
        """WORLD-frame joint Jacobians of every part, shape ``(n_parts, 6, nv)``.

        Row order is Pinocchio's: linear velocity of the point at the world
        origin, then angular velocity. ``data``: after
        ``pin.computeJointJacobians`` (:meth:`~kctrack.body.body.Body.kinematics`).
        """
        parts = [p.joint_id for p in self.parts]
        return self._world_jacobians(parts, self._jacobian_columns, data)

    def joint_jacobians(self, joint_ids: np.ndarray | None, data: pin.Data) -> np.ndarray:
        """WORLD-frame Jacobians of joints ``joint_ids`` (default all), ``(n, 6, nv)``.

        As :meth:`part_jacobians`, for any of Pinocchio's joints (keypoints may
        sit on joints that carry no geometry; joint 0 gives zeros).
        """
        ids = np.arange(self.model.njoints) if joint_ids is None else np.asarray(joint_ids)
        columns = None if self._joint_columns is None else self._joint_columns[ids]
        return self._world_jacobians(ids.tolist(), columns, data)

    def _world_jacobians(
        self, joint_ids: Sequence[int], columns: np.ndarray | None, data: pin.Data
    ) -> np.ndarray:
        if columns is not None:
            # getJointJacobian(WORLD) of joint i is data.J on the columns that support i
            out = data.J[None] * columns[:, None, :]
        else:  # Pinocchio's own mimic joints: data.J spans the extended tangent
            out = np.zeros((len(joint_ids), 6, self.nv))
            for k, joint_id in enumerate(joint_ids):
                if joint_id != 0:
                    out[k] = pin.getJointJacobian(self.model, data, joint_id, pin.WORLD)
        for m in self.mimics:  # chain rule through q_m = multiplier q_p + offset
            out[:, :, m.parent_idx_v] += m.multiplier * out[:, :, m.idx_v]
            out[:, :, m.idx_v] = 0.0
        return out

    def joint_support(self) -> np.ndarray:
        """Mask ``(njoints, nv)``: which tangent coordinates move each joint's frame."""
        return self._support_of(list(range(self.model.njoints)), self._joint_columns)
