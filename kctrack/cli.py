"""The ``kctrack`` command line: ``track``, ``simulate``, ``evaluate`` and ``demo``.

Bad input exits with status 2 and one line on stderr naming the file and
what is wrong; no output file is left behind (outputs are written to a
temporary file and renamed on success).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from kctrack.body.body import Body
from kctrack.body.pose_table import read_pose_csv, write_pose_csv
from kctrack.camera.calibration import Rig, read_calibration
from kctrack.commands import init_pose, scale_body
from kctrack.commands.keypoint_inputs import add_keypoint_args
from kctrack.data import body_urdf
from kctrack.exceptions import KctrackError
from kctrack.flow import FINEST_SCALE, SMOOTHNESS
from kctrack.observations import read_observations
from kctrack.tracking.sequence import TrackedSequence, track_sequence
from kctrack.tracking.tracker import FrameResult, TrackerOptions

EXIT_BAD_INPUT = 2


class _Progress:
    """A one-line progress bar on stderr (only when stderr is a terminal)."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, result: FrameResult) -> None:
        if not self.enabled:
            return
        width = 30
        filled = int(width * done / max(total, 1))
        rate = done / max(time.perf_counter() - self.t0, 1e-9)
        sys.stderr.write(
            f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} frames "
            f"{rate:5.1f} fps  residual {result.residual_median:.3g} px"
        )
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def load_body(args: argparse.Namespace) -> Body:
    """The ``--urdf`` body (a path or a bundled name)."""
    return Body.from_urdf(body_urdf(args.urdf), args.package_dir, fixed_base=args.fixed_base)


def _options(args: argparse.Namespace) -> TrackerOptions:
    return TrackerOptions(
        method=args.method,
        order=args.order,
        loss=args.loss,
        max_iterations=args.max_iterations,
        unobserved=args.unobserved,
        motion_prior=args.motion_prior,
    )


def _summary(seq: TrackedSequence, out: Path) -> str:
    res = seq.results
    if not res:
        return f"kctrack: no frame to track after the start frame; wrote {out}"
    used = int(np.median([r.n_used for r in res]))
    med = float(np.nanmedian([r.residual_median for r in res]))
    its = float(np.mean([r.iterations for r in res]))
    ms = 1e3 * seq.seconds / len(res)
    first, last = int(seq.table.frames[0]), int(seq.table.frames[-1])
    return (
        f"kctrack: tracked {len(res)} frames ({first}..{last}), {used} pixels used per frame "
        f"(median), median residual {med:.3g} px, {its:.1f} iterations and {ms:.1f} ms per frame; "
        f"wrote {out}"
    )


def cmd_track(args: argparse.Namespace) -> int:
    """``kctrack track``: the contract's command, with keypoints fused (contract section 6)."""
    if args.observations is None and args.keypoints is None:
        raise KctrackError("give --observations, --keypoints or both")
    if args.initial is None and args.keypoints is None:
        raise KctrackError("without --initial, --keypoints is needed to fit the start pose")
    body = load_body(args)
    rig = read_calibration(args.cameras)
    observations = read_observations(args.observations, rig) if args.observations else None
    folders = kp = start_covariance = None
    if args.keypoints is not None:
        if args.method == "linear":
            raise KctrackError("keypoints are fused by --method iterative only")
        from kctrack.commands.keypoint_inputs import first_frame_with_two_cameras, open_keypoints

        folders, kp = open_keypoints(args, body, rig)
    if args.initial is not None:
        initial = read_pose_csv(args.initial, body)
    else:
        from kctrack.body.pose_table import PoseTable
        from kctrack.fitting.start_pose import fit_start_pose

        frame = first_frame_with_two_cameras(folders)
        fit = fit_start_pose(body, rig, kp, folders.detections(frame))
        initial = PoseTable.from_configurations(body, [frame], [fit.q])
        start_covariance = fit.covariance
        print(f"kctrack: start pose fitted to the keypoints of image {frame}", file=sys.stderr)
    options = _options(args)
    q0 = initial.configuration(body, 0)
    clipped = body.clip(q0)
    if args.initial is not None and np.abs(clipped - q0).max() > 1e-9:
        names = [c.name for c in body.coordinates if abs(clipped[c.idx_q] - q0[c.idx_q]) > 1e-9]
        print(
            f"kctrack: warning: {args.initial}: start pose outside the joint limits of "
            f"{', '.join(names)}; clipped",
            file=sys.stderr,
        )
    invisible = body.coordinates_without_geometry()
    if invisible:
        print(
            f"kctrack: warning: {args.urdf}: these joints move no geometry, so no pixel can "
            f"show them; they keep their start values: {', '.join(invisible[:12])}"
            + (f" ... ({len(invisible)} in all)" if len(invisible) > 12 else ""),
            file=sys.stderr,
        )
    seq = track_sequence(
        body,
        rig,
        observations,
        initial,
        options,
        with_std=args.std,
        progress=_Progress(not args.quiet),
        keypoints=folders,
        keypoint_map=kp,
        start_covariance=start_covariance,
    )
    pinned = sorted({name for r in seq.results for name in r.pinned})
    if pinned:
        counts = {n: sum(n in r.pinned for r in seq.results) for n in pinned}
        shown = ", ".join(f"{n} ({counts[n]})" for n in pinned[:12])
        print(
            f"kctrack: warning: too few pixels to estimate these joints, "
            f"{'coasting' if options.unobserved == 'coast' else 'held still'} (frames): {shown}"
            + (" ..." if len(pinned) > 12 else ""),
            file=sys.stderr,
        )
    if seq.inexact_solves:
        print(
            f"kctrack: warning: {seq.inexact_solves} step QP(s) stopped at proxsuite's iteration "
            "limit; their steps were line-searched and used",
            file=sys.stderr,
        )
    if args.fit:
        from kctrack.tracking.sequence import fit_columns

        seq.table.extra |= fit_columns(seq, rig.names)
    write_pose_csv(args.out, body, seq.table)
    print(_summary(seq, Path(args.out)))
    if kp is not None:
        print(_keypoint_summary(seq, rig))
    if args.plot:
        from kctrack.plots import plot_track_report

        figure = plot_track_report(
            args.plot,
            body.joint_names,
            seq.table,
            [r.n_used for r in seq.results],
            [r.residual_median for r in seq.results],
            title=f"kctrack track: {args.observations or args.keypoints}",
            keypoint_residuals=_keypoint_series(seq, rig) if kp is not None else None,
        )
        print(f"kctrack: wrote {figure}")
    return 0


