r"""OpenSim storage (``.mot``) of joint angles: a header up to ``endheader``, then a table.

Columns: ``time`` [s], the base as translations ``<root>_tx, _ty, _tz`` [m]
and rotations ``<root>_tilt, _list, _rotation`` [deg], then one column per
pose-table joint: degrees for revolute and continuous joints, metres for
prismatic ones.

The base means what OpenSim's pelvis coordinates mean. Ground G is
Pose2Sim's Y-up frame (TRC (X, Y, Z) = calibration world W's (Y, Z, X));
the root frame is read as URDF's (REP 103: x forward, y left, z up) and
turned to OpenSim's body axes O (x forward, y up, z right). The rotation
:math:`{}^G R_O = A\, {}^W R_{root}\, B^\top` (A: W -> G, B: root -> O) is
written as body-fixed Z, X, Y Euler angles (tilt about the right axis, list
about the forward axis, rotation about the vertical), OpenSim's pelvis
CustomJoint order: loaded into Pose2Sim's OpenSim model, the pelvis takes
the tracked orientation (checked against OpenSim 4.6's
``getTransformInGround``). A pelvis facing W's +y, upright, is all zeros;
an anterior tilt is negative, as OpenSim's.

The joints keep the URDF's values, which mean what OpenSim's coordinates of
the same names mean for the bundled human (``benchmarks/opensim_conventions.py``
moves each coordinate in both models and compares the segments), save
those in :data:`OPENSIM_SIGNS`, written with OpenSim's sign: the URDF's
``neck_flexion`` bends the head forward, the coordinate of that name in
Pose2Sim's OpenSim model bends it back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from kctrack.body.body import Body
from kctrack.io.pose_table import PoseTable
from kctrack.io.trc import WORLD_TO_TRC, world_to_trc
from kctrack.outputs import atomic_write

#: B: URDF root axes (x forward, y left, z up) -> OpenSim body axes (x forward, y up, z right)
ROOT_TO_OPENSIM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: per URDF robot name, the joints whose OpenSim coordinate of the same name has the other sign
OPENSIM_SIGNS: dict[str, dict[str, float]] = {"kctrack_human": {"neck_flexion": -1.0}}


def mot_columns(body: Body, table: PoseTable, fps: float) -> tuple[list[str], np.ndarray]:
    """The storage's column names and values (F, C) of ``table``."""
    root = body.root_link
    names = ["time"]
    cols = [np.asarray(table.frames, float) / fps]
    base = np.asarray(table.base, float)  # the fixed base's placement too
    names += [f"{root}_tx", f"{root}_ty", f"{root}_tz"]
    cols += list(world_to_trc(base[:, :3]).T)
    R = Rotation.from_quat(base[:, 3:7]).as_matrix()  # scalar last, as the table stores it
    euler = Rotation.from_matrix(WORLD_TO_TRC @ R @ ROOT_TO_OPENSIM.T).as_euler("ZXY")
    names += [f"{root}_tilt", f"{root}_list", f"{root}_rotation"]
    cols += list(np.degrees(euler).T)
    signs = OPENSIM_SIGNS.get(body.model.name, {})
    for k, c in enumerate(body.coordinates):
        names.append(c.name)
        values = table.joints[:, k] * signs.get(c.name, 1.0)
        cols.append(values if body.is_prismatic(c) else np.degrees(values))
    return names, np.column_stack(cols)


def mot_header(stem: str, names: list[str], count: int) -> str:
    """The storage header up to and with the column names, for ``count`` rows."""
    lines = [
        stem,
        "version=1",
        f"nRows={count}",
        f"nColumns={len(names)}",
        "inDegrees=yes",
        "endheader",
        "\t".join(names),
    ]
    return "\n".join(lines) + "\n"


def mot_rows(values: np.ndarray) -> str:
    """Rows of values (F, C), tab-separated."""
    return "".join("\t".join(f"{v:.8f}" for v in row) + "\n" for row in values)


def write_mot(path: str | Path, body: Body, table: PoseTable, fps: float) -> None:
    """Write ``table`` as OpenSim storage at ``fps`` [Hz] (module docstring)."""
    path = Path(path)
    names, values = mot_columns(body, table, fps)
    with atomic_write(path) as handle:
        handle.write(mot_header(path.stem, names, len(values)))
        handle.write(mot_rows(values))
