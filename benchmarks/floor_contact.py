"""The floor constraint (``--constraint floor``) on a rendered subject balancing on the floor.

**Rendered.** A subject made from example-robot-data's human with every
segment group scaled by a random factor in +-10 % stands and balances: its
joints sway (amplitude 0.15 of their range), the base drifts slowly
(5 cm/s, 0.2 rad/s), and at every image the body is lowered or raised so
that its lowest mesh point lies on the floor, z = 0. Three cameras on a
3.5 m ring, rendered and detected as in ``benchmarks/run_accuracy.py``.
``kctrack run`` scales and tracks it as a user would, with and without
``--constraint floor``. Printed for each: the feet's penetration (the
lowest convex-hull vertex of the feet below z = 0, on the fitted subject at
each written pose: mean depth, the share of images deeper than 1 cm, the
deepest), the joint-centre error against the truth [mm], the joint-angle
RMS and the wall time.

**Real** (with ``--trial``, the shared balancing trial): the beam holds the
feet 3-7 cm above z = 0, so the constraint should change nothing. Printed:
the feet's lowest height with and without it, and how far the two runs'
``keypoints.trc`` lie apart.

    python benchmarks/floor_contact.py [--frames 90] [--seed 0] [--keep DIR] [--trial DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fusion import centres, cpu_name, upright
from real_trial import read_trc

from kctrack import Body, PoseTable, read_pose_csv, write_pose_csv
from kctrack.cli import main as kctrack
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors
from kctrack.fitting.scale import BodyScaling
from kctrack.io.calibration import write_calibration
from kctrack.io.scaled_urdf import write_scaled_urdf
from kctrack.keypoints.keypoint_map import named_map
from kctrack.simulate.motion import smooth_motion
from kctrack.simulate.rig import lowest_heights, ring_rig
from kctrack.simulate.trial import write_rendered_trial
from kctrack.solver.constraints.floor import FloorContact

SKELETON = "COCO_133"
#: a penetration deeper than this counts [m]
DEEP = 0.01


def feet_heights(body: Body, qs: np.ndarray, feet_of: np.ndarray | None = None) -> np.ndarray:
    """Per pose, the lowest world z [m] of the feet's convex hulls (feet found at ``qs[0]``)."""
    feet = FloorContact(body, qs[0] if feet_of is None else feet_of, height=-50.0).parts
    return lowest_heights(body, qs, feet)


def standing(body: Body, qs: np.ndarray) -> np.ndarray:
    """``qs`` each raised or lowered so that the body's lowest mesh point lies at z = 0."""
    out = qs.copy()
    out[:, 2] -= lowest_heights(body, qs)
    return out


def write_trial(root: Path, frames: int, rng: np.random.Generator) -> tuple[Body, np.ndarray]:
    """The balancing subject's rendered trial under ``root`` (module docstring)."""
    base = Body.from_urdf(body_urdf("erd_human"))
    scaling = BodyScaling.of(base)
    factors = rng.uniform(0.9, 1.1, len(scaling.names))
    write_scaled_urdf(base.urdf_path, root / "subject.urdf", *scaling.urdf_factors(base, factors))
    subject = Body.from_urdf(root / "subject.urdf")
    qs = smooth_motion(
        subject,
        frames,
        30.0,
        rng,
        amplitude=0.15,
        base_speed=0.05,
        base_turn=0.2,
        q_start=upright(subject, rng),
    )
    qs = standing(subject, qs)
    rig = ring_rig(
        3, 3.5, np.array([*qs[0, :2], 0.9]), height=0.5, distortion=np.array([-0.05, 0.01, 0, 0, 0])
    )
    write_calibration(root / "session" / "calibration" / "calibration.toml", rig)
    write_rendered_trial(root / "session" / "trial", subject, qs, rig, SKELETON, rng)
    truth = PoseTable.from_configurations(subject, range(len(qs)), list(qs))
    write_pose_csv(root / "truth.csv", subject, truth)
    return subject, qs