def _keypoint_series(seq: TrackedSequence, rig: Rig) -> dict[str, list[float]]:
    """Per camera, the median keypoint residual [px] of every step (NaN without keypoints)."""
    out = {}
    for k, cam in enumerate(rig):
        values = []
        for r in seq.results:
            mine = r.keypoint_residuals[r.keypoint_camera == k]
            values.append(float(np.median(mine)) if len(mine) else float("nan"))
        out[cam.name] = values
    return out


def _keypoint_summary(seq: TrackedSequence, rig: Rig) -> str:
    from kctrack.commands.keypoint_inputs import residual_summary

    camera = np.concatenate([r.keypoint_camera for r in seq.results] or [np.zeros(0, int)])
    res = np.concatenate([r.keypoint_residuals for r in seq.results] or [np.zeros(0)])
    without = sum(len(r.keypoint_residuals) == 0 for r in seq.results)
    return (
        "kctrack: keypoint residuals, median/90th percentile per camera [px]: "
        + residual_summary(camera, res, rig)
        + (f"; {without} frame(s) had no keypoints of the tracked person" if without else "")
    )


def cmd_simulate(args: argparse.Namespace) -> int:
    """``kctrack simulate``: a synthetic sequence as the contract's files."""
    from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation

    body = load_body(args)
    rig = read_calibration(args.calibration) if args.calibration else None
    settings = SimulationSettings(
        frames=args.frames,
        fps=args.fps,
        cameras=args.n_cameras,
        distance=args.distance,
        size=(float(args.width), float(args.height)),
        focal=args.focal,
        distortion=tuple(args.distortion),
        stride=args.stride,
        amplitude=args.amplitude,
        frequency=args.frequency,
        base_speed=args.base_speed,
        base_turn=args.base_turn,
        limit_push=args.limit_push,
        noise=args.noise,
        outliers=args.outliers,
        outlier_range=args.outlier_range,
        seed=args.seed,
    )
    sim = simulate(body, settings, rig)
    paths = write_simulation(args.out, body, sim, args.format)
    per_frame = len(sim.observations) / max(settings.frames, 1)
    print(
        f"kctrack: simulated {settings.frames} frames at {settings.fps:g} fps, "
        f"{len(sim.rig)} cameras, {per_frame:.0f} pixels per frame; wrote "
        + ", ".join(str(p) for p in paths.values())
    )
    return 0


