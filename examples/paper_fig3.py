"""Reproduce the paper's Fig. 3: the iterative tracker with Gaussian noise on the displacements.

Noise at the paper's ratio: sigma = 0.18 of the mean displacement (0.0006
against 0.0034 in the paper's normalised image units). Panels: (a) base
velocity, (b) base angular velocity, (c) chain angles, estimated against
true, each with the one-sigma band of the paper's covariance R. Velocities
are each frame's step over dt, in the world frame, with the step's
covariance; the chain-angle band accumulates the steps' variances (the
per-frame errors being independent).

    python examples/paper_fig3.py --out figures/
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
from kctrack.simulate.observe import observe
from kctrack.simulate.sequence import paper_settings, simulate
from kctrack.tracking.tracker import Tracker

RATIO = 0.0006 / 0.0034  # the paper's noise to mean displacement


def world_twist(body: Body, q: np.ndarray, step: np.ndarray, cov: np.ndarray, dt: float):
    """Base linear and angular velocity in the world, and their standard deviations."""
    R = pin.XYZQUATToSE3(q[:7]).rotation
    out = []
    for block in (slice(0, 3), slice(3, 6)):
        out.append(R @ step[block] / dt)
        out.append(np.sqrt(np.maximum(np.diag(R @ cov[block, block] @ R.T), 0)) / dt)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="figures", help="folder for the PNG")
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=2)
    args = parser.parse_args()
    dt = 1.0 / args.fps

    body = Body.from_urdf(bundled_urdf("paper_chain"))
    settings = paper_settings(args.frames, args.fps, args.seed)
    sim = simulate(body, settings)
    mean_disp = float(np.mean(np.linalg.norm(sim.observations.duv, axis=1)))
    sigma = RATIO * mean_disp
    obs = observe(
        body,
        sim.rig,
        sim.qs,
        np.random.default_rng(args.seed + 100),
        stride=settings.stride,
        noise=sigma,
    )
    tracker = Tracker(body, sim.rig, sim.qs[0])
    rec = {k: [] for k in ("v", "v_sd", "w", "w_sd", "v_true", "w_true", "theta", "theta_var")}
    var = np.zeros(len(body.joint_names))
    q_prev = sim.qs[0]
    for f in range(args.frames):
        rows = obs.rows(f)
        r = tracker.step(f, obs.uv[rows], obs.duv[rows], obs.camera[rows])
        step = pin.difference(body.model, q_prev, r.q)
        v, v_sd, w, w_sd = world_twist(body, q_prev, step, r.covariance, dt)
        true_step = pin.difference(body.model, sim.qs[f], sim.qs[f + 1])
        v_t, _, w_t, _ = world_twist(body, sim.qs[f], true_step, np.zeros_like(r.covariance), dt)
        var = var + np.array([r.covariance[c.idx_v, c.idx_v] for c in body.coordinates])
        for key, val in zip(
            rec, (v, v_sd, w, w_sd, v_t, w_t, body.joint_values(r.q), var.copy()), strict=True
        ):
            rec[key].append(val)
        q_prev = r.q
    rec = {k: np.array(v) for k, v in rec.items()}
    truth_theta = np.array([body.joint_values(q) for q in sim.qs[1:]])
    t = np.arange(1, args.frames + 1) * dt

    fig, axes = plt.subplots(3, 1, figsize=(10, 10), sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (est, sd, true, title, unit) in zip(
        axes[:2],
        (
            (rec["v"], rec["v_sd"], rec["v_true"], "(a) base velocity", "[m/s]"),
            (rec["w"], rec["w_sd"], rec["w_true"], "(b) base angular velocity", "[rad/s]"),
        ),
        strict=True,
    ):
        for k, axis in enumerate("xyz"):
            c = colors[k]
            ax.plot(t, true[:, k], color=c, lw=2.5, alpha=0.4)
            ax.plot(t, est[:, k], color=c, lw=1, label=f"{axis}: estimated (thin), true (wide)")
            ax.fill_between(t, est[:, k] - sd[:, k], est[:, k] + sd[:, k], color=c, alpha=0.2)
        ax.set(title=title, ylabel=unit)
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(alpha=0.3)
    ax = axes[2]
    for k in range(len(body.joint_names)):
        c = colors[k % len(colors)]
        est, sd = np.degrees(rec["theta"][:, k]), np.degrees(np.sqrt(rec["theta_var"][:, k]))
        ax.plot(t, np.degrees(truth_theta[:, k]), color=c, lw=2.5, alpha=0.4)
        ax.plot(t, est, color=c, lw=1, label=body.joint_names[k])
        ax.fill_between(t, est - sd, est + sd, color=c, alpha=0.2)
    ax.set(title="(c) chain angles (band: accumulated 1-sigma)", ylabel="[deg]", xlabel="time [s]")
    ax.legend(fontsize=7, ncol=4, loc="upper right")
    ax.grid(alpha=0.3)
    fig.suptitle(
        f"Paper Fig. 3: iterative tracker, noise sigma = {sigma:.3f} px = "
        f"{RATIO:.2f} x mean displacement {mean_disp:.2f} px; bands: 1 sigma of R"
    )
    path = save_figure(fig, args.out, "paper_fig3.png")

    def coverage(est, sd, true):
        return float(np.mean(np.abs(est - true) <= sd))

    err_theta = np.degrees(np.abs(rec["theta"] - truth_theta))
    print(f"noise sigma {sigma:.3f} px, mean displacement {mean_disp:.2f} px")
    print(
        f"base velocity: RMS error {np.sqrt(np.mean((rec['v'] - rec['v_true']) ** 2)):.4f} m/s, "
        f"1-sigma coverage {coverage(rec['v'], rec['v_sd'], rec['v_true']):.2f}"
    )
    print(
        f"base angular velocity: RMS error "
        f"{np.sqrt(np.mean((rec['w'] - rec['w_true']) ** 2)):.4f} rad/s, 1-sigma coverage "
        f"{coverage(rec['w'], rec['w_sd'], rec['w_true']):.2f}"
    )
    print(
        f"chain angles: RMS error {np.sqrt(np.mean(err_theta**2)):.3f} deg, final "
        f"{np.sqrt(np.mean(err_theta[-1] ** 2)):.3f} deg, 1-sigma coverage "
        f"{coverage(rec['theta'], np.sqrt(rec['theta_var']), truth_theta):.2f}"
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
