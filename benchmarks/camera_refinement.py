"""Cameras refined from the person on the shared balancing trial (``kctrack run --refine-cameras``).

Prints, side by side:

1. **The unperturbed trial**: each camera's change and its median keypoint
   reprojection before and after (``cameras.csv`` of ``kctrack run
   --refine-cameras``), and the run's time beside a plain run's.
2. **cam_04 turned by 1 deg** in a copy of the calibration: how far the
   refinement puts cam_04 from its given rotation and from the unperturbed
   refinement's.
3. **Held out, model-free**: the cameras refined on images 0-49 only (the
   subject of run 1), then each camera left out in turn on images 50-99 and
   predicted by Pose2Sim's method from the other three (confidence-weighted
   DLT, camera exclusion above 15 px, Butterworth), with the given and with
   the refined calibration. A calibration that is really better predicts a
   camera it was not fitted on better, whatever model refined it.
4. **Both on the refined cameras**: run 1's keypoints and Pose2Sim's method
   re-run with its ``calibration.toml``, against each camera's detections.

Usage: ``python benchmarks/camera_refinement.py [--trial DIR] [--work DIR]``.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from real_trial import CONFIDENCE, NAMES, TRIAL, pose2sim_method, project, read_trc, reprojection  # noqa: E402

from kctrack import Body, read_calibration  # noqa: E402
from kctrack.camera.rig import Rig  # noqa: E402
from kctrack.fitting.cameras import camera_change, refine_cameras  # noqa: E402
from kctrack.fitting.start_pose import fit_start_pose  # noqa: E402
from kctrack.io.calibration import write_calibration  # noqa: E402
from kctrack.io.keypoint_map_toml import read_keypoint_map  # noqa: E402
from kctrack.io.openpose import KeypointFolders  # noqa: E402


def run(trial: Path, out: Path, *extra: str) -> float:
    """``kctrack run`` without overlays; its wall time [s]."""
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "kctrack", "run", str(trial), "--no-overlays", "--quiet"]
    subprocess.run([*cmd, *extra, "--out", str(out)], check=True, capture_output=True)
    return time.perf_counter() - t0


def changes(out: Path) -> list[dict[str, str]]:
    with (out / "cameras.csv").open() as handle:
        return list(csv.DictReader(handle))


def left_out(rig: Rig, folders: KeypointFolders, cam: int, frames: range) -> float:
    """Median px from camera ``cam``'s detections to Pose2Sim's method from the other three."""
    others = [c for c in range(len(rig)) if c != cam]
    points = pose2sim_method(rig, folders, others, frames.stop, 60.0)
    errors: list[float] = []
    for f in frames:
        people = folders.detections(f)[cam]
        if not people.size:
            continue
        d = np.linalg.norm(people[:, :, :2] - project(rig, cam, points[f])[None], axis=2)
        ok = (people[:, :, 2] > CONFIDENCE) & np.isfinite(d)
        scores = [np.median(d[p][ok[p]]) if ok[p].any() else np.inf for p in range(len(people))]
        p = int(np.argmin(scores))
        errors += list(d[p][ok[p]])
    return float(np.median(errors))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trial", type=Path, default=TRIAL)
    parser.add_argument("--work", type=Path, default=None, help="folder for the runs (kept)")
    args = parser.parse_args()
    if not args.trial.is_dir():
        parser.error(f"no trial at {args.trial} (the shared balancing trial, or --trial)")
    work = args.work or Path(tempfile.mkdtemp(prefix="kctrack-cameras-"))
    calibration = next((args.trial / "calibration").glob("*.toml"))
    given = read_calibration(calibration)

    plain = run(args.trial, work / "plain")
    refined_time = run(args.trial, work / "refined", "--refine-cameras")
    print(f"1. unperturbed: run {plain:.1f} s, with --refine-cameras {refined_time:.1f} s "
          f"({refined_time / plain:.2f}x)")  # fmt: skip
    for row in changes(work / "refined"):
        print(f"   {row['camera']}: {float(row['rotation_deg']):.3f} deg, "
              f"{float(row['translation_mm']):.1f} mm; median reprojection "
              f"{row['reprojection_before_px']} -> {row['reprojection_after_px']} px")  # fmt: skip

    turned = work / "turned_trial"  # the trial with cam_04 turned by 1 deg in its calibration
    shutil.copytree(args.trial, turned, ignore=shutil.ignore_patterns("calibration"))
    cams = list(given)
    cams[3] = cams[3].moved(np.r_[0.0, np.radians(1.0), 0.0, 0.0, 0.0, 0.0])
    write_calibration(turned / "calibration" / calibration.name, Rig(cams))
    run(turned, work / "turned", "--refine-cameras")
    unperturbed = read_calibration(work / "refined" / "calibration.toml")
    back = read_calibration(work / "turned" / "calibration.toml")

    def angle(a, b) -> float:
        return camera_change(a, b)[0]

    pairs = zip(unperturbed.cameras[:3], back.cameras[:3], strict=True)
    print("2. cam_04 turned by 1 deg: refined cam_04 is "
          f"{angle(given.cameras[3], back.cameras[3]):.3f} deg from its given rotation and "
          f"{angle(unperturbed.cameras[3], back.cameras[3]):.3f} deg from the unperturbed "
          "refinement's; the other cameras from the unperturbed refinement's: "
          + ", ".join(f"{angle(a, b):.3f}" for a, b in pairs) + " deg")  # fmt: skip

    body = Body.from_urdf(work / "refined" / "subject.urdf")
    kp = read_keypoint_map(work / "refined" / "keypoint_map.toml").on_body(body)
    folders = KeypointFolders.open(args.trial / "pose", given)
    images = list(range(0, 50, 2))
    t0 = time.perf_counter()
    starts = [fit_start_pose(body, given, kp, folders.detections(f), starts=2).q for f in images]
    empty = np.zeros((0, len(kp), 3))
    mapped = [[kp.select(p) if p.size else empty for p in folders.detections(f)] for f in images]
    half = refine_cameras(body, given, kp, mapped, starts)
    moved = zip(given.names, half.rotation_deg, half.translation_mm, strict=True)
    print(f"3. refined on images 0-49 ({len(images)} images, {time.perf_counter() - t0:.1f} s): "
          + ", ".join(f"{n} {a:.2f} deg {t:.0f} mm" for n, a, t in moved))  # fmt: skip
    held = range(50, 100)
    for name, rig in (("given", given), ("refined on 0-49", half.rig)):
        values = [left_out(rig, folders, c, held) for c in range(len(rig))]
        print(f"   {name:>16}: each camera left out on images 50-99, Pose2Sim's method from "
              "the other three: " + " / ".join(f"{v:.1f}" for v in values)
              + f" px (mean {np.mean(values):.1f})")  # fmt: skip
    names, points = read_trc(work / "refined" / "keypoints.trc")
    refined_rig = read_calibration(work / "refined" / "calibration.toml")
    folders = KeypointFolders.open(args.trial / "pose", refined_rig)
    free = pose2sim_method(refined_rig, folders, list(range(len(given))), len(points), 60.0)
    free_names = [NAMES[k] for k in range(free.shape[1])]
    ours = [reprojection(refined_rig, folders, names, points, c) for c in range(len(given))]
    theirs = [reprojection(refined_rig, folders, free_names, free, c) for c in range(len(given))]
    print("4. both on the refined cameras, median px to each camera's detections: kctrack "
          + " / ".join(f"{v:.1f}" for v in ours) + "; Pose2Sim's method "
          + " / ".join(f"{v:.1f}" for v in theirs) + " (ratio "
          + " / ".join(f"{a / b:.2f}" for a, b in zip(ours, theirs, strict=True))
          + ")")  # fmt: skip
    print(f"runs kept in {work}")


if __name__ == "__main__":
    main()
