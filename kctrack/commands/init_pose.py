"""``kctrack init``: the start pose fitted to one image's keypoints in all cameras."""

from __future__ import annotations

import argparse

import numpy as np

from kctrack.commands.common import body_args, load_body
from kctrack.commands.keypoint_inputs import add_keypoint_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``init``."""
    p = sub.add_parser("init", help="fit the start pose to one image's keypoints")
    body_args(p)
    p.add_argument("--cameras", required=True, help="calibration TOML")
    add_keypoint_args(p, required=True)
    p.add_argument("--frame", type=int, help="image to fit (default: first with 2 cameras)")
    p.add_argument("--out", required=True, help="one-row pose CSV")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fit and write the start pose."""
    from kctrack.commands.keypoint_inputs import (
        first_frame_with_two_cameras,
        open_keypoints,
        residual_summary,
    )
    from kctrack.fitting.start_pose import fit_start_pose
    from kctrack.io.calibration import read_calibration
    from kctrack.io.pose_table import PoseTable, write_pose_csv
    from kctrack.outputs import check_outputs

    check_outputs([args.out], [args.cameras, args.urdf, args.keypoint_map])
    body = load_body(args)
    rig = read_calibration(args.cameras)
    folders, kp = open_keypoints(args, body, rig)
    frame = first_frame_with_two_cameras(folders) if args.frame is None else args.frame
    fit = fit_start_pose(body, rig, kp, folders.detections(frame))
    table = PoseTable.from_configurations(body, [frame], [fit.q])
    write_pose_csv(args.out, body, table)
    camera = np.concatenate([np.full(len(r), k) for k, r in enumerate(fit.residuals)])
    summary = residual_summary(camera, np.concatenate(fit.residuals), rig)
    print(
        f"kctrack: start pose at image {frame} from {len(camera)} keypoints; residual median/90th "
        f"percentile per camera [px]: {summary}; wrote {args.out}"
    )
    return 0
