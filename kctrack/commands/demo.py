"""``kctrack demo``: simulate the bundled human, track it both ways, plot; then ``run`` a trial.

1. The paper's case: exact pixel displacements of a simulated motion,
   tracked by the iterative and the linear estimators, errors plotted.
2. The main job: a Pose2Sim-style trial rendered from another motion
   (:mod:`kctrack.simulate.trial`: image folders, blur, noise, a HALPE_26
   detector's JSON, the calibration one level up) goes through ``kctrack
   run``, which scales the body, fits the start, measures DIS flow, fuses it
   with the keypoints and writes every output of contract section 7.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from kctrack.body.body import Body


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``demo``."""
    p = sub.add_parser("demo", help="simulate, track (iterative and linear) and plot")
    p.add_argument("--body", default="human", help="bundled body or example-robot-data name")
    p.add_argument("--frames", type=int, default=60, help="steps of the simulated sequence")
    p.add_argument("--seed", type=int, default=0, help="random seed of the motion and noise")
    p.add_argument(
        "--trial-frames",
        type=int,
        default=30,
        help="images of the rendered trial given to kctrack run (0: skip that part)",
    )
    p.add_argument("--out", default="kctrack_demo", help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``kctrack demo`` (module docstring)."""
    from kctrack.body.body import Body
    from kctrack.data import body_urdf
    from kctrack.evaluation import pose_errors
    from kctrack.io.pose_table import read_pose_csv, write_pose_csv
    from kctrack.plots import plot_tracking
    from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation
    from kctrack.tracking.options import TrackerOptions
    from kctrack.tracking.sequence import track_sequence

    out = Path(args.out)
    body = Body.from_urdf(body_urdf(args.body))
    print(f"kctrack demo: body {args.body} ({body.nv} motion parameters, {len(body.parts)} parts)")
    settings = SimulationSettings(frames=args.frames, fps=30.0, seed=args.seed)
    sim = simulate(body, settings)
    paths = write_simulation(out, body, sim)
    print(
        f"simulated {args.frames + 1} images, 3 cameras, "
        f"{len(sim.observations) / args.frames:.0f} pixels per step -> {out}"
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
    if args.trial_frames > 0:
        run_rendered_trial(body, args.body, out / "trial", args.trial_frames, args.seed)
    return 0


def run_rendered_trial(body: Body, name: str, out: Path, frames: int, seed: int) -> None:
    """Part 2 of the module docstring, under ``out``: the trial and ``run``'s outputs."""
    import tomli_w

    from kctrack.body.body import Body
    from kctrack.commands.common import Progress
    from kctrack.evaluation import keypoint_distances
    from kctrack.exceptions import KctrackError
    from kctrack.io.calibration import write_calibration
    from kctrack.io.pose_table import PoseTable, read_pose_csv
    from kctrack.keypoints.keypoint_map import named_map
    from kctrack.simulate.rig import on_the_floor
    from kctrack.simulate.sequence import SimulationSettings, simulate
    from kctrack.simulate.trial import write_rendered_trial
    from kctrack.trial.run import RunSettings, run_trial

    skeleton = "HALPE_26"
    try:
        kp = named_map(skeleton, body).on_body(body)
    except KctrackError:
        print(f"{name} has no bundled {skeleton} keypoint map: no trial to run")
        return
    # portrait images, as people are filmed: the whole body (1.7 m, 3 m away) in view
    settings = SimulationSettings(
        frames=frames, fps=30.0, seed=seed + 1, amplitude=0.2, size=(480.0, 640.0)
    )
    sim = simulate(body, settings)
    qs, rig = on_the_floor(body, sim.qs, sim.rig)  # the calibration's z = 0 on the floor
    write_calibration(out / "session" / "calibration" / "calibration.toml", rig)
    config = {"project": {"frame_rate": settings.fps}, "pose": {"pose_model": skeleton}}
    (out / "session" / "Config.toml").write_text(tomli_w.dumps(config))  # as Pose2Sim's
    rng = np.random.default_rng(seed)
    trial = write_rendered_trial(out / "session" / "trial", body, qs, rig, skeleton, rng)
    print(f"rendered {len(rig)} x {len(qs)} images and {skeleton} keypoints -> {trial}")
    results = out / "run"
    figures = run_trial(trial, results, RunSettings(urdf=name), Progress(True))
    model = Body.from_urdf(results / "subject.urdf")
    table = read_pose_csv(results / "poses.csv", model)
    truth = PoseTable.from_configurations(body, range(len(qs)), list(qs))
    kp_model = named_map(skeleton, model).on_body(model)
    errors = keypoint_distances(table, model, kp_model, truth, body, kp)
    print(
        f"kctrack run: {figures['frames']} images, keypoints {1e3 * np.mean(errors):.1f} mm from "
        f"the truth (mean), wrote {results}/"
        "{poses.csv, keypoints.trc, angles.mot, body.bvh, viewer.html, report.png, overlay/}"
    )
