"""Check the paper's error covariance R = H^-1 (sum a a^T r) H^-T by Monte Carlo.

One frame of the paper chain is tracked many times, each with a fresh draw
of Gaussian noise on the displacements. The empirical covariance of the
estimates is compared with R (per-parameter standard deviations), and the
fraction of true values inside the one-sigma band is counted (about 68 %
expected for a Gaussian estimate).

    python examples/covariance_check.py --out figures/ [--draws 300]
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from kctrack import Body
from kctrack.data import bundled_urdf
from kctrack.plots import save_figure
from kctrack.simulate.sequence import SimulationSettings, simulate
from kctrack.tracking.options import TrackerOptions
from kctrack.tracking.tracker import Tracker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="figures", help="folder for the PNG")
    parser.add_argument("--draws", type=int, default=300)
    parser.add_argument("--noise", type=float, default=0.5, help="[px] per axis")
    parser.add_argument("--loss", default="none", choices=["none", "cauchy", "huber"])
    args = parser.parse_args()

    body = Body.from_urdf(bundled_urdf("paper_chain"))
    sim = simulate(body, SimulationSettings(frames=1, stride=5.0, seed=8))
    obs = sim.observations
    rng = np.random.default_rng(0)
    steps, sds = [], []
    for _ in range(args.draws):
        tracker = Tracker(body, sim.rig, sim.qs[0], TrackerOptions(loss=args.loss))
        noisy = obs.duv + rng.normal(0.0, args.noise, obs.duv.shape)
        r = tracker.step(0, obs.uv, noisy, obs.camera)
        steps.append(pin.difference(body.model, sim.qs[1], r.q))  # estimate - truth
        sds.append(np.sqrt(np.diag(r.covariance)))
    steps, sds = np.array(steps), np.array(sds)
    empirical = steps.std(axis=0, ddof=1)
    predicted = sds.mean(axis=0)
    coverage = np.mean(np.abs(steps) <= sds, axis=0)
    names = body.tangent_names()

    print(f"{args.draws} noise draws of {args.noise} px on {len(obs.uv)} pixels, loss {args.loss}")
    print(
        f"{'parameter':>10} {'empirical sd':>14} {'predicted sd':>14} {'ratio':>7} {'in 1 sd':>8}"
    )
    for k, name in enumerate(names):
        print(
            f"{name:>10} {empirical[k]:14.3e} {predicted[k]:14.3e} "
            f"{empirical[k] / predicted[k]:7.3f} {coverage[k]:8.2f}"
        )
    print(
        f"overall 1-sigma coverage {coverage.mean():.3f} (68.3 % expected); "
        f"sd ratio empirical/predicted from {np.min(empirical / predicted):.2f} "
        f"to {np.max(empirical / predicted):.2f}"
    )

    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    x = np.arange(len(names))
    axes[0].bar(x - 0.2, empirical / predicted, 0.4, label="empirical sd / predicted sd")
    axes[0].bar(x + 0.2, coverage / 0.683, 0.4, label="coverage / 68.3 %")
    axes[0].axhline(1.0, color="k", lw=1)
    axes[0].set_xticks(x, names, rotation=60, fontsize=8)
    axes[0].set_ylim(0, 1.5)
    axes[0].legend(fontsize=8)
    axes[0].set_title("Monte Carlo against the paper's covariance R")
    k = names.index("j2_x")
    axes[1].hist(
        steps[:, k] / predicted[k],
        bins=30,
        density=True,
        alpha=0.6,
        label="j2_x error / predicted sd",
    )
    grid = np.linspace(-4, 4, 200)
    axes[1].plot(grid, np.exp(-(grid**2) / 2) / np.sqrt(2 * np.pi), "k", label="N(0, 1)")
    axes[1].legend(fontsize=8)
    axes[1].set_title("normalised error of one joint")
    path = save_figure(fig, args.out, "covariance_check.png")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
