"""``kctrack flow``: the observation table from images or videos (OpenCV optical flow)."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from kctrack.exceptions import KctrackError
from kctrack.settings import FINEST_SCALE, SMOOTHNESS


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``flow``."""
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``kctrack flow``: the observation table from images or videos (OpenCV optical flow)."""
    from kctrack.image_flow import observations_from_images
    from kctrack.io.calibration import read_calibration
    from kctrack.io.observations import write_observations
    from kctrack.outputs import check_outputs

    rig = read_calibration(args.cameras)
    sources = {}
    for item in args.input:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise KctrackError(f"--input takes CAMERA=PATH, got {item!r}")
        rig.index(name)  # unknown camera names fail here, with the known ones
        if name in sources:
            raise KctrackError(f"--input: camera {name!r} is given twice")
        sources[name] = path
    check_outputs([args.out], [args.cameras, *sources.values()])
    show, tty = not args.quiet, sys.stderr.isatty()

    def progress(name: str, image: int) -> None:
        if tty:
            sys.stderr.write(f"\rkctrack: flow: camera {name}, image {image}   ")
        elif image % 50 == 0:  # plain lines when stderr is a file or a pipe
            sys.stderr.write(f"kctrack: flow: camera {name}, image {image}\n")
        sys.stderr.flush()

    obs = observations_from_images(
        rig,
        sources,
        args.stride,
        args.max_fb_error,
        progress if show else None,
        finest_scale=args.finest_scale,
        smoothness=args.smoothness,
    )
    if show and tty:
        sys.stderr.write("\n")
    write_observations(args.out, obs)
    frames = obs.last_frame + 1
    print(
        f"kctrack: {len(obs)} flow vectors over {frames + 1} images ({frames} pairs) and "
        f"{len(sources)} "
        f"camera(s), median weight {np.median(obs.weight):.2f}; wrote {args.out}"
    )
    return 0
