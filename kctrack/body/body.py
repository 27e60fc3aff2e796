"""A URDF body in Pinocchio: kinematic tree, free-flyer or fixed base, and its parts.

Frames follow Pinocchio's naming: ``oMi`` is the placement of joint ``i`` in
the world frame ``o`` (the paper's static frame *a*); ``jMf`` the placement of
frame ``f`` in its parent joint ``j``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import trimesh
import yourdfpy

from kctrack.body.geometry import link_meshes
from kctrack.body.packages import default_package_dirs
from kctrack.exceptions import UnknownName, UrdfError
from kctrack.io_utils import silenced_stderr


@dataclass(frozen=True)
class Part:
    """A rigid part: every link that moves with Pinocchio joint ``joint_id``.

    ``mesh`` is the union of those links' visuals, expressed in the joint frame.
    ``center`` and ``radius`` bound it (a sphere in the joint frame).
    """

    joint_id: int
    name: str
    links: tuple[str, ...]
    mesh: trimesh.Trimesh
    center: np.ndarray
    radius: float


@dataclass(frozen=True)
class MimicCoupling:
    """A mimic joint Pinocchio could not model itself: ``q_m = multiplier q_p + offset``.

    Indices are into q and the tangent; the mimic joint stays a coordinate of
    the model, derived from its parent after every update, and its Jacobian
    column is folded onto the parent's (chain rule).
    """

    name: str
    idx_q: int
    idx_v: int
    parent_idx_q: int
    parent_idx_v: int
    multiplier: float
    offset: float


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


class Body:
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
        self.data = model.createData()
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
        the installed example-robot-data.
        """
        path = Path(path)
        if not path.is_file():
            raise UrdfError("URDF file not found", path)
        try:
            ET.parse(path)
            urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
        except KeyError as exc:  # yourdfpy's way of saying a required attribute is missing
            raise UrdfError(
                f"does not parse as URDF: missing required attribute {exc}", path
            ) from exc
        except Exception as exc:
            raise UrdfError(f"does not parse as URDF: {exc}", path) from exc
        if urdf.robot is None or not urdf.robot.links:
            raise UrdfError("URDF has no links", path)
        _check_tree(ET.parse(path).getroot(), path)
        mimics: list[MimicCoupling] = []
        try:
            model = _build_model(path, fixed_base, mimic=True)
        except Exception as exc:
            if "mimic" not in str(exc):
                raise UrdfError(f"Pinocchio cannot build a model: {exc}", path) from exc
            # Pinocchio's mimic joints need the mimicked joint first in its tree order;
            # otherwise keep mimic joints as coordinates and couple them here.
            try:
                model = _build_model(path, fixed_base, mimic=False)
            except Exception as exc2:
                raise UrdfError(f"Pinocchio cannot build a model: {exc2}", path) from exc2
            mimics = _mimic_couplings(model, urdf, path)
        for j in range(1, model.njoints):
            joint = model.joints[j]
            if (joint.nq, joint.nv) not in ((1, 1), (2, 1), (0, 0)) and not (
                j == 1 and not fixed_base
            ):
                raise UrdfError(
                    f"joint {model.names[j]!r} ({joint.shortname()}) is not supported: "
                    "only revolute, continuous, prismatic and mimic joints",
                    path,
                )
        dirs = default_package_dirs(package_dirs)
        meshes = link_meshes(urdf, path, dirs)
        parts = _group_parts(model, meshes, path)
        children = {j.child for j in urdf.robot.joints}
        roots = [link.name for link in urdf.robot.links if link.name not in children]
        if len(roots) != 1:
            raise UrdfError(f"URDF must have exactly one root link, found {roots}", path)
        return cls(model, parts, roots[0], path, fixed_base, mimics)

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

    def forward(self, q: np.ndarray) -> None:
        """Forward kinematics and joint Jacobians at ``q`` into :attr:`data`."""
        pin.computeJointJacobians(self.model, self.data, q)

    def part_placements(self, q: np.ndarray | None = None) -> list[pin.SE3]:
        """``oMi`` of every part, in :attr:`parts` order (at :meth:`forward`'s q if None)."""
        if q is not None:
            pin.forwardKinematics(self.model, self.data, q)
        oMi = self.data.oMi.tolist()  # references into data, 4x faster than indexing
        return [oMi[p.joint_id] if p.joint_id else self.base_placement for p in self.parts]

    def _at_generic_pose(self, jacobians: Callable[[], np.ndarray]) -> np.ndarray:
        """``jacobians()``'s nonzero pattern at a seeded random configuration.

        A generic pose, where no column vanishes by accident; computed in a
        ``pin.Data`` of its own, so :attr:`data` keeps the last :meth:`forward`.
        """
        workspace, self.data = self.data, self.model.createData()
        try:
            self.forward(self.random_configuration(np.random.default_rng(0)))
            return np.any(jacobians() != 0.0, axis=1)
        finally:
            self.data = workspace

    def part_support(self) -> np.ndarray:
        """Mask ``(n_parts, nv)``: which tangent coordinates move each part."""
        return self._at_generic_pose(self.part_jacobians)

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
        if self.data.J.shape[1] != self.nv:
            return None
        ids = [p.joint_id for p in self.parts] if joint_ids is None else list(joint_ids)
        mask = np.zeros((len(ids), self.nv))
        for k, joint_id in enumerate(ids):
            for j in self.model.supports[joint_id] if joint_id else ():
                joint = self.model.joints[j]
                mask[k, joint.idx_v : joint.idx_v + joint.nv] = 1.0
        return mask

    def part_jacobians(self) -> np.ndarray:
        """WORLD-frame joint Jacobians of every part, shape ``(n_parts, 6, nv)``.

        Row order is Pinocchio's: linear velocity of the point at the world
        origin, then angular velocity. Requires :meth:`forward` first.
        """
        return self._world_jacobians([p.joint_id for p in self.parts], self._jacobian_columns)

    def joint_jacobians(self, joint_ids: np.ndarray | None = None) -> np.ndarray:
        """WORLD-frame Jacobians of joints ``joint_ids`` (default all), ``(n, 6, nv)``.

        As :meth:`part_jacobians`, for any of Pinocchio's joints (keypoints may
        sit on joints that carry no geometry; joint 0 gives zeros). Requires
        :meth:`forward` first.
        """
        ids = np.arange(self.model.njoints) if joint_ids is None else np.asarray(joint_ids)
        columns = None if self._joint_columns is None else self._joint_columns[ids]
        return self._world_jacobians(ids.tolist(), columns)

    def _world_jacobians(self, joint_ids: Sequence[int], columns: np.ndarray | None) -> np.ndarray:
        if columns is not None:
            # getJointJacobian(WORLD) of joint i is data.J on the columns that support i
            out = self.data.J[None] * columns[:, None, :]
        else:  # Pinocchio's own mimic joints: data.J spans the extended tangent
            out = np.zeros((len(joint_ids), 6, self.nv))
            for k, joint_id in enumerate(joint_ids):
                if joint_id != 0:
                    out[k] = pin.getJointJacobian(self.model, self.data, joint_id, pin.WORLD)
        for m in self.mimics:  # chain rule through q_m = multiplier q_p + offset
            out[:, :, m.parent_idx_v] += m.multiplier * out[:, :, m.idx_v]
            out[:, :, m.idx_v] = 0.0
        return out

    def joint_placements(self, joint_ids: np.ndarray | None = None) -> list[pin.SE3]:
        """``oMi`` of joints ``joint_ids`` (default all) at :meth:`forward`'s q.

        Joint 0 stands for the fixed base's placement.
        """
        oMi = self.data.oMi.tolist()
        oMi[0] = self.base_placement
        return oMi if joint_ids is None else [oMi[j] for j in np.asarray(joint_ids).tolist()]

    def joint_support(self) -> np.ndarray:
        """Mask ``(njoints, nv)``: which tangent coordinates move each joint's frame."""
        return self._at_generic_pose(self.joint_jacobians)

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


