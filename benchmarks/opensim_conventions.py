"""Do ``angles.mot``'s coordinates mean what OpenSim's of the same names do? Both models moved.

Pose2Sim's OpenSim model (``Model_Pose2Sim_simple.osim``, probed by
:mod:`opensim_pose_probe` in Pose2Sim's environment) and kctrack's bundled
human are set to the same coordinate values, as ``angles.mot`` would write
them (the writer's signs, :data:`kctrack.io.mot.OPENSIM_SIGNS`, applied),
and the direction of the segment each coordinate turns is compared in the
pelvis frame (OpenSim's axes: x forward, y up, z right):

* **at zero**: the angle between the two models' segments with every
  coordinate 0 (their neutral poses differ by this much);
* **moved**: the cosine between the two segments' motions when the
  coordinate goes from its base pose to +0.3 rad (1: the same sense, -1:
  the other sign); a twist is seen with the next joint bent;
* **combined**: the angle between the segments with a 3-axis joint turned
  on all its axes at once (the same Euler order gives the difference at zero).

    python benchmarks/opensim_conventions.py --pose2sim-python P2S/bin/python
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from kctrack.body.body import Body
from kctrack.data import bundled_urdf
from kctrack.io.mot import OPENSIM_SIGNS
from kctrack.keypoints.landmarks import LANDMARKS

#: coordinate -> (segment's first and second marker, the base pose it moves from)
MOVED = {
    "hip_flexion_r": ("RHip", "RKnee", {}),
    "hip_adduction_r": ("RHip", "RKnee", {}),
    "hip_rotation_r": ("RKnee", "RAnkle", {"knee_angle_r": 1.0}),
    "knee_angle_r": ("RKnee", "RAnkle", {}),
    "ankle_angle_r": ("RHeel", "RBigToe", {}),
    "subtalar_angle_r": ("RBigToe", "RSmallToe", {}),
    "arm_flex_r": ("RShoulder", "RElbow", {}),
    "arm_add_r": ("RShoulder", "RElbow", {}),
    "arm_rot_r": ("RElbow", "RWrist", {"elbow_flex_r": 1.0}),
    "elbow_flex_r": ("RElbow", "RWrist", {}),
    "pro_sup_r": ("RPinky", "RIndex", {}),
    "wrist_flex_r": ("RWrist", "RIndex", {}),
    "wrist_dev_r": ("RWrist", "RIndex", {}),
    "neck_flexion": ("Neck", "Nose", {}),
    "neck_bending": ("REye", "LEye", {}),
    "neck_rotation": ("REye", "LEye", {}),
}
MOVED |= {
    name[:-2] + "_l": ("L" + a[1:], "L" + b[1:], {k[:-2] + "_l": v for k, v in base.items()})
    for name, (a, b, base) in list(MOVED.items())
    if name.endswith("_r")
}
#: 3-axis joints turned on every axis: pose name -> (values, segments)
COMBINED = {
    "hip": ({"hip_flexion_r": 0.6, "hip_adduction_r": -0.3, "hip_rotation_r": 0.4,
             "knee_angle_r": 1.0}, [("RHip", "RKnee"), ("RKnee", "RAnkle")]),
    "shoulder": ({"arm_flex_r": 0.5, "arm_add_r": -0.3, "arm_rot_r": 0.4, "elbow_flex_r": 1.0},
                 [("RShoulder", "RElbow"), ("RElbow", "RWrist")]),
    "neck": ({"neck_flexion": 0.3, "neck_bending": 0.2, "neck_rotation": 0.4},
             [("REye", "LEye"), ("Neck", "Nose")]),
}  # fmt: skip
STEP = 0.3


def mot_configuration(body: Body, values: dict[str, float]) -> np.ndarray:
    """The bundled human's configuration at ``angles.mot`` coordinate ``values`` [rad].

    Neutral elsewhere; the writer's signs (:data:`OPENSIM_SIGNS`) undone.
    """
    signs = OPENSIM_SIGNS.get(body.model.name, {})
    q = body.neutral()
    for c in body.coordinates:
        if c.name in values:
            q[c.idx_q] = values[c.name] * signs.get(c.name, 1.0)
    return q


def kctrack_markers(body: Body, values: dict[str, float]) -> dict[str, np.ndarray]:
    """The bundled landmarks in the pelvis frame (OpenSim's axes) at ``angles.mot`` ``values``."""
    q = mot_configuration(body, values)
    model = body.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    out = {}
    for name, (frame, offset) in LANDMARKS["human"].items():
        p = data.oMf[model.getFrameId(frame)].act(np.asarray(offset, float))
        out[name] = np.array([p[0], p[2], -p[1]])  # URDF (x fwd, y left, z up) -> OpenSim
    return out


def angle(u: np.ndarray, v: np.ndarray) -> float:
    cos = u @ v / np.linalg.norm(u) / np.linalg.norm(v)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pose2sim-python", type=Path, required=True,
                        help="a venv's python with pose2sim and opensim")  # fmt: skip
    args = parser.parse_args()
    if not args.pose2sim_python.is_file():
        parser.error(f"no interpreter at {args.pose2sim_python} (--pose2sim-python)")
    poses: dict[str, dict[str, float]] = {"zero": {}}
    for name, (_, _, base) in MOVED.items():
        poses[f"{name} base"] = base
        poses[f"{name} moved"] = base | {name: base.get(name, 0.0) + STEP}
    for name, (values, _) in COMBINED.items():
        poses[name] = values
    with tempfile.TemporaryDirectory() as tmp:
        asked, got = Path(tmp) / "poses.json", Path(tmp) / "markers.json"
        asked.write_text(json.dumps(poses))
        probe = Path(__file__).with_name("opensim_pose_probe.py")
        proc = subprocess.run([str(args.pose2sim_python), str(probe), str(asked), str(got)],
                              capture_output=True, text=True)  # fmt: skip
        if proc.returncode:
            sys.exit(f"the OpenSim probe failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        probed = json.loads(got.read_text())
    theirs = {k: {m: np.array(p) for m, p in v.items()} for k, v in probed.items()}
    body = Body.from_urdf(bundled_urdf("human"))
    ours = {k: kctrack_markers(body, v) for k, v in poses.items()}

    def segment(P: dict[str, np.ndarray], a: str, b: str) -> np.ndarray:
        return P[b] - P[a]

    print("# kctrack's bundled human against Pose2Sim's OpenSim model (Model_Pose2Sim_simple)")
    print(f"{'coordinate':18s} {'segment':18s} {'at zero':>8s} {'moved':>6s}")
    for name, (a, b, _) in MOVED.items():
        zero = angle(segment(ours["zero"], a, b), segment(theirs["zero"], a, b))
        du = segment(ours[f"{name} moved"], a, b) - segment(ours[f"{name} base"], a, b)
        dv = segment(theirs[f"{name} moved"], a, b) - segment(theirs[f"{name} base"], a, b)
        cos = float(du @ dv / np.linalg.norm(du) / np.linalg.norm(dv))
        print(f"{name:18s} {a + '-' + b:18s} {zero:7.1f}d {cos:+6.2f}")
    print(f"\n{'combined':10s} {'segment':18s} {'apart':>7s} {'at zero':>8s}")
    for name, (_, segments) in COMBINED.items():
        for a, b in segments:
            now = angle(segment(ours[name], a, b), segment(theirs[name], a, b))
            zero = angle(segment(ours["zero"], a, b), segment(theirs["zero"], a, b))
            print(f"{name:10s} {a + '-' + b:18s} {now:6.1f}d {zero:7.1f}d")


if __name__ == "__main__":
    main()
