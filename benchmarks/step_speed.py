"""Per-frame step time: kctrack's tracker against scipy.optimize.least_squares on the same frame.

Case (issue 3): example-robot-data's 42-DoF human, 3 cameras (640x480,
f = 800 px, 3 m away), about 8,000 surface pixels per frame, 30 fps.
Times, on one core, the whole ``Tracker.step`` (ray-cast association plus
the iterative proxsuite QPs), and for the same frames the alternative a
user would otherwise pick: ``scipy.optimize.least_squares`` (method trf,
joint limits as bounds, a finite-difference or the analytic Jacobian) minimising the same
reprojection residuals of the same associated points, started from the last
pose and from the tracker's own constant-velocity start. Each frame's time
is the fastest of ``--repeats`` passes for both contenders (each pass times
both, so that the machine's slow spells hit both); the ratio compares the
same frames.

    python benchmarks/step_speed.py [--frames 30] [--scipy-frames 6] [--repeats 3]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, for both contenders

import argparse  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from human_case import human_case  # noqa: E402  (benchmarks/, the script's folder)
from scipy.optimize import least_squares  # noqa: E402

from kctrack.motion.fused_kernels import PackedRig, residuals_and_blocks  # noqa: E402
from kctrack.motion.pixel_jacobian import pixel_jacobian  # noqa: E402
from kctrack.motion.point_velocity import placements_arrays, world_points  # noqa: E402
from kctrack.tracking.tracker import Tracker  # noqa: E402

#: (start, tolerances) of the scipy runs: from the last pose (what a plain per-frame solve
#: does) and from the tracker's own constant-velocity start
SCIPY_RUNS = {
    "last pose, default tolerances": ("last", {}),
    "constant-velocity start, default tolerances": ("predicted", {}),
    "constant-velocity start, tight (1e-10, x_scale='jac')": (
        "predicted",
        {"x_scale": "jac", "xtol": 1e-10, "ftol": 1e-10, "gtol": 1e-10},
    ),
    # what a numerical engineer would write: the same solver given the analytic Jacobian
    "constant-velocity start, analytic Jacobian (jac=)": ("predicted", {"jac": "analytic"}),
}


class AssociationTimer:
    """Wraps ``Tracker.associate``; ``last`` is the duration of the last call [s]."""

    def __init__(self, associate: Callable) -> None:
        self.associate = associate
        self.last = float("nan")

    def __call__(self, *args: object) -> tuple:
        t0 = time.perf_counter()
        out = self.associate(*args)
        self.last = time.perf_counter() - t0
        return out


def scipy_step(body, rig, q, x0, part, local, target, cams, settings):
    """Solve one frame with least_squares over the tangent step from ``x0`` (same residuals)."""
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

    settings = dict(settings)
    jac: str | Callable = settings.pop("jac", "2-point")
    if jac == "analytic":
        packed = PackedRig.from_rig(rig)

        def jac(delta):  # d residual / d delta = A(q + delta) dIntegrate/d delta
            qd = pin.integrate(body.model, q, delta)
            data = body.kinematics(qd)
            R, t = placements_arrays(body.part_placements(data=data))
            pts = residuals_and_blocks(R, t, part, local, cams, packed, target)
            A = pixel_jacobian(pts.B, part, body.part_jacobians(data))
            return A @ pin.dIntegrate(body.model, q, delta, pin.ARG1)

    res = least_squares(
        residual,
        np.clip(x0, lo, hi),
        bounds=(lo, hi),
        method="trf",
        jac=jac,
        **settings,
    )
    return pin.integrate(body.model, q, res.x), res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--scipy-frames", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    body, sim = human_case(args.frames)
    obs = sim.observations
    frames = range(1, 1 + args.scipy_frames)
    # per frame, the fastest of a few passes (timing noise only adds), for both contenders;
    # each pass times kctrack's sequence and then scipy's frames, so that a slow spell of
    # the machine hits both
    kc_times = np.full((args.repeats, args.frames), np.inf)
    assoc_times = np.full((args.repeats, args.frames), np.inf)  # the association inside the step
    s_times = {label: np.full((args.repeats, len(frames)), np.inf) for label in SCIPY_RUNS}
    s_err: dict[str, list[float]] = {label: [] for label in SCIPY_RUNS}
    for p in range(args.repeats):
        tracker = Tracker(body, sim.rig, sim.qs[0])
        tracker.associate = timer = AssociationTimer(tracker.associate)
        errors, pixels = [], []
        for f in range(args.frames):
            rows = obs.rows(f)
            t0 = time.perf_counter()
            r = tracker.step(f, obs.uv[rows], obs.duv[rows], obs.camera[rows], obs.weight[rows])
            kc_times[p, f] = time.perf_counter() - t0
            assoc_times[p, f] = timer.last
            pixels.append(r.n_used)
            errors.append(np.abs(body.joint_values(r.q) - body.joint_values(sim.qs[f + 1])).max())
        del tracker.associate  # the scipy runs use the plain method
        for label, (start, settings) in SCIPY_RUNS.items():
            for j, f in enumerate(frames):
                rows = obs.rows(f)
                q = sim.qs[f]
                x0 = np.zeros(body.nv)
                if start == "predicted":  # the tracker's start: the last step repeated
                    x0 = pin.difference(body.model, sim.qs[f - 1], q)
                t0 = time.perf_counter()
                hit, part, local = tracker.associate(q, obs.uv[rows], obs.camera[rows])
                order = np.argsort(part, kind="stable")  # world_points: one product per part
                hit, part, local = hit[order], part[order], local[order]
                uv, duv = obs.uv[rows][hit], obs.duv[rows][hit]
                cams = obs.camera[rows][hit]
                q_est, _ = scipy_step(body, sim.rig, q, x0, part, local, uv + duv, cams, settings)
                s_times[label][p, j] = time.perf_counter() - t0
                s_err[label].append(
                    np.abs(body.joint_values(q_est) - body.joint_values(sim.qs[f + 1])).max()
                )
    per_frame = kc_times.min(axis=0)[1:]  # frame 0 has no velocity prediction yet
    kc = np.median(per_frame) * 1e3
    print(
        f"kctrack  Tracker.step: median {kc:.1f} ms/frame over frames 1-{args.frames - 1} "
        f"(fastest of {args.repeats} passes per frame; pass medians "
        f"{', '.join(f'{1e3 * np.median(m[1:]):.1f}' for m in kc_times)}), "
        f"{int(np.median(pixels))} pixels/frame, worst joint error "
        f"{np.degrees(max(errors)):.2e} deg"
    )
    fastest = kc_times[:, 1:].argmin(axis=0)  # the association's share in each fastest pass
    assoc = np.median(assoc_times[fastest, np.arange(1, args.frames)]) * 1e3
    print(f"  of which association (ray casting): median {assoc:.1f} ms, the rest Gauss-Newton")
    kc_same = np.median(kc_times.min(axis=0)[list(frames)]) * 1e3
    print(
        f"kctrack on the frames scipy solves ({frames.start}-{frames.stop - 1}): {kc_same:.1f} ms"
    )
    for label in SCIPY_RUNS:
        sp = np.median(s_times[label].min(axis=0)) * 1e3
        print(
            f"scipy least_squares (trf, bounds, same association; {label}): "
            f"median {sp:.0f} ms/frame over frames {frames.start}-{frames.stop - 1}, "
            f"worst joint error {np.degrees(max(s_err[label])):.2e} deg; "
            f"ratio scipy / kctrack {sp / kc_same:.0f}x"
        )


if __name__ == "__main__":
    main()
