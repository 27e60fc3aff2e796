"""The bundled human's zero pose against Pose2Sim's OpenSim model's, and rotations aligning them.

``angles.mot`` names kctrack's coordinates as OpenSim names its own, so 0 in
each should be the same posture. This measures, with every coordinate 0 in
both models, the angle between each segment of kctrack's landmarks and the
same segment of Pose2Sim's markers (``Model_Pose2Sim_simple.osim``, probed
by :mod:`opensim_pose_probe` in Pose2Sim's environment), in the pelvis
frame, and finds for each chain the rotation R0 of its child segment that
removes it (least squares on the segment directions, a small pull toward no
rotation for the twist no direction sees).

R0 goes into the URDF without changing any joint's axis in its parent: the
chain's last joint gets ``origin_R @ R0`` and the axis ``R0^T a``, so that
``origin Rot(a, q) R0 = (origin R0) Rot(R0^T a, q)``. Chains are aligned from
the pelvis out, each after its parents. The bundled URDF was written so
(``--write``); on it every aligned segment now reads about 0. The feet and
hands are left: no rotation aligns both of their lines (the two models
place the heel, toes and fingers differently), and BODY_25B sees no hand.

    python benchmarks/opensim_neutral.py --pose2sim-python P2S/bin/python [--write URDF]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from kctrack.body.body import Body
from kctrack.data import bundled_urdf
from kctrack.keypoints.landmarks import LANDMARKS

#: URDF axes (x forward, y left, z up) -> OpenSim's (x forward, y up, z right)
TO_OPENSIM = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
#: the chain's last joint -> segments (marker pairs) of its child, pelvis outwards
CHAINS = {
    "lumbar_rotation": [("MidHip", "Neck"), ("RShoulder", "LShoulder")],
    "neck_rotation": [("Neck", "Nose"), ("REye", "LEye")],
}
for _s, _S in (("r", "R"), ("l", "L")):
    CHAINS |= {
        f"hip_rotation_{_s}": [(f"{_S}Hip", f"{_S}Knee")],
        f"knee_angle_{_s}": [(f"{_S}Knee", f"{_S}Ankle")],
        f"arm_rot_{_s}": [(f"{_S}Shoulder", f"{_S}Elbow")],
    }
#: the sagittal mirror (URDF y -> -y)
MIRROR = np.diag([1.0, -1.0, 1.0])
#: weight of the pull toward no rotation [per rad, against angles in rad]
TWIST_PULL = 0.05


def opensim_zero(python: Path) -> dict[str, np.ndarray]:
    """Pose2Sim's model's markers with every coordinate 0, in its pelvis frame."""
    with tempfile.TemporaryDirectory() as tmp:
        asked, got = Path(tmp) / "poses.json", Path(tmp) / "markers.json"
        asked.write_text(json.dumps({"zero": {}}))
        probe = Path(__file__).with_name("opensim_pose_probe.py")
        proc = subprocess.run([str(python), str(probe), str(asked), str(got)],
                              capture_output=True, text=True)  # fmt: skip
        if proc.returncode:
            sys.exit(f"the OpenSim probe failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        markers = {m: np.array(p) for m, p in json.loads(got.read_text())["zero"].items()}
    markers["MidHip"] = (markers["RHip"] + markers["LHip"]) / 2
    return markers


def kctrack_zero(model: pin.Model) -> dict[str, np.ndarray]:
    """The bundled landmarks at the neutral configuration, in the pelvis frame (OpenSim's axes)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    out = {}
    for name, (frame, offset) in LANDMARKS["human"].items():
        p = data.oMf[model.getFrameId(frame)].act(np.asarray(offset, float))
        out[name] = TO_OPENSIM @ p
    out["MidHip"] = (out["RHip"] + out["LHip"]) / 2
    return out


def angle(u: np.ndarray, v: np.ndarray) -> float:
    """Angle between two directions [rad]."""
    cos = u @ v / np.linalg.norm(u) / np.linalg.norm(v)
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def align(model: pin.Model, theirs: dict[str, np.ndarray]) -> dict[str, tuple]:
    """Each chain's R0, fitted in order (``model``'s placements are left aligned).

    Returns joint -> (R0, angles before [rad], angles after [rad]); a left chain takes the
    right one's R0 mirrored.
    """
    out = {}
    for joint, pairs in CHAINS.items():
        if joint.endswith("_l"):  # the right side's, mirrored: the body stays a mirror image
            R0, before, after = out[joint[:-2] + "_r"]
            jid = model.getJointId(joint)
            base = model.jointPlacements[jid]
            R0 = MIRROR @ R0 @ MIRROR
            model.jointPlacements[jid] = pin.SE3(base.rotation @ R0, base.translation)
            out[joint] = (R0, before, after)
            continue
        jid = model.getJointId(joint)
        base = model.jointPlacements[jid].copy()
        # a chain on the midline turns about the lateral axis only, or the body loses its mirror
        axes = np.eye(3) if joint[-2:] == "_r" else np.eye(3)[:, 1:2]

        def residual(
            x: np.ndarray, jid: int = jid, base: pin.SE3 = base, pairs: list = pairs, axes=axes
        ) -> np.ndarray:
            w = axes @ x
            model.jointPlacements[jid] = pin.SE3(base.rotation @ pin.exp3(w), base.translation)
            ours = kctrack_zero(model)
            gaps = [angle(ours[b] - ours[a], theirs[b] - theirs[a]) for a, b in pairs]
            return np.r_[gaps, TWIST_PULL * w]

        before = residual(np.zeros(axes.shape[1]))[: len(pairs)]
        fit = least_squares(residual, np.zeros(axes.shape[1]))
        after = residual(fit.x)[: len(pairs)]  # leaves the fitted placement in the model
        out[joint] = (pin.exp3(axes @ fit.x), before, after)
    return out


def write_urdf(source: Path, rotations: dict[str, tuple], path: Path) -> None:
    """``source`` with each chain's last joint carrying its R0 (axes unchanged in their parents)."""
    text = source.read_text()

    def numbers(values: np.ndarray) -> str:
        return " ".join("0" if abs(v) < 1e-9 else f"{v:.6g}" for v in values)

    for joint, (R0, _, _) in rotations.items():
        block = re.search(rf'<joint name="{joint}" type="revolute">.*?</joint>', text, re.S)[0]
        rpy = np.array(re.search(r'rpy="([^"]+)"', block)[1].split(), float)
        axis = np.array(re.search(r'<axis xyz="([^"]+)"', block)[1].split(), float)
        origin = pin.rpy.rpyToMatrix(*rpy) @ R0
        new = re.sub(r'rpy="[^"]+"', f'rpy="{numbers(pin.rpy.matrixToRpy(origin))}"', block)
        new = re.sub(r'<axis xyz="[^"]+"', f'<axis xyz="{numbers(R0.T @ axis)}"', new)
        text = text.replace(block, new)
    path.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pose2sim-python", type=Path, required=True,
                        help="a venv's python with pose2sim and opensim")  # fmt: skip
    parser.add_argument("--write", type=Path, help="write the aligned URDF here")
    args = parser.parse_args()
    if not args.pose2sim_python.is_file():
        parser.error(f"no interpreter at {args.pose2sim_python} (--pose2sim-python)")
    theirs = opensim_zero(args.pose2sim_python)
    source = Path(bundled_urdf("human"))
    rotations = align(Body.from_urdf(source).model, theirs)
    print("# the bundled human's zero pose against Pose2Sim's model's (Model_Pose2Sim_simple)")
    print(f"{'chain':16s} {'segments':34s} {'apart [deg]':>12s} {'R0 [deg]':>9s}")
    for joint, (R0, before, after) in rotations.items():
        segments = ", ".join(f"{a}-{b}" for a, b in CHAINS[joint])
        gaps = " ".join(f"{np.degrees(g):4.1f}" for g in before)
        left = " ".join(f"{np.degrees(g):3.1f}" for g in after)
        turn = np.degrees(np.linalg.norm(pin.log3(R0)))
        print(f"{joint:16s} {segments:34s} {gaps:>12s} {turn:8.1f}  (after: {left})")
    if args.write:
        write_urdf(source, rotations, args.write)
        print(f"wrote {args.write}")


if __name__ == "__main__":
    main()
