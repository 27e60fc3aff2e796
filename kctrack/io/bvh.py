"""BVH motion of a tracked body (Blender, MotionBuilder), from its Pinocchio tree.

Axes are Pose2Sim's Y-up (BVH's convention): with ``T`` the change from
the calibration world to it (X, Y, Z = world Y, Z, X), every BVH frame is
aligned with those axes at the body's rest pose (Pinocchio's neutral
configuration), so the bind pose stands as the URDF stands. For joint ``j``
at rest ``oMj(q0) = (R0_j, p0_j)`` and at ``q`` ``(R_j, p_j)``:

- its BVH frame's rotation in the Y-up world is ``G_j = T R_j R0_j^T T^T``
  (identity at rest), its origin ``T p_j``;
- its OFFSET is ``T (p0_j - p0_parent)`` [m], its parent's BVH frame at rest;
- its rotation channels hold ``G_parent^T G_j`` as Z, X, Y Euler angles [deg];
  joints that can translate (prismatic, mimic) also hold their position in
  the parent's BVH frame, ``G_parent^T T (p_j - p_parent)``, which replaces
  the offset as BVH readers take it.

HIERARCHY: the free-flyer (or the fixed base) is the ROOT, with position and
rotation channels; every other Pinocchio joint is a JOINT. Leaves end in an
End Site at their part's centre.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from kctrack.body.body import Body
from kctrack.io.trc import WORLD_TO_TRC
from kctrack.outputs import atomic_write

ROTATION = "Zrotation Xrotation Yrotation"


def _euler(R: np.ndarray) -> np.ndarray:
    """Intrinsic Z, X, Y angles [deg] of ``R`` (BVH applies its channels in listed order)."""
    return np.degrees(Rotation.from_matrix(R).as_euler("ZXY"))


def _rotates_only(shortname: str) -> bool:
    """Whether a Pinocchio joint type is a pure rotation (revolute or continuous)."""
    return shortname.startswith(("JointModelR", "JointModelRevolute"))


def write_bvh(path: str | Path, body: Body, qs: list[np.ndarray], fps: float) -> None:
    """Write the configurations ``qs`` as BVH at ``fps`` [Hz] (module docstring)."""
    model = body.model
    first = 1 if not body.fixed_base else 0
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(first + 1, model.njoints):
        children[model.parents[j]].append(j)
    if body.fixed_base:  # the base's children hang off the universe
        children[0] = [j for j in range(1, model.njoints) if model.parents[j] == 0]
    # joints that may translate (prismatic, and mimic joints, which may follow one) get
    # position channels; revolute and continuous ones only rotate
    prismatic = {
        j for j in range(1, model.njoints) if not _rotates_only(model.joints[j].shortname())
    }
    data = model.createData()

    def placements(q: np.ndarray) -> list[pin.SE3]:
        """``oMj`` of every joint at ``q`` (joint 0: the fixed base's placement)."""
        pin.forwardKinematics(model, data, q)
        oMi = [M.copy() for M in data.oMi]  # a fixed base's placement is in the model
        oMi[0] = body.base_placement
        return oMi

    rest = placements(pin.neutral(model))
    # R0_j^T T^T: from the Y-up world's axes to joint j's at rest
    align = [M.rotation.T @ WORLD_TO_TRC.T for M in rest]
    centre = {p.joint_id: WORLD_TO_TRC @ rest[p.joint_id].rotation @ p.center for p in body.parts}
    order: list[int] = []
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        root = j == first
        name = body.root_link if root else model.names[j]
        parent = model.parents[j]
        offset = (
            np.zeros(3) if root else WORLD_TO_TRC @ (rest[j].translation - rest[parent].translation)
        )
        lines.append(f"{pad}{'ROOT' if root else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {offset[0]:.6f} {offset[1]:.6f} {offset[2]:.6f}")
        if root or j in prismatic:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition {ROTATION}")
        else:
            lines.append(f"{pad}  CHANNELS 3 {ROTATION}")
        order.append(j)
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            end = centre.get(j, np.zeros(3))
            lines.append(f"{pad}  End Site")
            lines.append(f"{pad}  {{")
            lines.append(f"{pad}    OFFSET {end[0]:.6f} {end[1]:.6f} {end[2]:.6f}")
            lines.append(f"{pad}  }}")
        lines.append(f"{pad}}}")

    emit(first, 0)
    lines += ["MOTION", f"Frames: {len(qs)}", f"Frame Time: {1.0 / fps:.8f}"]
    for q in qs:
        oMi = placements(q)
        G = [WORLD_TO_TRC @ M.rotation @ A for M, A in zip(oMi, align, strict=True)]
        values: list[float] = []
        for j in order:
            if j == first:
                values += list(WORLD_TO_TRC @ oMi[j].translation)
                values += list(_euler(G[j]))
                continue
            parent = model.parents[j]
            if j in prismatic:  # a joint's position channels replace its offset (as bvhio reads)
                values += list(
                    G[parent].T @ WORLD_TO_TRC @ (oMi[j].translation - oMi[parent].translation)
                )
            values += list(_euler(G[parent].T @ G[j]))
        lines.append(" ".join(f"{v:.6f}" for v in values))
    with atomic_write(path) as handle:
        handle.write("\n".join(lines) + "\n")