def _check_tree(root: ET.Element, path: Path) -> None:
    """Refuse a URDF whose links do not form a tree (a link with two parents)."""
    parents: dict[str, str] = {}
    for joint in root.findall("joint"):
        child = joint.find("child")
        name = child.get("link") if child is not None else None
        if name is None:
            continue
        if name in parents:
            raise UrdfError(
                f"link {name!r} is the child of two joints ({parents[name]!r} and "
                f"{joint.get('name')!r}): a URDF must be a tree",
                path,
            )
        parents[name] = str(joint.get("name"))


def _build_model(path: Path, fixed_base: bool, mimic: bool) -> pin.Model:
    with silenced_stderr():  # urdfdom prints its own C++ lines before raising
        if fixed_base:
            return pin.buildModelFromUrdf(str(path), mimic=mimic)
        return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer(), mimic=mimic)


def _mimic_couplings(model: pin.Model, urdf: yourdfpy.URDF, path: Path) -> list[MimicCoupling]:
    """Couplings of the URDF's mimic joints, chains (a mimic of a mimic) composed."""
    direct = {
        j.name: (j.mimic.joint, float(j.mimic.multiplier or 1.0), float(j.mimic.offset or 0.0))
        for j in urdf.robot.joints
        if j.mimic is not None
    }
    out = []
    for name in direct:
        parent, mult, offset = direct[name]
        seen = {name}
        while parent in direct:  # compose q_p = m2 q_pp + o2 into q = m1 q_p + o1
            if parent in seen:
                raise UrdfError(f"mimic joints form a cycle through {parent!r}", path)
            seen.add(parent)
            parent, m2, o2 = direct[parent]
            mult, offset = mult * m2, mult * o2 + offset
        for joint_name in (name, parent):
            if not model.existJointName(joint_name):
                raise UrdfError(f"mimic joint {name!r}: no joint {joint_name!r} in the model", path)
        jm, jp = model.joints[model.getJointId(name)], model.joints[model.getJointId(parent)]
        if jm.nq != 1 or jp.nq != 1:
            raise UrdfError(f"mimic joint {name!r}: only revolute and prismatic joints", path)
        out.append(MimicCoupling(name, jm.idx_q, jm.idx_v, jp.idx_q, jp.idx_v, mult, offset))
    return out


def _group_parts(model: pin.Model, meshes: dict[str, trimesh.Trimesh], path: Path) -> list[Part]:
    by_joint: dict[int, list[tuple[str, trimesh.Trimesh]]] = {}
    for link, mesh in meshes.items():
        if not model.existFrame(link, pin.BODY):
            raise UrdfError(f"link {link!r} has no frame in the Pinocchio model", path)
        frame = model.frames[model.getFrameId(link, pin.BODY)]
        placed = mesh.copy()
        placed.apply_transform(frame.placement.homogeneous)
        by_joint.setdefault(frame.parentJoint, []).append((link, placed))
    parts = []
    for joint_id in sorted(by_joint):
        links, pieces = zip(*by_joint[joint_id], strict=True)
        mesh = trimesh.util.concatenate(list(pieces))
        center = 0.5 * (mesh.vertices.min(axis=0) + mesh.vertices.max(axis=0))
        radius = float(np.linalg.norm(mesh.vertices - center, axis=1).max())
        parts.append(Part(joint_id, model.names[joint_id], tuple(links), mesh, center, radius))
    if not parts:
        raise UrdfError("URDF has no visual geometry to track", path)
    return parts
