"""``kctrack run`` on the shared real balancing trial beside Pose2Sim's method, same cameras.

There is no ground truth for a real person. What can be measured, side by
side with the time each took:

* **reprojection** per camera: the median distance [px] from each camera's
  detections (the chosen person, confidence > 0.3) to the estimate's
  keypoints projected through the calibration; kctrack's ``keypoints.trc``
  against Pose2Sim's filtered TRC (shipped with the trial);
* **one camera left out**: the trial tracked with the other three cameras,
  and the same median from the left-out camera's detections; against
  Pose2Sim's method from the same three cameras, written here: person
  association by the smallest reprojection, confidence-weighted DLT per
  keypoint, cameras excluded one by one while the reprojection exceeds
  15 px (2 cameras at least), cubic interpolation of gaps under 10 images,
  4th-order Butterworth at 6 Hz (Pose2Sim's Config.toml defaults);
* the mean distance [mm] of 12 joint centres to Pose2Sim's filtered TRC, per
  joint and per third of the trial, and the jitter (mean norm of the second
  difference, mm/image^2).

* with ``--pose2sim-python``, the joint angles against Pose2Sim's OpenSim IK
  on the same trial (:mod:`opensim_angles`), and the share of images each
  coordinate sits on a joint limit.

    python benchmarks/real_trial.py [--trial DIR] [--no-left-out] [--keep DIR]
        [--pose2sim-python P2S/bin/python]
"""

from __future__ import annotations

import argparse
import itertools
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
import tomli_w
from fusion import cpu_name  # benchmarks/, the script's folder
from opensim_angles import (
    ball_joints,
    compared,
    print_angles,
    print_ball_joints,
    read_mot,
    run_pose2sim,
)
from scipy import interpolate, signal

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.io.calibration import read_calibration
from kctrack.io.openpose import KeypointFolders
from kctrack.io.pose_table import read_pose_csv
from kctrack.keypoints.skeletons import SKELETONS

TRIAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "pose2sim_balancing_trial"
JOINTS = ["RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle",
          "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist"]  # fmt: skip
NAMES = SKELETONS["BODY_25B"]  # detector index -> name
CONFIDENCE = 0.3


def read_trc(path: Path) -> tuple[list[str], np.ndarray]:
    """Marker names and points ``(F, M, 3)`` in the calibration world [m] (TRC is Y-up)."""
    lines = path.read_text().splitlines()
    names = [n for n in lines[3].split("\t")[2:] if n]
    rows = [np.array(line.split("\t")[2 : 2 + 3 * len(names)], float) for line in lines[5:] if line]
    trc = np.array(rows).reshape(len(rows), len(names), 3)
    return names, trc[..., [2, 0, 1]]  # world = (Z, X, Y) of the TRC


def project(rig: Rig, cam: int, points: np.ndarray) -> np.ndarray:
    """Pixels ``(..., 2)`` of world points ``(..., 3)`` in camera ``cam`` (NaN where invalid)."""
    flat = points.reshape(-1, 3)
    out = np.full((len(flat), 2), np.nan)
    ok = np.isfinite(flat).all(axis=1)
    ok[ok] &= rig.cameras[cam].in_front(flat[ok])
    if ok.any():
        out[ok] = rig.cameras[cam].project(flat[ok])
    return out.reshape(*points.shape[:-1], 2)


def reprojection(rig: Rig, folders: KeypointFolders, names: list[str], points: np.ndarray,
                 cam: int) -> float:  # fmt: skip
    """Median px from camera ``cam``'s detections to ``points`` ``(F, M, 3)`` named ``names``.

    In each image the person nearest the projection is compared (a bystander
    is not), at its keypoints with confidence > 0.3.
    """
    index = {n: i for i, n in NAMES.items()}
    cols = [index[n] for n in names]
    errors = []
    for f in range(len(points)):
        people = folders.detections(f)[cam]
        if not people.size:
            continue
        pred = project(rig, cam, points[f])
        d = np.linalg.norm(people[:, cols, :2] - pred[None], axis=2)
        ok = (people[:, cols, 2] > CONFIDENCE) & np.isfinite(d)
        score = [np.median(d[p][ok[p]]) if ok[p].any() else np.inf for p in range(len(people))]
        p = int(np.argmin(score))
        errors += list(d[p][ok[p]])
    return float(np.median(errors))


