"""``kctrack track``: the contract's command, displacements and keypoints fused."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from kctrack.commands.common import (
    Progress,
    body_args,
    constraint_args,
    frame_count,
    load_body,
    non_negative,
)
from kctrack.commands.keypoint_inputs import add_keypoint_args
from kctrack.settings import MOTION_PRIOR


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``track``."""
    p = sub.add_parser("track", help="track a body from pixel displacements and/or 2D keypoints")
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
        type=non_negative,
        default=MOTION_PRIOR,
        metavar="S",
        help="how far [rad or m] one frame may depart from constant velocity, for the "
        "filtered motion prior that steadies weakly seen joints (0: off; default %(default)s)",
    )
    p.add_argument(
        "--smooth",
        type=frame_count,
        default=0,
        metavar="FRAMES",
        help="with --keypoints, correct each pose by the FRAMES images after it (fixed-lag "
        "Rauch-Tung-Striebel, as kctrack run does over 2 s; 0: off, the default)",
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
    constraint_args(p)
    p.add_argument("--plot", help="also write a PNG: joint angles, pixels used, residuals")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Track, report, write the pose CSV (and the plot) all together or not at all."""
    from kctrack.exceptions import KctrackError
    from kctrack.io.calibration import read_calibration
    from kctrack.io.observations import read_observations
    from kctrack.io.pose_table import PoseTable, read_pose_csv, write_pose_csv
    from kctrack.outputs import check_outputs, outputs
    from kctrack.tracking.sequence import fit_columns, pixel_residual_series, track_sequence

    if args.observations is None and args.keypoints is None:
        raise KctrackError("give --observations, --keypoints or both")
    if args.initial is None and args.keypoints is None:
        raise KctrackError("without --initial, --keypoints is needed to fit the start pose")
    if args.smooth and args.keypoints is None:
        raise KctrackError("--smooth needs --keypoints: it smooths the keypoint filter's poses")
    if args.keypoints is not None and args.method == "linear":
        raise KctrackError("keypoints are fused by --method iterative only")
    inputs = [args.cameras, args.observations, args.initial, args.urdf, args.keypoint_map]
    check_outputs([args.out, args.plot], inputs)
    body = load_body(args)
    rig = read_calibration(args.cameras)
    observations = read_observations(args.observations, rig) if args.observations else None
    folders = kp = start_covariance = None
    if args.keypoints is not None:
        from kctrack.commands.keypoint_inputs import first_frame_with_two_cameras, open_keypoints

        folders, kp = open_keypoints(args, body, rig)
    if args.initial is not None:
        initial = read_pose_csv(args.initial, body)
    else:
        from kctrack.fitting.start_pose import fit_start_pose

        frame = first_frame_with_two_cameras(folders)
        fit = fit_start_pose(body, rig, kp, folders.detections(frame))
        initial = PoseTable.from_configurations(body, [frame], [fit.q])
        start_covariance = fit.covariance
        print(f"kctrack: start pose fitted to the keypoints of image {frame}", file=sys.stderr)
    _check_frames(args, initial, observations, folders)
    options = _options(args)
    _warn_start(args, body, initial)
    seq = track_sequence(
        body,
        rig,
        observations,
        initial,
        options,
        with_std=args.std,
        progress=Progress(not args.quiet),
        keypoints=folders,
        keypoint_map=kp,
        start_covariance=start_covariance,
        smooth=args.smooth,
    )
    _warn_after(seq, options, rig)
    if kp is not None:
        _warn_depth(seq, body, kp, rig)
    if args.fit:
        seq.table.extra |= fit_columns(seq, rig.names)
    with outputs():
        write_pose_csv(args.out, body, seq.table)
        if args.plot:
            from kctrack.plots import plot_track_report

            plot_track_report(
                args.plot,
                body.joint_names,
                seq.table,
                [r.n_used for r in seq.results],
                [r.residual_median for r in seq.results],
                title=f"kctrack track: {args.observations or args.keypoints}",
                keypoint_residuals=_keypoint_series(seq, rig) if kp is not None else None,
                keypoint_table=_keypoint_table(seq, kp) if kp is not None else None,
                pixel_residuals=dict(
                    zip(rig.names, pixel_residual_series(seq.results, len(rig)), strict=True)
                ),
            )
    print(_summary(seq, Path(args.out), rig))
    if kp is not None:
        print(_keypoint_summary(seq, rig))
    if args.plot:
        print(f"kctrack: wrote {args.plot}")
    return 0


def _check_frames(args: argparse.Namespace, initial, observations, folders) -> None:  # noqa: ANN001
    """Exit 2 when there is nothing to track after the start frame."""
    from kctrack.exceptions import KctrackError

    start = int(initial.frames[0])
    last = observations.last_frame if observations is not None else -1
    if folders is not None:
        last = max(last, folders.last_frame - 1)
    if last < start:
        what = "observations and keypoints" if folders is not None else "observations"
        if observations is not None and len(observations) == 0 and folders is None:
            raise KctrackError(f"{args.observations}: the observation table has no rows")
        raise KctrackError(
            f"nothing to track: the start frame is {start} and the {what} end at frame "
            f"{last if last >= 0 else 'none'}"
        )


def _warn_start(args: argparse.Namespace, body, initial) -> None:  # noqa: ANN001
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


def _warn_after(seq, options, rig) -> None:  # noqa: ANN001
    pinned = sorted({name for r in seq.results for name in r.pinned})
    if pinned:
        counts = {n: sum(n in r.pinned for r in seq.results) for n in pinned}
        shown = ", ".join(f"{n} ({counts[n]})" for n in pinned[:12])
        print(
            f"kctrack: warning: too few pixels to estimate these joints, "
            f"{'coasting' if options.unobserved == 'coast' else 'held still'} "
            f"(in how many images): {shown}" + (" ..." if len(pinned) > 12 else ""),
            file=sys.stderr,
        )
    lost = [
        r.frame
        for r in seq.results
        if r.n_pixels and not r.n_used and not len(r.keypoint_residuals)
    ]
    if lost:
        shown = ", ".join(map(str, lost[:10])) + (" ..." if len(lost) > 10 else "")
        print(
            f"kctrack: warning: the body was lost: no pixel hit it in {len(lost)} frame(s) "
            f"({shown}); their poses only coast",
            file=sys.stderr,
        )
    if seq.restarts:
        shown = ", ".join(map(str, seq.restarts[:10])) + (" ..." if len(seq.restarts) > 10 else "")
        print(
            f"kctrack: warning: nobody agreed with the body for a while; it was fitted afresh to "
            f"the keypoints at image(s) {shown}",
            file=sys.stderr,
        )
    from kctrack.tracking.sequence import relaxed_message, sides_exchanged_message

    for line in (
        sides_exchanged_message(seq.results, rig.names),
        relaxed_message(seq.relaxed_steps),
    ):
        if line is not None:
            print(f"kctrack: {line}", file=sys.stderr)
    if seq.inexact_solves:
        print(
            f"kctrack: warning: {seq.inexact_solves} step QP(s) stopped at proxsuite's iteration "
            "limit; their steps were line-searched and used",
            file=sys.stderr,
        )


def _warn_depth(seq, body, kp, rig) -> None:  # noqa: ANN001
    """The keypoints the cameras detecting them see along nearly one line (``run`` says it too)."""
    from kctrack.trial.inputs import depth_warning, seen_keypoints

    line = depth_warning(rig, list(kp.map.names), *seen_keypoints(seq.results, body, kp, len(rig)))
    if line is not None:
        print(f"kctrack: warning: {line}", file=sys.stderr)


def _options(args: argparse.Namespace):  # noqa: ANN202
    from kctrack.tracking.options import TrackerOptions

    return TrackerOptions(
        method=args.method,
        order=args.order,
        loss=args.loss,
        max_iterations=args.max_iterations,
        unobserved=args.unobserved,
        motion_prior=args.motion_prior,
        constraints=tuple(args.constraint),
    )


def _summary(seq, out: Path, rig) -> str:  # noqa: ANN001
    res = seq.results
    used = int(np.median([r.n_used for r in res]))
    med = float(np.nanmedian([r.residual_median for r in res]))
    its = float(np.mean([r.iterations for r in res]))
    ms = 1e3 * seq.seconds / len(res)
    first, last = int(seq.table.frames[0]), int(seq.table.frames[-1])
    return (
        f"kctrack: tracked images {first}-{last} ({last - first + 1} images), {used} pixels used "
        "per image "
        f"(median; per camera {_per_camera(seq, rig)}), median residual {med:.3g} px, "
        f"{its:.1f} iterations and {ms:.1f} ms per image; wrote {out}"
    )


def _per_camera(seq, rig) -> str:  # noqa: ANN001
    """Median pixels used per camera over the frames."""
    counts = np.array([r.used_per_camera for r in seq.results])
    return ", ".join(f"{c.name} {int(np.median(counts[:, k]))}" for k, c in enumerate(rig))


def _keypoint_series(seq, rig) -> dict[str, np.ndarray]:  # noqa: ANN001
    """Per camera name, the median keypoint residual [px] of every step (NaN without any)."""
    from kctrack.tracking.sequence import keypoint_residual_series

    series = keypoint_residual_series(seq.results, len(rig))
    return dict(zip(rig.names, series, strict=True))


def _keypoint_table(seq, kp) -> tuple[list[str], np.ndarray]:  # noqa: ANN001
    """The map's keypoint names and their median residual [px] per step (NaN without any)."""
    from kctrack.tracking.sequence import keypoint_residual_table

    names = list(kp.map.names)
    return names, keypoint_residual_table(seq.results, len(names))


def _keypoint_summary(seq, rig) -> str:  # noqa: ANN001
    from kctrack.commands.keypoint_inputs import residual_summary

    camera = np.concatenate([r.keypoint_camera for r in seq.results] or [np.zeros(0, int)])
    res = np.concatenate([r.keypoint_residuals for r in seq.results] or [np.zeros(0)])
    without = sum(len(r.keypoint_residuals) == 0 for r in seq.results)
    return (
        "kctrack: keypoint residuals, median/90th percentile per camera [px]: "
        + residual_summary(camera, res, rig)
        + (f"; {without} frame(s) had no keypoints of the tracked person" if without else "")
    )
