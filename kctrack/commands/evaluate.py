"""``kctrack evaluate``: errors of tracked poses against the truth."""

from __future__ import annotations

import argparse

import numpy as np

from kctrack.commands.common import body_args, load_body


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``evaluate``."""
    p = sub.add_parser("evaluate", help="errors of tracked poses against the truth")
    body_args(p)
    p.add_argument("--truth", required=True)
    p.add_argument("--poses", required=True)
    p.add_argument("--plot", help="write a PNG figure here")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``kctrack evaluate``: errors of tracked poses against the truth."""
    from kctrack.evaluation import pose_errors
    from kctrack.io.pose_table import read_pose_csv
    from kctrack.outputs import check_outputs

    check_outputs([args.plot], [args.truth, args.poses])
    body = load_body(args)
    truth = read_pose_csv(args.truth, body)
    est = read_pose_csv(args.poses, body)
    err = pose_errors(truth, est)
    per_joint = np.degrees(np.sqrt(np.mean(err.joints**2, axis=0)))
    worst = np.argsort(-per_joint)[:5]
    print(
        f"kctrack: {len(err.frames)} images: joint RMS {np.degrees(err.joint_rms):.4f} deg, worst "
        f"{np.degrees(err.joint_worst):.4f} deg; base position max "
        f"{1e3 * err.base_position.max(initial=0):.4f} mm, base rotation max "
        f"{np.degrees(err.base_rotation.max(initial=0)):.4f} deg"
    )
    shown = ", ".join(f"{body.joint_names[k]} {per_joint[k]:.4f}" for k in worst)
    print(f"kctrack: largest RMS [deg]: {shown}")
    if args.plot:
        from kctrack.plots import plot_tracking

        path = plot_tracking(args.plot, body.joint_names, truth, {"tracked": est})
        print(f"wrote {path}")
    return 0