def run(trial: Path, out: Path, extra: list[str]) -> float:
    """``kctrack run`` as a user calls it; its wall time [s]."""
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        code = kctrack(["run", str(trial), *extra, "--out", str(out), "--quiet", "--no-overlays"])
    if code != 0:
        sys.exit(f"kctrack run {trial} {' '.join(extra)} failed with exit {code}")
    return time.perf_counter() - t0


def penetration(heights: np.ndarray) -> str:
    """Mean depth below z = 0, share deeper than DEEP, the deepest."""
    depth = np.maximum(-heights, 0.0)
    return (
        f"penetration mean {1e3 * depth.mean():5.1f} mm, deeper than {1e3 * DEEP:.0f} mm in "
        f"{100 * np.mean(depth > DEEP):4.1f} % of images, deepest {1e3 * depth.max():5.1f} mm"
    )


def rendered(root: Path, frames: int, seed: int) -> None:
    """The rendered part (module docstring)."""
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    subject, qs = write_trial(root, frames, rng)
    print(f"rendered 3 x {frames} images in {time.perf_counter() - t0:.0f} s; CPU: {cpu_name()}")
    truth = PoseTable.from_configurations(subject, range(len(qs)), list(qs))
    true_c = centres(named_map(SKELETON, subject).on_body(subject), subject, truth)
    print(f"  {'truth':>28}: {penetration(feet_heights(subject, qs))}")
    common = ["--urdf", "erd_human", "--keypoint-map", SKELETON]
    for label, extra in (
        ("kctrack run", []),
        ("kctrack run --constraint floor", ["--constraint", "floor"]),
    ):
        out = root / label.replace(" ", "_")
        wall = run(root / "session" / "trial", out, common + extra)
        model = Body.from_urdf(out / "subject.urdf")
        table = read_pose_csv(out / "poses.csv", model)
        fitted = np.array([table.configuration(model, r) for r in range(len(table.frames))])
        c = centres(named_map(SKELETON, model).on_body(model), model, table)
        err = np.linalg.norm(c - true_c[table.frames], axis=2).mean() * 1e3
        angles = np.degrees(pose_errors(truth, table).joint_rms)
        heights = feet_heights(model, fitted, qs[0])
        print(
            f"  {label:>28}: {penetration(heights)}; joint centres {err:5.2f} mm, "
            f"angles RMS {angles:4.2f} deg, {wall:5.1f} s"
        )


def real(trial: Path, root: Path) -> None:
    """The shared trial's part (module docstring)."""
    outs = {}
    for label, extra in (
        ("kctrack run", []),
        ("kctrack run --constraint floor", ["--constraint", "floor"]),
    ):
        out = root / ("real_" + label.replace(" ", "_"))
        wall = run(trial, out, extra)
        model = Body.from_urdf(out / "subject.urdf")
        table = read_pose_csv(out / "poses.csv", model)
        fitted = np.array([table.configuration(model, r) for r in range(len(table.frames))])
        h = feet_heights(model, fitted)
        print(
            f"  {label:>28}: feet's lowest point {1e3 * h.min():5.1f} mm above z = 0 at least "
            f"(median {1e3 * np.median(h):5.1f}), {wall:5.1f} s"
        )
        outs[label] = read_trc(out / "keypoints.trc")[1]
    a, b = outs.values()
    d = np.linalg.norm(a - b, axis=2) * 1e3
    print(
        f"  the two runs' keypoints.trc apart: mean {np.nanmean(d):.3f} mm, "
        f"largest {np.nanmax(d):.3f} mm"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=90)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--keep", help="write the trials and the outputs here instead of a temp dir"
    )
    parser.add_argument("--trial", help="also the shared balancing trial (its folder)")
    args = parser.parse_args()
    if args.trial is not None and not Path(args.trial).is_dir():
        parser.error(f"--trial {args.trial}: no such folder")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep or tmp)
        root.mkdir(parents=True, exist_ok=True)
        print("rendered subject balancing on the floor (z = 0):")
        rendered(root, args.frames, args.seed)
        if args.trial is not None:
            print(f"real: {args.trial}")
            real(Path(args.trial), root)


if __name__ == "__main__":
    main()