def cmd_flow(args: argparse.Namespace) -> int:
    """``kctrack flow``: the observation table from images or videos (OpenCV optical flow)."""
    from kctrack.flow import observations_from_images
    from kctrack.observations import write_observations

    rig = read_calibration(args.cameras)
    sources = {}
    for item in args.input:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise KctrackError(f"--input takes CAMERA=PATH, got {item!r}")
        rig.index(name)  # unknown camera names fail here, with the known ones
        sources[name] = path
    show = not args.quiet and sys.stderr.isatty()

    def progress(name: str, image: int) -> None:
        sys.stderr.write(f"\rflow: camera {name}, image {image}   ")

    obs = observations_from_images(
        rig,
        sources,
        args.stride,
        args.max_fb_error,
        progress if show else None,
        finest_scale=args.finest_scale,
        smoothness=args.smoothness,
    )
    if show:
        sys.stderr.write("\n")
    write_observations(args.out, obs)
    frames = obs.last_frame + 1
    print(
        f"kctrack: {len(obs)} flow vectors over {frames} frame pairs and {len(sources)} "
        f"camera(s), median weight {np.median(obs.weight):.2f}; wrote {args.out}"
    )
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    """``kctrack evaluate``: errors of tracked poses against the truth."""
    from kctrack.evaluation import pose_errors

    body = load_body(args)
    truth = read_pose_csv(args.truth, body)
    est = read_pose_csv(args.poses, body)
    err = pose_errors(truth, est)
    per_joint = np.degrees(np.sqrt(np.mean(err.joints**2, axis=0)))
    worst = np.argsort(-per_joint)[:5]
    print(
        f"frames {len(err.frames)}: joint RMS {np.degrees(err.joint_rms):.4f} deg, worst "
        f"{np.degrees(err.joint_worst):.4f} deg; base position max "
        f"{1e3 * err.base_position.max(initial=0):.4f} mm, base rotation max "
        f"{np.degrees(err.base_rotation.max(initial=0)):.4f} deg"
    )
    print("largest RMS: " + ", ".join(f"{body.joint_names[k]} {per_joint[k]:.4f}" for k in worst))
    if args.plot:
        from kctrack.plots import plot_tracking

        path = plot_tracking(args.plot, body.joint_names, truth, {"tracked": est})
        print(f"wrote {path}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """``kctrack demo``: simulate the bundled human, track it both ways, plot."""
    from kctrack.evaluation import pose_errors
    from kctrack.plots import plot_tracking
    from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation

    out = Path(args.out)
    body = Body.from_urdf(body_urdf(args.body))
    print(f"kctrack demo: body {args.body} ({body.nv} motion parameters, {len(body.parts)} parts)")
    settings = SimulationSettings(frames=args.frames, fps=30.0, seed=args.seed)
    sim = simulate(body, settings)
    paths = write_simulation(out, body, sim)
    print(
        f"simulated {args.frames} frames, 3 cameras, "
        f"{len(sim.observations) / args.frames:.0f} pixels per frame -> {out}"
    )
    initial = read_pose_csv(paths["start"], body)
    truth = read_pose_csv(paths["truth"], body)
    tables = {}
    for method in ("iterative", "linear"):
        seq = track_sequence(
            body, sim.rig, sim.observations, initial, TrackerOptions(method=method)
        )
        write_pose_csv(out / f"poses_{method}.csv", body, seq.table)
        err = pose_errors(truth, seq.table)
        tables[method] = seq.table
        print(
            f"{method:>9}: joint RMS {np.degrees(err.joint_rms):.4f} deg, worst "
            f"{np.degrees(err.joint_worst):.3f} deg, base {1e3 * err.base_position.max():.3f} mm, "
            f"{1e3 * seq.seconds / len(seq.results):.1f} ms/frame"
        )
    fig = plot_tracking(
        out / "demo.png",
        body.joint_names,
        truth,
        tables,
        title=f"kctrack demo: {args.body}, exact pixel displacements at 30 fps",
    )
    print(f"wrote {fig}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``kctrack``."""
    parser = argparse.ArgumentParser(
        prog="kctrack", description="Multi-view tracking of articulated bodies (URDF) in 3D."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    def body_args(p: argparse.ArgumentParser, required: bool = True) -> None:
        p.add_argument(
            "--urdf",
            required=required,
            default="human",
            help="URDF path, or a bundled name (human, paper_chain, erd_human, panda)",
        )
        p.add_argument(
            "--package-dir",
            action="append",
            default=[],
            help="folder to resolve package:// URIs (repeatable)",
        )
        p.add_argument("--fixed-base", action="store_true", help="fixed base (robot arms)")

    p = sub.add_parser("track", help="track a body from pixel displacements (the contract)")
    body_args(p)
    p.add_argument("--cameras", required=True, help="calibration TOML")
    p.add_argument("--observations", help="observation table (.npz or .csv)")
    p.add_argument(
        "--initial",
        help="pose CSV; its first row is the start (default: fitted to the keypoints)",
    )
    add_keypoint_args(p, required=False)
    p.add_argument("--out", required=True, help="output pose CSV")
    p.add_argument("--method", choices=["iterative", "linear"], default="iterative")
    p.add_argument("--order", choices=["simultaneous", "root-first"], default="simultaneous")
    p.add_argument("--loss", choices=["cauchy", "huber", "none"], default="cauchy")
    p.add_argument("--max-iterations", type=int, default=15)
    p.add_argument(
        "--unobserved",
        choices=["coast", "hold"],
        default="coast",
        help="joints seen by too few pixels keep a decaying velocity or stay put",
    )
    p.add_argument(
        "--motion-prior",
        type=_non_negative,
        default=TrackerOptions.motion_prior,
        metavar="S",
        help="how far [rad or m] one frame may depart from constant velocity, for the "
        "filtered motion prior that steadies weakly seen joints (0: off; default %(default)s)",
    )
    p.add_argument(
        "--std",
        action="store_true",
        help="add <name>_std columns (the paper's covariance, per frame step)",
    )
    p.add_argument(
        "--fit",
        action="store_true",
        help="add per-frame columns of the fit: pixels and keypoints used, their median "
        "residuals [px], and each camera's keypoint residual",
    )
    p.add_argument("--plot", help="also write a PNG: joint angles, pixels used, residuals")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_track)

    init_pose.add_parser(sub, body_args)
    scale_body.add_parser(sub, body_args)

    p = sub.add_parser("simulate", help="synthetic sequence from any URDF (contract files)")
    body_args(p)
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--calibration", help="use this calibration TOML instead of a ring")
    p.add_argument("--n-cameras", type=int, default=3)
    p.add_argument("--distance", type=float, default=3.0, help="camera distance [m]")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--focal", type=float, default=800.0, help="focal length [px]")
    p.add_argument(
        "--distortion",
        type=float,
        nargs="+",
        default=[0.0] * 5,
        metavar="K",
        help="k1 k2 p1 p2 [k3]",
    )
    p.add_argument("--stride", type=float, default=3.0, help="pixel grid spacing [px]")
    p.add_argument("--amplitude", type=float, default=0.35, help="share of each joint range")
    p.add_argument("--frequency", type=float, default=0.4, help="motion frequency [Hz]")
    p.add_argument("--base-speed", type=float, default=0.3, help="[m/s]")
    p.add_argument("--base-turn", type=float, default=0.5, help="[rad/s]")
    p.add_argument(
        "--limit-push",
        type=float,
        default=0.0,
        help="swing past the joint ranges (clipped), e.g. 0.5",
    )
    p.add_argument("--noise", type=float, default=0.0, help="Gaussian noise on du, dv [px]")
    p.add_argument("--outliers", type=float, default=0.0, help="share of junk displacements")
    p.add_argument("--outlier-range", type=float, default=20.0, help="junk range [px]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--format", choices=["npz", "csv"], default="npz")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("flow", help="observation table from images or videos (optical flow)")
    p.add_argument("--cameras", required=True, help="calibration TOML (camera names)")
    p.add_argument(
        "--input",
        action="append",
        required=True,
        metavar="CAMERA=PATH",
        help="a camera's image folder or video (repeat per camera)",
    )
    p.add_argument("--out", required=True, help="observation table (.npz or .csv)")
    p.add_argument("--stride", type=float, default=4.0, help="pixel grid spacing [px]")
    p.add_argument(
        "--max-fb-error",
        type=float,
        default=1.0,
        help="drop flow whose forward-backward error exceeds this [px]",
    )
    p.add_argument(
        "--finest-scale",
        type=int,
        default=FINEST_SCALE,
        help="finest pyramid level of DIS flow: 0 = full resolution (default; "
        "1 is 4x faster and less accurate)",
    )
    p.add_argument(
        "--smoothness",
        type=float,
        default=SMOOTHNESS,
        help=f"weight of DIS's variational smoothing (default {SMOOTHNESS:g}; OpenCV's presets "
        "use 20, which biases the track more)",
    )
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_flow)

    p = sub.add_parser("evaluate", help="errors of tracked poses against the truth")
    body_args(p)
    p.add_argument("--truth", required=True)
    p.add_argument("--poses", required=True)
    p.add_argument("--plot", help="write a PNG figure here")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("demo", help="simulate, track (iterative and linear) and plot")
    p.add_argument("--body", default="human", help="bundled body or example-robot-data name")
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="kctrack_demo", help="output folder")
    p.set_defaults(func=cmd_demo)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    print(f"kctrack: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    warnings.showwarning = _one_line_warning
    args = build_parser().parse_args(argv)
    if args.command == "simulate" and len(args.distortion) not in (4, 5):
        print(
            "kctrack: error: --distortion takes 4 or 5 values (k1 k2 p1 p2 [k3])", file=sys.stderr
        )
        return EXIT_BAD_INPUT
    try:
        return args.func(args)
    except KctrackError as exc:
        print(f"kctrack: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (OSError, ValueError) as exc:
        print(f"kctrack: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("kctrack: interrupted; no output written", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug or an input we did not foresee: still one line
        print(
            f"kctrack: internal error ({type(exc).__name__}): {exc}; no output written",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
