"""A URDF body in Pinocchio: kinematic tree, free-flyer or fixed base, and its parts.

Frames follow Pinocchio's naming: ``oMi`` is the placement of joint ``i`` in
the world frame ``o`` (the paper's static frame *a*); ``jMf`` the placement of
frame ``f`` in its parent joint ``j``.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import trimesh

from kctrack.body.jacobians import BodyJacobians
from kctrack.body.urdf_model import MimicCoupling, Part, load_urdf
from kctrack.exceptions import UnknownName


@dataclass(frozen=True)
class Coordinate:
    """One pose-table column: a non-mimic actuated joint.

    ``kind`` is ``"scalar"`` (revolute or prismatic: ``q[idx_q]``) or
    ``"angle"`` (continuous: ``q[idx_q:idx_q+2] = (cos, sin)``).
    """

    name: str
    joint_id: int
    idx_q: int
    idx_v: int
    kind: str


class Body(BodyJacobians):
    """An articulated body: Pinocchio model, its parts' meshes and its pose coordinates.

    Build one with :meth:`from_urdf`. With a free-flyer base the first six
    tangent coordinates are the base twist (the paper's V, expressed in the
    base frame as ``pin.integrate`` uses it); with a fixed base the root link
    sits at :attr:`base_placement` and every tangent coordinate is a joint.
    """

    def __init__(
        self,
        model: pin.Model,
        parts: Sequence[Part],
        root_link: str,
        urdf_path: Path,
        fixed_base: bool,
        mimics: Sequence[MimicCoupling] = (),
    ) -> None:
        self.model = model
        self.mimics = tuple(mimics)
        self._scratch = threading.local()  # per thread: the pin.Data of scratch() and kinematics()
        self._jacobian_width = model.createData().J.shape[1]  # nv, or Pinocchio's extended nv
        self.parts = tuple(parts)
        self.root_link = root_link
        self.urdf_path = urdf_path
        self.fixed_base = fixed_base
        self.root_frame = model.getFrameId(root_link, pin.BODY)
        self._coordinates = self._build_coordinates()
        self._level0 = [j for j in range(1, model.njoints) if model.parents[j] == 0]
        self._level0_placements = [model.jointPlacements[j].copy() for j in self._level0]
        self.base_placement = pin.SE3.Identity()
        scalar = [c for c in self._coordinates if c.kind == "scalar"]
        self._scalar_q = np.array([c.idx_q for c in scalar], dtype=int)  # revolute, prismatic
        self._scalar_v = np.array([c.idx_v for c in scalar], dtype=int)
        self.lower, self.upper = self._tangent_limits()
        self._jacobian_columns = self._supporting_columns()
        self._joint_columns = self._supporting_columns(range(model.njoints))

    def copy(self) -> Body:
        """The same body on a model and data of its own (the parts' meshes shared, read-only)."""
        out = Body(
            self.model.copy(),
            self.parts,
            self.root_link,
            self.urdf_path,
            self.fixed_base,
            self.mimics,
        )
        out.base_placement = self.base_placement.copy()
        return out

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        package_dirs: Sequence[str | Path] = (),
        fixed_base: bool = False,
    ) -> Body:
        """Load ``path`` with a free-flyer root joint, or a fixed base.

        ``package://`` URIs resolve through ``package_dirs`` and then through
        the installed example-robot-data (:func:`kctrack.body.urdf_model.load_urdf`).
        """
        path = Path(path)
        model, parts, root, mimics = load_urdf(path, package_dirs, fixed_base)
        return cls(model, parts, root, path, fixed_base, mimics)

    # --------------------------------------------------------------- structure
    def _build_coordinates(self) -> tuple[Coordinate, ...]:
        model = self.model
        out = []
        first = 1 if self.fixed_base else 2
        derived = {m.name for m in self.mimics}
        for j in range(first, model.njoints):
            joint = model.joints[j]
            if joint.nq == 0 or model.names[j] in derived:  # mimic joints are no columns
                continue
            kind = "angle" if joint.nq == 2 else "scalar"
            out.append(Coordinate(model.names[j], j, joint.idx_q, joint.idx_v, kind))
        return tuple(out)

    def _tangent_limits(self) -> tuple[np.ndarray, np.ndarray]:
        lower = np.full(self.model.nv, -np.inf)
        upper = np.full(self.model.nv, np.inf)
        lower[self._scalar_v] = self.model.lowerPositionLimit[self._scalar_q]
        upper[self._scalar_v] = self.model.upperPositionLimit[self._scalar_q]
        return lower, upper

    @property
    def coordinates(self) -> tuple[Coordinate, ...]:
        """The pose-table joint columns, in model order."""
        return self._coordinates

    @property
    def joint_names(self) -> list[str]:
        """Names of the pose-table joint columns, in model order."""
        return [c.name for c in self._coordinates]

    @property
    def nv(self) -> int:
        """Number of motion parameters (6 + K with a free-flyer, K fixed)."""
        return self.model.nv

    def tangent_names(self) -> list[str]:
        """A name per tangent coordinate: base twist components, then joints."""
        names = [""] * self.nv
        if not self.fixed_base:
            names[:6] = ["base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz"]
        for c in self._coordinates:
            names[c.idx_v] = c.name
        for m in self.mimics:
            names[m.idx_v] = m.name
        return names

    def limited_range(self, c: Coordinate) -> tuple[float, float] | None:
        """``(lower, upper)`` of a coordinate with a meaningful range, else None.

        None for continuous joints and for limits wider than 100 (rad or m),
        which some URDFs use (for example +-1e16) to mean "unlimited".
        """
        if c.kind != "scalar":
            return None
        lo = float(self.model.lowerPositionLimit[c.idx_q])
        hi = float(self.model.upperPositionLimit[c.idx_q])
        if not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo > 100.0:
            return None
        return lo, hi

    def is_prismatic(self, c: Coordinate) -> bool:
        """Whether coordinate ``c`` is a prismatic joint (metres, not radians)."""
        short = self.model.joints[c.joint_id].shortname()
        return "Prismatic" in short or short in ("JointModelPX", "JointModelPY", "JointModelPZ")

    def coordinate(self, name: str) -> Coordinate:
        """The coordinate of joint ``name``; :class:`UnknownName` if there is none."""
        for c in self._coordinates:
            if c.name == name:
                return c
        raise UnknownName("joint", name, self.joint_names)

    # ----------------------------------------------------------- fixed base
    def set_base_placement(self, oMb: pin.SE3) -> None:
        """Place a fixed base's root link at ``oMb`` in the world.

        Implemented by pre-multiplying the placements of the joints hanging off
        the universe; part 0's mesh (if any) is handled by the callers through
        :meth:`part_placements`. Only meaningful for fixed-base bodies.
        """
        if not self.fixed_base:
            raise ValueError("set_base_placement is for fixed-base bodies; set q[:7] instead")
        self.base_placement = oMb.copy()
        for j, placement in zip(self._level0, self._level0_placements, strict=True):
            self.model.jointPlacements[j] = oMb * placement

    # ------------------------------------------------------------- kinematics
    def neutral(self) -> np.ndarray:
        """The neutral configuration, clipped into the joint limits."""
        return self.clip(pin.neutral(self.model))

    def random_configuration(self, rng: np.random.Generator, scale: float = 1.0) -> np.ndarray:
        """A seeded random configuration inside the limits.

        Each bounded joint is drawn around its range's centre, ``scale`` = 1
        spanning the whole range; the base gets a random pose near the origin.
        """
        q = pin.neutral(self.model)
        for c in self._coordinates:
            limits = self.limited_range(c)
            if c.kind == "angle":
                a = rng.uniform(-np.pi, np.pi) * scale
                q[c.idx_q : c.idx_q + 2] = np.cos(a), np.sin(a)
            elif limits is not None:
                mid, half = 0.5 * (limits[0] + limits[1]), 0.5 * (limits[1] - limits[0]) * scale
                q[c.idx_q] = rng.uniform(mid - half, mid + half)
            else:
                q[c.idx_q] = rng.uniform(-1.0, 1.0) * scale
        if not self.fixed_base:
            q[:3] = rng.normal(0.0, 0.3, 3)
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        return self.enforce_mimic(q)

    def clip(self, q: np.ndarray) -> np.ndarray:
        """``q`` with every bounded joint clipped into its limits (a copy)."""
        q = np.array(q, dtype=float)
        iq = self._scalar_q
        q[iq] = np.clip(q[iq], self.model.lowerPositionLimit[iq], self.model.upperPositionLimit[iq])
        return self.enforce_mimic(q)

    def limit_gaps(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``lower - q`` and ``upper - q`` per tangent coordinate (+-inf where unbounded).

        Revolute and prismatic joints integrate linearly, so a tangent step
        between these gaps keeps ``q`` within its limits.
        """
        lower, upper = self.lower.copy(), self.upper.copy()
        lower[self._scalar_v] -= q[self._scalar_q]
        upper[self._scalar_v] -= q[self._scalar_q]
        return lower, upper

    def enforce_mimic(self, q: np.ndarray) -> np.ndarray:
        """Set every coupled mimic joint of ``q`` from its parent (in place; returns q)."""
        for m in self.mimics:
            q[m.idx_q] = m.multiplier * q[m.parent_idx_q] + m.offset
        return q

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``pin.integrate`` followed by the mimic couplings: q (+) v on the body's manifold."""
        return self.enforce_mimic(pin.integrate(self.model, q, v))

    def _thread_data(self, slot: str) -> pin.Data:
        """The calling thread's ``pin.Data`` for ``slot`` (made once: 1.5 ms)."""
        local = self._scratch.__dict__
        if slot not in local:
            local[slot] = self.model.createData()
        return local[slot]

    def scratch(self, q: np.ndarray) -> pin.Data:
        """Forward kinematics at ``q`` on a ``pin.Data`` of this thread alone.

        The body holds no kinematic state: every reader is handed the data it
        reads (``data`` of :meth:`joint_placements`, :meth:`part_placements`).
        The data is this thread's and is overwritten by its next call (1.4 us),
        so readers copy out of it at once.
        """
        data = self._thread_data("scratch")
        pin.forwardKinematics(self.model, data, q)
        return data

    def kinematics(self, q: np.ndarray) -> pin.Data:
        """Forward kinematics and joint Jacobians at ``q``, on this thread's own ``pin.Data``.

        As :meth:`scratch`, with ``pin.computeJointJacobians``: pass it as
        ``data`` to :meth:`part_jacobians` and :meth:`joint_jacobians` too.
        A data of its own, so a :meth:`scratch` in between leaves it alone.
        """
        data = self._thread_data("kinematics")
        pin.computeJointJacobians(self.model, data, q)
        return data

    def part_placements(
        self, q: np.ndarray | None = None, data: pin.Data | None = None
    ) -> list[pin.SE3]:
        """``oMi`` of every part, in :attr:`parts` order, at ``q`` or from ``data``.

        Copies, not views into the data (0.5 us a part).
        """
        if data is None:
            if q is None:
                raise TypeError("part_placements needs q or data")
            data = self.scratch(q)
        oMi = data.oMi.tolist()  # 4x faster than indexing data.oMi
        base = self.base_placement
        return [oMi[p.joint_id].copy() if p.joint_id else base.copy() for p in self.parts]

    def joint_placements(self, joint_ids: np.ndarray | None, data: pin.Data) -> list[pin.SE3]:
        """``oMi`` of joints ``joint_ids`` (None: all) in ``data``, as copies.

        Joint 0 stands for the fixed base's placement. ``data``: after
        ``pin.forwardKinematics`` (:meth:`scratch`, :meth:`kinematics`).
        """
        oMi = data.oMi.tolist()
        oMi[0] = self.base_placement
        ids = range(len(oMi)) if joint_ids is None else np.asarray(joint_ids).tolist()
        return [oMi[j].copy() for j in ids]

    def sample_surface(self, per_part: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Seeded points on every part's mesh: part indices (N,), part-frame points (N, 3)."""
        parts, local = [], []
        for k, part in enumerate(self.parts):
            points, _ = trimesh.sample.sample_surface(part.mesh, per_part, seed=seed + k)
            parts.append(np.full(len(points), k))
            local.append(points)
        return np.concatenate(parts), np.concatenate(local)

    def base_pose(self, q: np.ndarray) -> np.ndarray:
        """The root link's world pose as ``[x, y, z, qx, qy, qz, qw]``."""
        if self.fixed_base:
            return pin.SE3ToXYZQUAT(self.base_placement)
        oMi = pin.XYZQUATToSE3(q[:7])
        return pin.SE3ToXYZQUAT(oMi * self.model.frames[self.root_frame].placement)

    def base_pose_rotation(self, q: np.ndarray) -> np.ndarray:
        """Rotation (3, 3) of the free-flyer joint in the world (the base tangent's frame)."""
        if self.fixed_base:
            return self.base_placement.rotation.copy()
        return pin.XYZQUATToSE3(q[:7]).rotation

    def set_base_pose(self, q: np.ndarray, pose: np.ndarray) -> None:
        """Write the root link's world pose ``pose`` (xyz + quaternion xyzw) into ``q``."""
        oMb = pin.XYZQUATToSE3(np.asarray(pose, dtype=float))
        if self.fixed_base:
            self.set_base_placement(oMb)
        else:
            oMi = oMb * self.model.frames[self.root_frame].placement.inverse()
            q[:7] = pin.SE3ToXYZQUAT(oMi)

    def joint_values(self, q: np.ndarray) -> np.ndarray:
        """The pose-table joint values of ``q`` (continuous joints as one angle)."""
        out = np.empty(len(self._coordinates))
        for k, c in enumerate(self._coordinates):
            if c.kind == "angle":
                out[k] = np.arctan2(q[c.idx_q + 1], q[c.idx_q])
            else:
                out[k] = q[c.idx_q]
        return out

    def set_joint_values(self, q: np.ndarray, values: np.ndarray) -> None:
        """Write pose-table joint ``values`` (model order) into ``q``."""
        for c, value in zip(self._coordinates, values, strict=True):
            if c.kind == "angle":
                q[c.idx_q : c.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                q[c.idx_q] = value
        self.enforce_mimic(q)
