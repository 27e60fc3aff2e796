"""kctrack's ``angles.mot`` against Pose2Sim's OpenSim IK on the same trial (for real_trial.py).

Pose2Sim and OpenSim live in their own environment (``python3 -m venv P2S &&
P2S/bin/pip install pose2sim opensim``); its interpreter is given with
``--pose2sim-python P2S/bin/python``. Pose2Sim then runs on a copy of the
trial: its demo's ``Config.toml`` (``Demo_SinglePerson``) with this trial's
skeleton and frame rate, all frames, no marker augmentation, no figures;
then person association, triangulation, filtering and kinematics (OpenSim
scaling and IK). Same-named coordinates are compared over the images both
have; kctrack's ``lumbar_*`` against the sum of the OpenSim model's spine
joints (``L5_S1`` .. ``L1_T12``), which its one lumbar joint stands for.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

STAGES = "personAssociation triangulation filtering kinematics".split()
SPINE = {
    "lumbar_extension": "Flex_Ext",
    "lumbar_bending": "Lat_Bending",
    "lumbar_rotation": "axial_rotation",
}


def read_mot(path: Path) -> tuple[list[str], np.ndarray]:
    """Column names and values of an OpenSim storage file."""
    lines = path.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    names = lines[end + 1].split()
    rows = [np.array(line.split(), float) for line in lines[end + 2 :] if line.strip()]
    return names, np.array(rows)


def run_pose2sim(
    python: Path, trial: Path, work: Path, skeleton: str, fps: float
) -> tuple[Path, float]:
    """Pose2Sim's four stages on a copy of ``trial``: its IK ``.mot`` and the seconds taken."""
    find = "import Pose2Sim, os; print(os.path.dirname(Pose2Sim.__file__))"
    where = subprocess.run([str(python), "-c", find], capture_output=True, text=True, check=True)
    demo = Path(where.stdout.strip()) / "Demo_SinglePerson" / "Config.toml"
    project = work / "pose2sim"
    if project.exists():
        shutil.rmtree(project)
    project.mkdir(parents=True)
    shutil.copytree(trial / "calibration", project / "calibration")
    (project / "pose").symlink_to((trial / "pose").resolve())
    text = demo.read_text()
    text = re.sub(r"^pose_model = '[^']*'", f"pose_model = '{skeleton}'", text, count=1, flags=re.M)
    text = re.sub(r"^frame_rate = \S+", f"frame_rate = {fps:g}", text, count=1, flags=re.M)
    text = re.sub(r"^frame_range = \S+", "frame_range = 'all'", text, count=1, flags=re.M)
    text = re.sub(r"^use_augmentation = true", "use_augmentation = false", text, flags=re.M)
    text = re.sub(r"^(\s*)(display_\w+|show_\w+) = true", r"\1\2 = false", text, flags=re.M)
    text = re.sub(r"^(\s*)save_video = .*$", r"\1save_video = 'none'", text, flags=re.M)
    (project / "Config.toml").write_text(text)
    calls = "; ".join(f"Pose2Sim.{s}()" for s in STAGES)
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", MPLBACKEND="Agg")
    t0 = time.perf_counter()
    proc = subprocess.run([str(python), "-c", f"from Pose2Sim import Pose2Sim; {calls}"],
                          cwd=project, env=env, capture_output=True, text=True)  # fmt: skip
    seconds = time.perf_counter() - t0
    mot = next((project / "kinematics").glob("*.mot"), None) if proc.returncode == 0 else None
    if mot is None:
        raise RuntimeError(f"Pose2Sim failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return mot, seconds


def _aligned(ours: tuple[list[str], np.ndarray], theirs: tuple[list[str], np.ndarray],
             fps: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Both tables' rows of the images both hold."""
    (names_a, a), (names_b, b) = ours, theirs
    frames_a = np.rint(a[:, names_a.index("time")] * fps).astype(int)
    frames_b = np.rint(b[:, names_b.index("time")] * fps).astype(int)
    common = np.intersect1d(frames_a, frames_b)
    return a[np.searchsorted(frames_a, common)], b[np.searchsorted(frames_b, common)]


def _theirs_of(names_b: list[str], b: np.ndarray, name: str) -> np.ndarray | None:
    """Pose2Sim's column of ``name`` [deg], its spine's summed for kctrack's lumbar joint."""
    if name == "time" or name.endswith(("_tx", "_ty", "_tz")):
        return None
    if name in names_b:
        return b[:, names_b.index(name)]
    if name in SPINE:
        cols = [k for k, n in enumerate(names_b) if n.endswith(SPINE[name]) and n[0] == "L"]
        return b[:, cols].sum(axis=1) if cols else None
    return None


def compared(ours: tuple[list[str], np.ndarray], theirs: tuple[list[str], np.ndarray],
             fps: float) -> dict[str, np.ndarray]:  # fmt: skip
    """kctrack - Pose2Sim [deg] per matched coordinate, over the images both hold."""
    a, b = _aligned(ours, theirs, fps)
    out = {}
    for k, name in enumerate(ours[0]):
        other = _theirs_of(theirs[0], b, name)
        if other is not None:
            out[name] = a[:, k] - other
    return out


#: three-axis joints of the bundled human, compared as one rotation
BALL_JOINTS = {
    "hip_r": ("hip_flexion_r", "hip_adduction_r", "hip_rotation_r"),
    "hip_l": ("hip_flexion_l", "hip_adduction_l", "hip_rotation_l"),
    "shoulder_r": ("arm_flex_r", "arm_add_r", "arm_rot_r"),
    "shoulder_l": ("arm_flex_l", "arm_add_l", "arm_rot_l"),
    "lumbar": ("lumbar_extension", "lumbar_bending", "lumbar_rotation"),
    "neck": ("neck_flexion", "neck_bending", "neck_rotation"),
}


def ball_joints(ours: tuple[list[str], np.ndarray], theirs: tuple[list[str], np.ndarray],
                fps: float) -> dict[str, np.ndarray]:  # fmt: skip
    """Per three-axis joint, the angle [deg] between its rotations from both tools' values.

    Both sets of angles (``angles.mot``'s, so OpenSim's meaning) are put
    through the bundled human's joints (``benchmarks/opensim_conventions.py``:
    the two models' coordinates agree there), so what is compared is the
    joint's whole rotation: Euler components trade near a gimbal (an arm
    raised 60 deg to the side flexes and twists about nearly one axis), the
    rotation does not.
    """
    import pinocchio as pin
    from opensim_conventions import mot_configuration  # benchmarks/, this script's folder

    from kctrack.body.body import Body
    from kctrack.data import bundled_urdf

    body = Body.from_urdf(bundled_urdf("human"))
    model, data = body.model, body.model.createData()
    a, b = _aligned(ours, theirs, fps)
    out = {}
    for joint, names in BALL_JOINTS.items():
        cols_b = [_theirs_of(theirs[0], b, n) for n in names]
        if any(n not in ours[0] for n in names) or any(c is None for c in cols_b):
            continue
        first = model.getJointId(names[0])
        last = model.getJointId(names[-1])
        rows = []
        for values in (a[:, [ours[0].index(n) for n in names]], np.column_stack(cols_b)):
            R = []
            for row in values:
                q = mot_configuration(body, dict(zip(names, np.radians(row), strict=True)))
                pin.forwardKinematics(model, data, q)
                parent = data.oMi[model.parents[first]].rotation
                R.append(parent.T @ data.oMi[last].rotation)
            rows.append(R)
        out[joint] = np.array([np.degrees(np.linalg.norm(pin.log3(Ra.T @ Rb)))
                               for Ra, Rb in zip(*rows, strict=True)])  # fmt: skip
    return out


def print_ball_joints(apart: dict[str, np.ndarray]) -> None:
    """The three-axis joints' rotations apart: RMS, mean, per third."""
    print("\nthree-axis joints as one rotation, kctrack's against Pose2Sim's [deg]")
    print(f"{'joint':20s} {'RMS':>6s} {'mean':>7s} {'RMS 1/3':>8s} {'2/3':>6s} {'3/3':>6s}")
    for name, d in apart.items():
        thirds = " ".join(f"{np.sqrt(np.mean(t**2)):6.1f}" for t in np.array_split(d, 3))
        print(f"{name:20s} {np.sqrt(np.mean(d**2)):6.1f} {d.mean():7.1f} {thirds}")


def print_angles(
    difference: dict[str, np.ndarray], seconds: float, unseen: set[str] = frozenset()
) -> None:
    """RMS and mean offset per coordinate, per third of the trial; the median RMS.

    ``unseen``: coordinates that move no keypoint of the skeleton (a forearm's
    twist without hand keypoints), where both tools give their priors; marked,
    and left out of a second median.
    """
    print(f"\njoint angles against Pose2Sim's OpenSim IK ({seconds:.1f} s for its four stages), "
          "kctrack - Pose2Sim [deg]")  # fmt: skip
    print(f"{'coordinate':20s} {'RMS':>6s} {'offset':>7s} {'RMS 1/3':>8s} {'2/3':>6s} {'3/3':>6s}")
    rms_all, rms_seen = [], []
    for name, d in difference.items():
        thirds = np.array_split(d, 3)
        rms = float(np.sqrt(np.mean(d**2)))
        rms_all.append(rms)
        if name not in unseen:
            rms_seen.append(rms)
        print(f"{name:20s} {rms:6.1f} {d.mean():7.1f} "
              + " ".join(f"{np.sqrt(np.mean(t**2)):6.1f}" for t in thirds)
              + ("   no keypoint sees it" if name in unseen else ""))  # fmt: skip
    print(f"median RMS over {len(rms_all)} coordinates: {np.median(rms_all):.1f}")
    if unseen & set(difference):
        print(f"median RMS over the {len(rms_seen)} the keypoints see: {np.median(rms_seen):.1f}")
