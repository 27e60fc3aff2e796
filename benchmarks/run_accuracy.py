"""``kctrack run`` end to end on a rendered trial: scale, init, real flow and keypoints fused.

A subject made from example-robot-data's human with every segment group
scaled by a random factor in +-10 %, standing at a random heading and place,
moves for ``--frames`` frames at 30 fps in front of 3 cameras on a 3.5 m
ring (640x480, f = 800 px, mild barrel distortion). Each camera's images are
ray-cast (textured body, textured background), blurred (0.7 px) and given
3 grey levels of noise, and written as a Pose2Sim trial folder with the
calibration one level up; the detections are a whole-body detector's
(COCO-WholeBody by default, ``--skeleton`` another: 3 px noise, 10 %
missing, 2 % junk, a second person).

``kctrack run`` is then called as a user would, once as it comes (the body
scaled on the trial itself) and once with ``--no-scale`` (not with
``--scaled-only``, for long runs); with ``--static`` also on a rendered
static trial of the same subject (30 images standing, every joint
N(0, 0.05 rad) off neutral), as Pose2Sim's workflow scales on one; with
``--true-size`` also on the subject's own URDF with ``--no-scale``, which
shows what fitting the size costs; with ``--cutoff HZ ...`` also with the
low-pass at those cutoffs (0: without it). With ``--model-size`` the subject is
erd_human at its own size, as in the keypoint issue's sequences, so that
``--no-scale`` is that issue's fused tracking through ``run``. Printed for each:
the joint-centre error [mm] (the map's points on the fitted and on the true
subject) over all frames, at the first image (init) and over the first and
last 100 frames, the joint-angle RMS and the mean second difference of the
joint centres (jitter, beside the truth's own), and the wall time.

    python benchmarks/run_accuracy.py [--frames 300] [--seed 0] [--keep DIR] [--skeleton S]
                                      [--scaled-only] [--static] [--true-size] [--model-size]
                                      [--cutoff HZ ...]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time
from pathlib import Path

import numpy as np
from fusion import centres, cpu_name, upright

from kctrack import Body, PoseTable, read_pose_csv, write_pose_csv
from kctrack.cli import main as kctrack
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors
from kctrack.fitting.scale import BodyScaling
from kctrack.io.calibration import write_calibration
from kctrack.io.scaled_urdf import write_scaled_urdf
from kctrack.keypoints.keypoint_map import named_map
from kctrack.keypoints.skeletons import KEYPOINT_COUNTS
from kctrack.simulate.motion import smooth_motion
from kctrack.simulate.rig import ring_rig
from kctrack.simulate.trial import write_rendered_trial

#: images of the ``--static`` trial, and its posture's spread around neutral [rad]
STATIC_FRAMES = 30
STATIC_POSTURE = 0.05


def write_trial(
    root: Path, frames: int, rng: np.random.Generator, skeleton: str, model_size: bool = False
) -> tuple[Body, np.ndarray]:
    """Render the subject's trial under ``root`` (module docstring); the subject and its poses.

    With ``model_size`` the subject is the model itself (every factor 1, the
    factors still drawn so that the rest of the random stream is the same).
    """
    base = Body.from_urdf(body_urdf("erd_human"))
    scaling = BodyScaling.of(base)
    factors = rng.uniform(0.9, 1.1, len(scaling.names))
    if model_size:
        factors = np.ones_like(factors)
    print(
        "subject's factors: "
        + ", ".join(f"{n} {s:.3f}" for n, s in zip(scaling.names, factors, strict=True))
    )
    write_scaled_urdf(base.urdf_path, root / "subject.urdf", *scaling.urdf_factors(base, factors))
    subject = Body.from_urdf(root / "subject.urdf")
    qs = smooth_motion(
        subject, frames + 1, 30.0, rng, amplitude=0.15, q_start=upright(subject, rng)
    )
    rig = ring_rig(
        3, 3.5, np.array([*qs[0, :2], 0.9]), height=0.5, distortion=np.array([-0.05, 0.01, 0, 0, 0])
    )
    write_calibration(root / "session" / "calibration" / "calibration.toml", rig)
    write_rendered_trial(root / "session" / "trial", subject, qs, rig, skeleton, rng)
    write_pose_csv(
        root / "truth.csv",
        subject,
        PoseTable.from_configurations(subject, range(len(qs)), list(qs)),
    )
    return subject, qs, rig


def write_static(
    root: Path, subject: Body, q_place: np.ndarray, rig, skeleton: str, rng: np.random.Generator
) -> None:
    """A static trial of the subject at ``root/session/static``, as Pose2Sim's workflow has.

    The subject stands where ``q_place`` stands, every joint a few degrees off
    the model's neutral pose (``STATIC_POSTURE`` rad), swaying slightly over
    ``STATIC_FRAMES`` images: a person asked to stand still, not the prior's own pose.
    """
    q0 = subject.neutral()
    q0[:7] = q_place[:7]
    q0 = subject.clip(
        subject.integrate(q0, np.r_[np.zeros(6), rng.normal(0.0, STATIC_POSTURE, subject.nv - 6)])
    )
    qs = smooth_motion(
        subject, STATIC_FRAMES, 30.0, rng, amplitude=0.02, base_speed=0.0, base_turn=0.0, q_start=q0
    )
    write_rendered_trial(root / "session" / "static", subject, qs, rig, skeleton, rng)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--keep", help="write the trial and the outputs here instead of a temp dir")
    parser.add_argument(
        "--skeleton",
        default="COCO_133",
        choices=sorted(KEYPOINT_COUNTS),
        help="the detector's skeleton (default %(default)s: whole-body, with knuckles)",
    )
    parser.add_argument("--scaled-only", action="store_true", help="skip the --no-scale run")
    parser.add_argument(
        "--static",
        action="store_true",
        help="also render a static trial of the subject and run with --static on it",
    )
    parser.add_argument(
        "--true-size",
        action="store_true",
        help="also run on the subject's own URDF, unscaled: what the size fit costs",
    )
    parser.add_argument(
        "--dis", action="store_true", help="also run with --flow dis (DIS dense flow) beside"
    )
    parser.add_argument(
        "--cutoff",
        nargs="*",
        type=float,
        default=[],
        metavar="HZ",
        help="also run with the low-pass at these cutoffs beside (0: without it)",
    )
    parser.add_argument(
        "--model-size",
        action="store_true",
        help="the subject is erd_human at its own size (the keypoint issue's sequences)",
    )
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep or tmp)
        root.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        subject, qs, rig = write_trial(root, args.frames, rng, args.skeleton, args.model_size)
        if args.static:  # its own stream: the moving trial stays the same
            static_rng = np.random.default_rng(args.seed + 1)
            write_static(root, subject, qs[0], rig, args.skeleton, static_rng)
        print(f"rendered 3 x {len(qs)} images in {time.perf_counter() - t0:.0f} s")
        truth = PoseTable.from_configurations(subject, range(len(qs)), list(qs))
        true_c = centres(named_map(args.skeleton, subject).on_body(subject), subject, truth)
        jitter = np.linalg.norm(np.diff(true_c, 2, axis=0), axis=2).mean() * 1e3
        print(f"truth's second difference {jitter:.2f} mm; CPU: {cpu_name()}")
        # (label, arguments, the model the poses are read on)
        runs = [("kctrack run", ["--urdf", "erd_human"], None)]
        if args.dis:
            runs += [("kctrack run --flow dis", ["--urdf", "erd_human", "--flow", "dis"], None)]
        for hz in args.cutoff:
            runs += [
                (f"kctrack run --cutoff {hz:g}", ["--urdf", "erd_human", "--cutoff", str(hz)], None)
            ]
        if args.static:
            static = ["--urdf", "erd_human", "--static", str(root / "session" / "static")]
            runs += [("kctrack run --static", static, None)]
        if args.true_size:
            true_size = ["--urdf", str(root / "subject.urdf"), "--no-scale"]
            runs += [("kctrack run, true size", true_size, root / "subject.urdf")]
        if not args.scaled_only:
            runs += [
                (
                    "kctrack run --no-scale",
                    ["--urdf", "erd_human", "--no-scale"],
                    body_urdf("erd_human"),
                )
            ]
        for label, extra, urdf in runs:
            out = root / label.replace(" ", "_").replace(",", "")
            command = ["run", str(root / "session" / "trial")]
            command += ["--keypoint-map", args.skeleton]
            t0 = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):
                assert kctrack([*command, *extra, "--out", str(out), "--quiet"]) == 0
            wall = time.perf_counter() - t0
            model = Body.from_urdf(urdf or out / "subject.urdf")
            table = read_pose_csv(out / "poses.csv", model)
            c = centres(named_map(args.skeleton, model).on_body(model), model, table)
            err = np.linalg.norm(c - true_c[table.frames], axis=2).mean(axis=1) * 1e3
            jit = np.linalg.norm(np.diff(c, 2, axis=0), axis=2).mean() * 1e3
            e = pose_errors(truth, table)
            angles = np.degrees(e.joint_rms)
            per_joint = np.degrees(np.sqrt(np.mean(e.joints**2, axis=0)))
            worst = np.argsort(per_joint)[::-1][:3]
            k = min(100, len(err) // 3)
            print(
                f"  {label:>22}: joint centres {err.mean():6.2f} mm (init {err[0]:5.2f}, "
                f"first {k} {err[:k].mean():5.2f}, last {k} {err[-k:].mean():5.2f}, ratio "
                f"{err[-k:].mean() / err[:k].mean():4.2f}), angles RMS {angles:5.2f} deg, "
                f"second difference {jit:5.2f} mm, {wall:5.1f} s"
            )
            shown = ", ".join(f"{model.joint_names[j]} {per_joint[j]:.1f}" for j in worst)
            print(f"  {'':>22}  worst joints' RMS [deg]: {shown}")


if __name__ == "__main__":
    main()
