"""Reproduce the paper's Fig. 2: iterative vs non-iterative tracking on noise-free data.

The paper's body (urdf/paper_chain.urdf: a base and three parts in one chain,
joints of 3, 2 and 2 DoF), three static cameras, exact pixel displacements.
The iterative tracker stays essentially exact; the linear (non-iterative)
one, taking displacements for velocities, drifts.

    python examples/paper_fig2.py --out figures/
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from kctrack import Body, PoseTable
from kctrack.data import bundled_urdf
from kctrack.evaluation import pose_errors
from kctrack.plots import save_figure
from kctrack.simulate.sequence import paper_settings, simulate
from kctrack.tracking.options import TrackerOptions
from kctrack.tracking.sequence import track_sequence


def rotation_vectors(table: PoseTable) -> np.ndarray:
    return np.array(
        [pin.log3(pin.Quaternion(b[3:]).normalized().toRotationMatrix()) for b in table.base]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="figures", help="folder for the PNG")
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=2)
    args = parser.parse_args()

    body = Body.from_urdf(bundled_urdf("paper_chain"))
    settings = paper_settings(args.frames, args.fps, args.seed)
    sim = simulate(body, settings)
    truth = PoseTable.from_configurations(body, range(len(sim.qs)), list(sim.qs))
    start = PoseTable(truth.frames[:1], truth.base[:1], truth.joints[:1])
    tracks = {
        method: track_sequence(
            body, sim.rig, sim.observations, start, TrackerOptions(method=method)
        ).table
        for method in ("iterative", "linear")
    }
    errors = {m: pose_errors(truth, t) for m, t in tracks.items()}

    t = truth.frames / args.fps
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5))
    style = {"iterative": dict(ls="--", color="tab:blue"), "linear": dict(ls=":", color="tab:red")}
    ax = axes[0, 0]
    for k in range(3):
        ax.plot(t, truth.base[:, k], color="0.6", lw=3, label="true" if k == 0 else None)
        for m, tab in tracks.items():
            ax.plot(t, tab.base[:, k], **style[m], label=m if k == 0 else None)
    ax.set(title="(a) base position", ylabel="[m]")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    rv_true = rotation_vectors(truth)
    for k in range(3):
        ax.plot(t, rv_true[:, k], color="0.6", lw=3)
        for m, tab in tracks.items():
            ax.plot(t, rotation_vectors(tab)[:, k], **style[m])
    ax.set(title="(b) base orientation (rotation vector)", ylabel="[rad]")
    ax = axes[1, 0]
    for k in range(len(body.joint_names)):
        ax.plot(t, np.degrees(truth.joints[:, k]), color="0.6", lw=3)
        for m, tab in tracks.items():
            ax.plot(t, np.degrees(tab.joints[:, k]), **style[m])
    ax.set(title="(c) chain angles (7 joints)", ylabel="[deg]", xlabel="time [s]")
    ax = axes[1, 1]
    for label, m in (("Error1 (iterative)", "iterative"), ("Error2 (linear)", "linear")):
        e = errors[m]
        rms = np.degrees(np.sqrt(np.mean(e.joints**2, axis=1)))
        ax.semilogy(
            e.frames / args.fps,
            np.maximum(rms, 1e-8),
            color=style[m]["color"],
            label=f"{label}: joint RMS [deg]",
        )
        ax.semilogy(
            e.frames / args.fps,
            np.maximum(1e3 * e.base_position, 1e-8),
            color=style[m]["color"],
            ls="--",
            label=f"{label}: base position [mm]",
        )
    ax.set(title="(d) tracking error", xlabel="time [s]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    for a in axes.ravel()[:3]:
        a.grid(alpha=0.3)
    fig.suptitle(
        f"Paper Fig. 2: paper chain, 3 cameras, exact displacements, "
        f"{args.frames} frames at {args.fps:g} fps (grey: true)"
    )
    path = save_figure(fig, args.out, "paper_fig2.png")
    for m, e in errors.items():
        print(
            f"{m:>9}: final joint RMS {np.degrees(np.sqrt(np.mean(e.joints[-1] ** 2))):.2e} deg, "
            f"worst over the run {np.degrees(e.joint_worst):.2e} deg, final base position "
            f"error {1e3 * e.base_position[-1]:.2e} mm"
        )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
