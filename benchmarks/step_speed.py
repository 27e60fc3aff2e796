"""Per-frame step time: kctrack's tracker against scipy.optimize.least_squares on the same frame.

Case (issue 3): example-robot-data's 42-DoF human, 3 cameras (640x480,
f = 800 px, 3 m away), about 8,000 surface pixels per frame, 30 fps.
Times, on one core, the whole ``Tracker.step`` (ray-cast association plus
the iterative proxsuite QPs), and for the same frames the alternative a
user would otherwise pick: ``scipy.optimize.least_squares`` (method trf,
joint limits as bounds, finite-difference Jacobian) minimising the same
reprojection residuals of the same associated points.

    python benchmarks/step_speed.py [--frames 30] [--scipy-frames 3]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, for both contenders

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

from kctrack import Body  # noqa: E402
from kctrack.data import body_urdf  # noqa: E402
from kctrack.motion.point_velocity import placements_arrays, world_points  # noqa: E402
from kctrack.simulate.sequence import SimulationSettings, simulate  # noqa: E402
from kctrack.tracking.tracker import Tracker  # noqa: E402

SCIPY_SETTINGS = {
    "default tolerances": {},
    "tight (1e-10, x_scale='jac')": {"x_scale": "jac", "xtol": 1e-10, "ftol": 1e-10, "gtol": 1e-10},
}


def scipy_step(body, rig, q, part, local, target, cams, settings):
    """Solve one frame with least_squares over the tangent step (same residuals)."""
    lo, hi = body.limit_gaps(q)
    lo, hi = np.minimum(lo, -1e-12), np.maximum(hi, 1e-12)  # scipy wants lower < upper

    def residual(delta):
        qd = pin.integrate(body.model, q, delta)
        X = world_points(*placements_arrays(body.part_placements(qd)), part, local)
        out = np.empty_like(target)
        for k, cam in enumerate(rig):
            sel = cams == k
            out[sel] = cam.project(X[sel]) - target[sel]
        return out.ravel()

    res = least_squares(
        residual,
        np.zeros(body.nv),
        bounds=(lo, hi),
        method="trf",
        jac="2-point",
        **settings,
    )
    return pin.integrate(body.model, q, res.x), res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--scipy-frames", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    body = Body.from_urdf(body_urdf("erd_human"))
    sim = simulate(body, SimulationSettings(frames=args.frames, stride=3.2, seed=0))
    obs = sim.observations
    medians = []
    for _ in range(args.repeats):  # the best of a few passes: timing noise only adds
        tracker = Tracker(body, sim.rig, sim.qs[0])
        times, errors, pixels = [], [], []
        for f in range(args.frames):
            rows = obs.rows(f)
            t0 = time.perf_counter()
            r = tracker.step(f, obs.uv[rows], obs.duv[rows], obs.camera[rows], obs.weight[rows])
            times.append(time.perf_counter() - t0)
            pixels.append(r.n_used)
            errors.append(np.abs(body.joint_values(r.q) - body.joint_values(sim.qs[f + 1])).max())
        medians.append(np.median(times[1:]))  # frame 0 has no velocity prediction yet
    kc = min(medians) * 1e3  # frame 0 has no velocity prediction yet
    print(
        f"kctrack  Tracker.step: median {kc:.1f} ms/frame (best of {args.repeats} passes; "
        f"medians {', '.join(f'{1e3 * m:.1f}' for m in medians)}) over {args.frames} frames, "
        f"{int(np.median(pixels))} pixels/frame, worst joint error "
        f"{np.degrees(max(errors)):.2e} deg"
    )

    for label, settings in SCIPY_SETTINGS.items():
        s_times, s_err = [], []
        for f in range(1, 1 + args.scipy_frames):
            rows = obs.rows(f)
            q = sim.qs[f]
            t0 = time.perf_counter()
            hit, part, local = tracker.associate(q, obs.uv[rows], obs.camera[rows])
            order = np.argsort(part, kind="stable")
            hit, part, local = hit[order], part[order], local[order]
            uv, duv = obs.uv[rows][hit], obs.duv[rows][hit]
            cams = obs.camera[rows][hit]
            q_est, _ = scipy_step(body, sim.rig, q, part, local, uv + duv, cams, settings)
            s_times.append(time.perf_counter() - t0)
            s_err.append(np.abs(body.joint_values(q_est) - body.joint_values(sim.qs[f + 1])).max())
        sp = np.median(s_times) * 1e3
        print(
            f"scipy least_squares (trf, bounds, 2-point FD Jacobian, {label}, same association): "
            f"median {sp:.0f} ms/frame over {args.scipy_frames} frames, worst joint error "
            f"{np.degrees(max(s_err)):.2e} deg; ratio scipy / kctrack {sp / kc:.0f}x"
        )


if __name__ == "__main__":
    main()
