"""Track a sequence stored as the contract's files through the Python API.

Makes a sequence with the simulator if none is given, then loads the
calibration, observations and start pose, tracks frame by frame and prints
each frame's pixels, Gauss-Newton steps, residual and the standard deviation
of two joints from the paper's covariance.

    python examples/track_files.py [--urdf human] [--seq DIR] [--frames 10]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from kctrack import Body, read_calibration, read_pose_csv
from kctrack.data import body_urdf
from kctrack.io.observations import read_observations
from kctrack.simulate.sequence import SimulationSettings, simulate, write_simulation
from kctrack.tracking.tracker import Tracker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--urdf", default="human")
    parser.add_argument("--seq", help="folder with calibration.toml, observations.npz, start.csv")
    parser.add_argument("--frames", type=int, default=10)
    args = parser.parse_args()

    body = Body.from_urdf(body_urdf(args.urdf))
    with tempfile.TemporaryDirectory() as tmp:
        seq = Path(args.seq) if args.seq else Path(tmp)
        if not args.seq:
            sim = simulate(body, SimulationSettings(frames=args.frames, noise=0.3, seed=5))
            write_simulation(seq, body, sim)
        rig = read_calibration(seq / "calibration.toml")
        obs = read_observations(seq / "observations.npz", rig)
        start = read_pose_csv(seq / "start.csv", body)
        tracker = Tracker(body, rig, start.configuration(body, 0))
        shown = body.joint_names[:2]
        for f in range(int(start.frames[0]), obs.last_frame + 1):
            rows = obs.rows(f)
            r = tracker.step(f, obs.uv[rows], obs.duv[rows], obs.camera[rows], obs.weight[rows])
            idx = [body.coordinate(n).idx_v for n in shown]
            sd = np.degrees(np.sqrt(r.covariance[idx, idx]))
            print(
                f"frame {f + 1:3d}: {r.n_used:5d} pixels, {r.iterations} steps, residual "
                f"{r.residual_median:.3f} px, sd "
                + ", ".join(f"{n} {s:.4f} deg" for n, s in zip(shown, sd, strict=True))
            )


if __name__ == "__main__":
    main()
