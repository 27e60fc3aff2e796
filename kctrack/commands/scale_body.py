"""``kctrack scale``: the subject's segment lengths fitted to a trial's keypoints."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from kctrack.commands.common import body_args, load_body
from kctrack.commands.keypoint_inputs import add_keypoint_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``scale``."""
    p = sub.add_parser("scale", help="fit the subject's segment lengths, write a scaled URDF")
    body_args(p)
    p.add_argument("--cameras", required=True, help="calibration TOML")
    add_keypoint_args(p, required=True)
    p.add_argument("--images", type=int, default=10, help="images of the trial to fit (spread)")
    p.add_argument("--out", required=True, help="the scaled URDF")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fit, report and write."""
    from kctrack.body.body import Body
    from kctrack.commands.keypoint_inputs import open_keypoints
    from kctrack.exceptions import InputError
    from kctrack.fitting.landmarks import fitted_map
    from kctrack.fitting.scale import fit_scale
    from kctrack.io.calibration import read_calibration
    from kctrack.io.keypoint_map_toml import write_keypoint_map
    from kctrack.io.scaled_urdf import write_scaled_urdf
    from kctrack.outputs import check_outputs

    keypoints_out = Path(args.out).with_suffix(".keypoints.toml")
    check_outputs([args.out, keypoints_out], [args.cameras, args.urdf, args.keypoint_map])
    body = load_body(args)
    source = Path(body.urdf_path)
    out = Path(args.out)
    if out.resolve() == source.resolve():
        raise InputError("--out would overwrite the input URDF", out)
    rig = read_calibration(args.cameras)
    folders, kp = open_keypoints(args, body, rig)
    usable = [f for f in folders.frames if folders.cameras_with_detections(f) >= 2]
    if not usable:
        raise InputError("no image has keypoints in two cameras", args.keypoints)
    step = max(1, len(usable) // max(args.images, 1))
    chosen = usable[::step][: args.images]
    fit = fit_scale(body, rig, kp, {f: folders.detections(f) for f in chosen})
    write_scaled_urdf(source, out, *fit.scaling.urdf_factors(body, fit.factors))
    try:  # the offsets read in the written subject's frames; both files or neither
        write_keypoint_map(keypoints_out, fitted_map(Body.from_urdf(out), fit.keypoints))
    except BaseException:
        out.unlink(missing_ok=True)
        raise
    print(
        f"kctrack: segment lengths fitted to {len(chosen)} image(s), median keypoint residual "
        f"{fit.residual_median:.1f} px:",
        file=sys.stderr,
    )
    for name, link, before, after, _, std in fit.segments():
        print(
            f"  {f'{link} ({name})':<36} {before * 1e3:7.1f} -> {after * 1e3:7.1f} mm "
            f"(x{after / before:.3f} +- {std:.3f})",
            file=sys.stderr,
        )
    print(
        f"kctrack: wrote {out} and {keypoints_out} (the subject's keypoints on its segments, "
        "for --keypoint-map)"
    )
    return 0
