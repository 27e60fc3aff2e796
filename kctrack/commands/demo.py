"""``kctrack demo``: simulate the bundled human, track it both ways, plot."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``demo``."""
    p = sub.add_parser("demo", help="simulate, track (iterative and linear) and plot")
    p.add_argument("--body", default="human", help="bundled body or example-robot-data name")
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="kctrack_demo", help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``kctrack demo``: simulate the bundled human, track it both ways, plot."""
    from kctrack.body.body import Body
    from kctrack.data import body_urdf
    from kctrack.evaluation import pose_errors
    from kctrack.io.pose_table import read_pose_csv, write_pose_csv
    from kctrack.plots import plot_tracking
    from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation
    from kctrack.tracking.sequence import track_sequence
    from kctrack.tracking.tracker import TrackerOptions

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
