"""Root-first against simultaneous solving (the paper's remark on convergence speed).

The paper notes that estimating the parameters sequentially from the root of
the chain outward converges faster. Both orders run on the same sequences:
the paper chain and the bundled human, exact and noisy displacements; this
prints Gauss-Newton steps per frame, time per frame and the final accuracy.

    python examples/root_first.py [--frames 30]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from kctrack import Body
from kctrack.data import bundled_urdf
from kctrack.simulate.sequence import SimulationSettings, simulate
from kctrack.tracking.options import TrackerOptions
from kctrack.tracking.tracker import Tracker


def run(body, sim, order):
    tracker = Tracker(body, sim.rig, sim.qs[0], TrackerOptions(order=order))
    obs = sim.observations
    steps, errs = [], []
    t0 = time.perf_counter()
    for f in range(len(sim.qs) - 1):
        rows = obs.rows(f)
        r = tracker.step(f, obs.uv[rows], obs.duv[rows], obs.camera[rows])
        steps.append(r.iterations)
        errs.append(np.abs(body.joint_values(r.q) - body.joint_values(sim.qs[f + 1])))
    ms = 1e3 * (time.perf_counter() - t0) / len(steps)
    errs = np.degrees(np.array(errs))
    return np.mean(steps), ms, np.sqrt(np.mean(errs**2)), errs.max()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30)
    args = parser.parse_args()
    print(
        f"{'body':<12} {'data':<10} {'order':<13} {'steps/frame':>11} {'ms/frame':>9} "
        f"{'RMS deg':>10} {'worst deg':>10}"
    )
    for name in ("paper_chain", "human"):
        body = Body.from_urdf(bundled_urdf(name))
        for label, noise in (("exact", 0.0), ("0.5 px", 0.5)):
            sim = simulate(body, SimulationSettings(frames=args.frames, noise=noise, seed=3))
            for order in ("simultaneous", "root-first"):
                steps, ms, rms, worst = run(body, sim, order)
                print(
                    f"{name:<12} {label:<10} {order:<13} {steps:11.2f} {ms:9.1f} "
                    f"{rms:10.2e} {worst:10.2e}"
                )


if __name__ == "__main__":
    main()
