"""BVH motion of a tracked body (Blender, MotionBuilder), from its Pinocchio tree.

HIERARCHY: the free-flyer (or the fixed base) is the ROOT, with position and
rotation channels; every other Pinocchio joint is a JOINT whose OFFSET is
its placement in its parent joint's frame [m], with rotation channels (and,
for joints that can translate, position channels holding the whole local
position, which replace the offset as BVH readers take them). A joint's rotation is its frame's
whole rotation relative to the parent's (the URDF origin's fixed rotation
included, which BVH offsets cannot hold), as Z, X, Y Euler angles [deg].
Leaves end in an End Site at their part's centre. Axes are Pose2Sim's Y-up
(BVH's convention): X, Y, Z = calibration world Y, Z, X, applied at the root.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from kctrack.body.body import Body
from kctrack.io.trc import WORLD_TO_TRC
from kctrack.io_utils import atomic_write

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
    centre = {p.joint_id: p.center for p in body.parts}
    order: list[int] = []
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        root = j == first
        name = body.root_link if root else model.names[j]
        offset = np.zeros(3) if root else model.jointPlacements[j].translation
        if root and body.fixed_base:
            offset = np.zeros(3)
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
    data = body.data
    for q in qs:
        pin.forwardKinematics(model, data, q)
        oMi = body.joint_placements()
        values: list[float] = []
        for j in order:
            if j == first:
                M = oMi[j] if not body.fixed_base else body.base_placement
                values += list(WORLD_TO_TRC @ M.translation)
                # the root's frame stays the model's; only its placement is seen Y-up
                values += list(_euler(WORLD_TO_TRC @ M.rotation))
                continue
            parent = oMi[model.parents[j]] if model.parents[j] != 0 else oMi[0]
            local = parent.inverse() * oMi[j]
            if j in prismatic:  # a joint's position channels replace its offset (as bvhio reads)
                values += list(local.translation)
            values += list(_euler(local.rotation))
        lines.append(" ".join(f"{v:.6f}" for v in values))
    with atomic_write(path) as handle:
        handle.write("\n".join(lines) + "\n")
