"""``kctrack simulate``: a synthetic sequence as kctrack's files (contract sections 1-3)."""

from __future__ import annotations

import argparse

from kctrack.commands.common import body_args, load_body


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``simulate``."""
    p = sub.add_parser(
        "simulate",
        help="a synthetic sequence from any URDF: calibration, displacements, true poses",
    )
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``kctrack simulate``: a synthetic sequence as the contract's files."""
    from kctrack.exceptions import KctrackError
    from kctrack.io.calibration import read_calibration
    from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation

    if len(args.distortion) not in (4, 5):
        raise KctrackError("--distortion takes 4 or 5 values (k1 k2 p1 p2 [k3])")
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
        f"kctrack: simulated {settings.frames + 1} images ({settings.frames} steps between them) "
        f"at {settings.fps:g} fps, {len(sim.rig)} cameras, {per_frame:.0f} pixels per step; wrote "
        + ", ".join(str(p) for p in paths.values())
    )
    return 0
