"""A URDF read into Pinocchio: the model, its rigid parts and the mimic couplings.

What :meth:`kctrack.body.body.Body.from_urdf` builds a body from. Refused,
each with a :class:`~kctrack.exceptions.UrdfError` naming the file: a file
that does not parse, links that do not form a tree or have several roots,
joints other than revolute, continuous, prismatic and mimic ones (the
free-flyer root aside), and mimic chains that loop. Mimic joints Pinocchio
cannot model itself (the mimicked joint later in its tree order) stay
coordinates, coupled by :class:`MimicCoupling`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import trimesh
import yourdfpy

from kctrack.body.geometry import link_meshes
from kctrack.body.packages import default_package_dirs
from kctrack.exceptions import UrdfError
from kctrack.outputs import silenced_stderr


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


def load_urdf(
    path: Path, package_dirs: Sequence[str | Path] = (), fixed_base: bool = False
) -> tuple[pin.Model, list[Part], str, list[MimicCoupling]]:
    """Pinocchio's model of ``path``, its parts, root link and the mimic couplings it left to us.

    A free-flyer root joint unless ``fixed_base``; ``package://`` URIs resolve
    through ``package_dirs`` and then through the installed example-robot-data.
    Refuses what kctrack cannot track (module docstring) with a :class:`UrdfError`.
    """
    path = Path(path)
    if not path.is_file():
        raise UrdfError("URDF file not found", path)
    try:
        ET.parse(path)
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    except KeyError as exc:  # yourdfpy's way of saying a required attribute is missing
        raise UrdfError(f"does not parse as URDF: missing required attribute {exc}", path) from exc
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
        if (joint.nq, joint.nv) not in ((1, 1), (2, 1), (0, 0)) and not (j == 1 and not fixed_base):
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
    return model, parts, roots[0], mimics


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