def _dlt(rig: Rig, cams: list[int], xy: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted DLT of one point from undistorted normalised ``xy`` (C, 2), weights (C,)."""
    rows = []
    for c, (x, y), wc in zip(cams, xy, w, strict=True):
        P = np.hstack([rig.cameras[c].R, rig.cameras[c].tvec[:, None]])
        rows += [wc * (x * P[2] - P[0]), wc * (y * P[2] - P[1])]
    X = np.linalg.svd(np.array(rows))[2][-1]
    return X[:3] / X[3]


def pose2sim_method(rig: Rig, folders: KeypointFolders, cams: list[int], frames: int,
                    fps: float) -> np.ndarray:  # fmt: skip
    """Pose2Sim's triangulation and filtering from cameras ``cams``: ``(F, 25, 3)`` [m]."""
    K = len(NAMES)
    out = np.full((frames, K, 3), np.nan)
    for f in range(frames):
        dets = folders.detections(f)
        choices = [range(len(dets[c])) if dets[c].size else [None] for c in cams]
        best, best_err = None, np.inf
        for combo in itertools.product(*choices):  # association: the smallest reprojection
            views = {c: dets[c][p] for c, p in zip(cams, combo, strict=True) if p is not None}
            if len(views) < 2:
                continue
            pts = _triangulate_all(rig, views)
            err = _mean_error(rig, views, pts)
            if err < best_err:
                best, best_err = pts, err
        if best is not None:
            out[f] = best
    for k in range(K):  # cubic interpolation of gaps under 10 images, then Butterworth
        for a in range(3):
            out[:, k, a] = _interpolate_and_filter(out[:, k, a], fps)
    return out


def _triangulate_all(rig: Rig, views: dict[int, np.ndarray]) -> np.ndarray:
    """Each keypoint by DLT, cameras excluded while the mean reprojection exceeds 15 px."""
    K = len(next(iter(views.values())))
    pts = np.full((K, 3), np.nan)
    norm = {c: rig.cameras[c].undistort(v[:, :2]) for c, v in views.items()}
    for k in range(K):
        seen = [c for c, v in views.items() if v[k, 2] > CONFIDENCE]
        for drop in range(0, len(seen) - 1):
            trials = []
            for keep in itertools.combinations(seen, len(seen) - drop):
                X = _dlt(rig, list(keep), np.array([norm[c][k] for c in keep]),
                         np.array([views[c][k, 2] for c in keep]))  # fmt: skip
                e = np.mean([np.linalg.norm(project(rig, c, X) - views[c][k, :2]) for c in keep])
                trials.append((e, X))
            e, X = min(trials, key=lambda t: t[0])
            if e < 15.0:
                pts[k] = X
                break
    return pts


def _mean_error(rig: Rig, views: dict[int, np.ndarray], pts: np.ndarray) -> float:
    errs = []
    for c, v in views.items():
        ok = (v[:, 2] > CONFIDENCE) & np.isfinite(pts[:, 0])
        if ok.any():
            errs += list(np.linalg.norm(project(rig, c, pts[ok]) - v[ok, :2], axis=1))
    return float(np.mean(errs)) - 0.5 * len(errs) if errs else np.inf  # more points: preferred


def _interpolate_and_filter(x: np.ndarray, fps: float) -> np.ndarray:
    ok = np.isfinite(x)
    if ok.sum() < 4:
        return x
    t = np.arange(len(x))
    y = x.copy()
    gaps = np.flatnonzero(~ok)
    filled = interpolate.CubicSpline(t[ok], x[ok])(t)
    runs = np.split(gaps, np.flatnonzero(np.diff(gaps) > 1) + 1) if len(gaps) else []
    for run in runs:
        if len(run) < 10 and run[0] > 0 and run[-1] < len(x) - 1:
            y[run] = filled[run]
    b, a = signal.butter(2, 6.0 / (fps / 2))  # order 4 after filtfilt, as Pose2Sim
    ok = np.isfinite(y)
    if ok.sum() > 15:
        y[ok] = signal.filtfilt(b, a, y[ok])
    return y


def three_camera_trial(trial: Path, rig_path: Path, drop: str, out: Path) -> Path:
    """A copy of ``trial`` (links) without camera ``drop``: calibration, pose, videos."""
    doc = tomllib.loads(rig_path.read_text())
    doc = {k: v for k, v in doc.items() if not (isinstance(v, dict) and v.get("name") == drop)}
    (out / "calibration").mkdir(parents=True)
    (out / "calibration" / rig_path.name).write_text(tomli_w.dumps(doc))
    shutil.copy(trial / "Config.toml", out / "Config.toml")
    digits = "".join(ch for ch in drop if ch.isdigit())
    for sub in ("pose", "videos"):
        (out / sub).mkdir()
        for p in sorted((trial / sub).iterdir()):
            if "".join(ch for ch in p.name.split(".")[0] if ch.isdigit()) != digits:
                (out / sub / p.name).symlink_to(p.resolve())
    return out


def run_kctrack(
    trial: Path, out: Path, extra: list[str], reuse: bool = False
) -> tuple[float, float]:
    """``kctrack run`` as a process: wall seconds and the child's peak memory [GB]."""
    if reuse and (out / "keypoints.trc").exists():
        return float("nan"), float("nan")
    t0 = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    proc = subprocess.run([sys.executable, "-m", "kctrack", "run", str(trial), "--out", str(out),
                           "--quiet", *extra], capture_output=True, text=True)  # fmt: skip
    if proc.returncode != 0:
        sys.exit(f"kctrack run failed ({proc.returncode}):\n{proc.stderr}")
    peak = max(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, before) / 1e6
    return time.perf_counter() - t0, peak


def joints_of(names: list[str], points: np.ndarray) -> np.ndarray:
    return points[:, [names.index(j) for j in JOINTS]]


def unseen_coordinates(run: Path) -> set[str]:
    """The run's coordinates that move none of its keypoints by 1 cm in 0.2 rad (a random pose).

    A lever under 5 cm: a keypoint moved that little is within a detector's
    error (the forearm's twist moves the wrist, fitted a few millimetres off
    the forearm's axis, by 1-2 mm).
    """
    from kctrack.io.keypoint_map_toml import read_keypoint_map

    body = Body.from_urdf(run / "subject.urdf")
    kp = read_keypoint_map(run / "keypoint_map.toml").on_body(body)
    q = body.random_configuration(np.random.default_rng(0))
    before = kp.world_points(body, q)
    out = set()
    for c in body.coordinates:
        moved = q.copy()
        moved[c.idx_q] += 0.2
        if np.linalg.norm(kp.world_points(body, moved) - before, axis=1).max() < 0.01:
            out.add(c.name)
    return out


def at_limits(run: Path) -> None:
    """The coordinates on a joint limit (within 1 deg) in more than 2 % of the images."""
    body = Body.from_urdf(run / "subject.urdf")
    table = read_pose_csv(run / "poses.csv", body)
    near = np.radians(1.0)  # [rad or m]
    shown = []
    for k, c in enumerate(body.coordinates):  # Body.limited_range: None for unbounded joints
        limits = body.limited_range(c)
        if limits is not None:
            values = table.joints[:, k]
            share = np.mean((values < limits[0] + near) | (values > limits[1] - near))
            if share > 0.02:
                shown.append(f"{c.name} {100 * share:.0f} %")
    print("on a joint limit in > 2 % of images: " + (", ".join(shown) or "none"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trial", type=Path, default=TRIAL)
    parser.add_argument("--no-left-out", action="store_true", help="only the 4-camera run")
    parser.add_argument("--keep", type=Path, help="keep the runs' outputs in this folder")
    parser.add_argument("--extra", default="", help="more options for kctrack run")
    parser.add_argument("--reuse", action="store_true", help="reuse the runs found in --keep")
    parser.add_argument(
        "--pose2sim-python", type=Path, help="a venv's python with pose2sim and opensim"
    )
    args = parser.parse_args()
    trial = args.trial
    calib = next((trial / "calibration").glob("*.toml"), None)
    if calib is None:
        parser.error(f"no trial at {trial} (the shared balancing trial, or --trial)")
    if args.pose2sim_python and not args.pose2sim_python.is_file():
        parser.error(f"no interpreter at {args.pose2sim_python} (--pose2sim-python)")
    rig = read_calibration(calib)
    folders = KeypointFolders.open(trial / "pose", rig)
    fps = 60.0
    work = args.keep or Path(tempfile.mkdtemp(prefix="kctrack-real-"))
    extra = args.extra.split()
    print(f"# {trial.name}, {len(rig)} cameras; CPU: {cpu_name()}, {os.cpu_count()} cores")

    wall, peak = run_kctrack(trial, work / "all", extra, args.reuse)
    kc_names, kc = read_trc(work / "all" / "keypoints.trc")
    ref_path = next((trial / "pose-3d").glob("*_filt_butterworth.trc"))
    ref_names, ref = read_trc(ref_path)
    F = min(len(kc), len(ref))
    shared = [n for n in ref_names if n in kc_names]
    kc_s = kc[:F, [kc_names.index(n) for n in shared]]
    ref_s = ref[:F, [ref_names.index(n) for n in shared]]
    t0 = time.perf_counter()
    dlt_all = pose2sim_method(rig, folders, list(range(len(rig))), F, fps)
    dlt_time = time.perf_counter() - t0
    dlt_s = dlt_all[:, [[i for i, n in NAMES.items() if n == s][0] for s in shared]]
    print(f"kctrack run: {wall:.1f} s wall, {peak:.2f} GB peak; "
          f"Pose2Sim's method (written here): {dlt_time:.1f} s")  # fmt: skip
    print("\nreprojection, median px to the detections (confidence > 0.3)")
    print(f"{'camera':10s} {'kctrack':>8s} {'P2S TRC':>8s} {'ratio':>6s} {'DLT here':>9s}")
    for c, cam in enumerate(rig):
        a = reprojection(rig, folders, shared, kc_s, c)
        b = reprojection(rig, folders, shared, ref_s, c)
        d = reprojection(rig, folders, shared, dlt_s, c)
        print(f"{cam.name:10s} {a:8.1f} {b:8.1f} {a / b:6.2f} {d:9.1f}")

    kj, rj = joints_of(kc_names, kc[:F]), joints_of(ref_names, ref[:F])
    dist = np.linalg.norm(kj - rj, axis=2) * 1000
    thirds = np.array_split(np.arange(F), 3)
    print("\ndistance to Pose2Sim's filtered TRC [mm], 12 joint centres")
    print(f"{'joint':10s} {'all':>6s} {'1/3':>6s} {'2/3':>6s} {'3/3':>6s}")
    for j, name in enumerate(JOINTS):
        print(f"{name:10s} {dist[:, j].mean():6.1f} "
              + " ".join(f"{dist[t, j].mean():6.1f}" for t in thirds))  # fmt: skip
    print(f"{'mean':10s} {dist.mean():6.1f} " + " ".join(f"{dist[t].mean():6.1f}" for t in thirds))

    def jitter(p: np.ndarray) -> float:
        return float(np.nanmean(np.linalg.norm(np.diff(p, 2, axis=0), axis=2)) * 1000)

    print(f"\njitter, mm/image^2: kctrack {jitter(kj):.2f}, Pose2Sim filtered {jitter(rj):.2f}")
    at_limits(work / "all")
    if args.pose2sim_python:
        mot, seconds = run_pose2sim(args.pose2sim_python, trial, work, "BODY_25B", fps)
        ours = read_mot(work / "all" / "angles.mot")
        print_angles(compared(ours, read_mot(mot), fps), seconds, unseen_coordinates(work / "all"))
        print_ball_joints(ball_joints(ours, read_mot(mot), fps))
    if args.no_left_out:
        return
    print("\none camera left out: median px from its detections, tracked with the other three")
    print(f"{'left out':10s} {'kctrack':>8s} {'DLT+filt':>9s} {'ratio':>6s} {'kctrack s':>10s}")
    ours, theirs = [], []
    for c, cam in enumerate(rig):
        three = work / f"trial-no-{cam.name}"
        if not three.exists():
            three_camera_trial(trial, calib, cam.name, three)
        wall, _ = run_kctrack(three, work / f"no-{cam.name}", extra, args.reuse)
        names3, kc3 = read_trc(work / f"no-{cam.name}" / "keypoints.trc")
        sub = kc3[:F, [names3.index(n) for n in shared]]
        others = [k for k in range(len(rig)) if k != c]
        d3 = pose2sim_method(rig, folders, others, F, fps)
        d3 = d3[:, [[i for i, n in NAMES.items() if n == s][0] for s in shared]]
        a, b = reprojection(rig, folders, shared, sub, c), reprojection(rig, folders, shared, d3, c)
        ours.append(a)
        theirs.append(b)
        print(f"{cam.name:10s} {a:8.1f} {b:9.1f} {a / b:6.2f} {wall:10.1f}")
    print(f"{'mean':10s} {np.mean(ours):8.1f} {np.mean(theirs):9.1f} "
          f"{np.mean(ours) / np.mean(theirs):6.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
