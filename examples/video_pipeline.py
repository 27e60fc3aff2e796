"""From images to poses: render a moving body, measure optical flow, track.

The whole pipeline a user runs on their own videos, on synthetic images so
the truth is known: the bundled human moves, three cameras "film" it (ray
cast, textured body on a textured static background), ``kctrack flow``
turns the image folders into the observation table (OpenCV DIS optical
flow), and ``kctrack track`` recovers the motion. Prints the errors and
writes a figure.

    python examples/video_pipeline.py --out figures/ [--frames 15]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from kctrack import Body, read_pose_csv
from kctrack.association import RayCaster
from kctrack.cli import main as kctrack
from kctrack.data import bundled_urdf
from kctrack.evaluation import pose_errors
from kctrack.io.observations import read_observations
from kctrack.plots import plot_tracking
from kctrack.simulate.observe import displaced_pixels
from kctrack.simulate.render import render
from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation


def flow_errors(caster: RayCaster, sim, obs) -> np.ndarray:
    """|measured - true| displacement [px] of every flow vector whose pixel sees the body."""
    out = []
    for f in range(obs.last_frame + 1):
        r = obs.rows(f)
        rows, uv1 = displaced_pixels(
            caster, sim.rig, sim.qs[f], sim.qs[f + 1], obs.camera[r], obs.uv[r]
        )
        out.append(np.linalg.norm(obs.duv[r][rows] - (uv1 - obs.uv[r][rows]), axis=1))
    return np.concatenate(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="figures", help="folder for the PNG")
    parser.add_argument("--frames", type=int, default=15)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()

    body = Body.from_urdf(bundled_urdf("human"))
    sim = simulate(body, SimulationSettings(frames=args.frames, stride=50.0, seed=args.seed))
    caster = RayCaster(body)
    with tempfile.TemporaryDirectory() as tmp:
        seq = Path(tmp)
        paths = write_simulation(seq, body, sim)  # calibration, truth and start pose
        inputs = []
        for k, cam in enumerate(sim.rig):
            folder = seq / "images" / cam.name
            folder.mkdir(parents=True)
            for f, q in enumerate(sim.qs):
                cv2.imwrite(str(folder / f"{f:04d}.png"), render(caster, body, q, sim.rig, k))
            inputs += ["--input", f"{cam.name}={folder}"]
        print(f"rendered {len(sim.qs)} images from each of {len(sim.rig)} cameras")
        flow = seq / "flow.npz"
        assert (
            kctrack(
                [
                    "flow",
                    "--cameras",
                    str(paths["calibration"]),
                    *inputs,
                    "--out",
                    str(flow),
                    "--quiet",
                ]
            )
            == 0
        )
        errors = flow_errors(caster, sim, read_observations(flow, sim.rig))
        print(
            f"optical flow on the body against the true displacements: median error "
            f"{np.median(errors):.3f} px, 90th percentile {np.percentile(errors, 90):.3f} px "
            f"({len(errors)} vectors)"
        )
        poses = seq / "poses.csv"
        assert (
            kctrack(
                [
                    "track",
                    "--urdf",
                    str(bundled_urdf("human")),
                    "--cameras",
                    str(paths["calibration"]),
                    "--observations",
                    str(flow),
                    "--initial",
                    str(paths["start"]),
                    "--out",
                    str(poses),
                    "--quiet",
                ]
            )
            == 0
        )
        truth = read_pose_csv(paths["truth"], body)
        est = read_pose_csv(poses, body)
    err = pose_errors(truth, est)
    print(
        f"tracked from optical flow: joint RMS {err.joint_rms * 57.29578:.3f} deg, worst "
        f"{err.joint_worst * 57.29578:.3f} deg, base position max "
        f"{1e3 * err.base_position.max():.2f} mm over {len(err.frames) - 1} frames"
    )
    path = plot_tracking(
        Path(args.out) / "video_pipeline.png",
        body.joint_names,
        truth,
        {"from optical flow": est},
        title="kctrack: rendered images -> kctrack flow -> kctrack track",
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
