"""``kctrack run``: a Pose2Sim trial folder to poses and the files other tools read."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from kctrack.commands.common import Progress, constraint_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``run``."""
    p = sub.add_parser(
        "run", help="a Pose2Sim trial folder to poses, TRC, MOT, overlay videos and a report"
    )
    p.add_argument("trial", help="trial folder: videos/, pose/, calibration/ here or above")
    p.add_argument("--static", help="static trial to fit the subject's size on")
    p.add_argument("--no-scale", action="store_true", help="keep the model's segment lengths")
    p.add_argument("--urdf", default="human", help="body (default: the bundled human)")
    p.add_argument("--keypoint-map", help="map TOML or skeleton name (default: the trial's)")
    p.add_argument(
        "--flow",
        choices=("lk", "dis"),
        default="lk",
        help="displacements: Lucas-Kanade at the body's pixels (default) or DIS dense flow",
    )
    p.add_argument(
        "--sync",
        action="store_true",
        help="each camera's time offset against the first, from the person; writes sync.csv "
        "(cameras may then have different image counts)",
    )
    p.add_argument(
        "--refine-cameras",
        action="store_true",
        help="refine each camera's rotation and translation from the person first; writes "
        "calibration.toml and cameras.csv",
    )
    p.add_argument(
        "--refine-focal",
        action="store_true",
        help="with --refine-cameras, each camera's focal length too",
    )
    constraint_args(p)
    p.add_argument(
        "--cutoff",
        type=float,
        default=None,
        metavar="HZ",
        help="low-pass the smoothed poses at this cutoff, zero phase (default 6 Hz, as "
        "Pose2Sim's Butterworth; 0: not)",
    )
    p.add_argument("--no-overlays", action="store_true", help="no overlay videos (faster)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Process the trial; the outputs appear together at the end."""
    from kctrack.exceptions import InputError
    from kctrack.out_lock import locked
    from kctrack.outputs import check_outputs
    from kctrack.tracking.options import TrackerOptions
    from kctrack.tracking.sequence import relaxed_message
    from kctrack.trial.body_flow import RegionFlowSettings
    from kctrack.trial.run import RunSettings, run_trial

    out = Path(args.out)
    refine = args.refine_cameras or args.refine_focal
    names = (
        "poses.csv",
        "keypoints.trc",
        "angles.mot",
        "body.bvh",
        "report.png",
        "segment_lengths.csv",
        "subject.urdf",
        "viewer.html",
        "keypoint_map.toml",
        *(("calibration.toml", "cameras.csv") if refine else ()),
        *(("sync.csv",) if args.sync else ()),
    )
    for source in (args.trial, args.static):
        inside = source is not None and Path(source).resolve() in [
            out.resolve(),
            *out.resolve().parents,
        ]
        if inside:
            raise InputError(f"--out must not be inside the trial {source} (its inputs)", out)
    check_outputs([out / n for n in names], [args.trial, args.static])
    settings = RunSettings(
        urdf=args.urdf,
        static=Path(args.static) if args.static else None,
        scale=not args.no_scale,
        keypoint_map=args.keypoint_map,
        flow=RegionFlowSettings(method=args.flow),
        overlays=not args.no_overlays,
        refine_cameras=refine,
        refine_focal=args.refine_focal,
        sync=args.sync,
        tracker=TrackerOptions(constraints=tuple(args.constraint)),
        **({"cutoff_hz": args.cutoff} if args.cutoff is not None else {}),
    )
    t0 = time.perf_counter()
    with locked(out):
        figures = run_trial(args.trial, out, settings, Progress(not args.quiet))
    print(
        f"kctrack: {figures['frames']} images of {args.trial} in {time.perf_counter() - t0:.1f} s, "
        f"{figures['pixels']} pixels per image (median), keypoint residual "
        f"{figures['keypoint_residual']:.1f} px (median); wrote {out}/"
        + "{poses.csv, keypoints.trc, angles.mot, body.bvh, viewer.html, report.png"
        + (", calibration.toml, cameras.csv" if settings.refine_cameras else "")
        + (", sync.csv" if settings.sync else "")
        + (", overlay/}" if settings.overlays else "}")
    )
    if figures["restarts"]:
        shown = ", ".join(map(str, figures["restarts"][:10]))
        print(
            f"kctrack: warning: the body was fitted afresh at image(s) {shown}: nobody agreed "
            "with it before (see report.png)",
            file=sys.stderr,
        )
    relaxed = relaxed_message(figures["relaxed_steps"])
    if relaxed is not None:
        print(f"kctrack: {relaxed}", file=sys.stderr)
    return 0
