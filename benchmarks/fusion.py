"""Keypoints fused with displacements: accuracy, drift, jitter, start pose, subject size, speed.

example-robot-data's human standing upright, 3 cameras on a 3.5 m ring
(640x480, f = 800 px), 30 fps, 0.5 px noise on the displacements;
detections of a whole-body detector (COCO-WholeBody: joint centres, face,
feet and two knuckles per hand) with 3 px noise, 10 % missing, 2 % junk
anywhere in the image and a second person in view. "Joint-centre error" is
the mean 3D distance between the map's points on the true and on the
estimated body [mm].

1. From the true start pose: flow only (the paper's estimator with the
   motion prior), keypoints only (each frame fitted to its detections,
   no prior) and fused; error over all frames and the first and last 100
   (their ratio: drift), joint-angle RMS and the mean second difference of
   the joint centres (jitter; the truth's own is printed).
2. Speed: a flow-only and a fused tracker stepped in turn on the same
   frames, each step timed; the ratio of their median step times (the
   machine's speed drifts, so both are timed side by side).
3. ``init`` at random headings and places: the single-image fit's error,
   then fused tracking from the first image's fit.
4. ``scale``: a subject whose segments differ from the model by up to
   +-10 %; tracking from ``init`` with the unscaled and the fitted model.

    python benchmarks/fusion.py [--frames 300] [--seed 0] [--plot docs/fusion.png]
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from kctrack import Body, PoseTable, TrackerOptions, track_sequence
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors
from kctrack.fitting.scale import BodyScaling, fit_scale
from kctrack.fitting.start_pose import fit_start_pose
from kctrack.io.openpose import KeypointFolders
from kctrack.io.scaled_urdf import write_scaled_urdf
from kctrack.keypoints.keypoint_map import BodyKeypoints, named_map
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections, write_detections
from kctrack.simulate.motion import smooth_motion
from kctrack.simulate.observe import observe
from kctrack.simulate.rig import ring_rig
from kctrack.tracking.tracker import Tracker


def upright(body: Body, rng: np.random.Generator | None = None) -> np.ndarray:
    """example-robot-data's human stood on the world's z, at a random heading and place."""
    q = body.neutral()
    yaw = rng.uniform(-np.pi, np.pi) if rng is not None else 0.0
    xy = rng.uniform(-0.5, 0.5, 2) if rng is not None else np.zeros(2)
    M = pin.SE3(pin.rpy.rpyToMatrix(np.pi / 2, 0, yaw), np.array([*xy, 1.0]))
    q[:7] = pin.SE3ToXYZQUAT(M)
    return q


def centres(kp: BodyKeypoints, body: Body, table: PoseTable) -> np.ndarray:
    """The map's points (F, K, 3) [m] at every row of ``table``."""
    return np.array(
        [kp.world_points(body, table.configuration(body, r)) for r in range(len(table.frames))]
    )


class Scene:
    """A subject's motion, the rig, its displacements and its detections (written to ``folder``)."""

    def __init__(
        self,
        body: Body,
        kp: BodyKeypoints,
        q0: np.ndarray,
        frames: int,
        rng,
        folder: Path,
        detector: DetectorSettings | None = None,
    ):
        self.body, self.kp = body, kp
        self.qs = smooth_motion(body, frames + 1, 30.0, rng, amplitude=0.15, q_start=q0)
        self.rig = ring_rig(3, 3.5, np.array([0.0, 0.0, 0.9]), height=0.5)
        self.obs = observe(body, self.rig, self.qs, rng, stride=3.0, noise=0.5)
        det = simulate_detections(
            body, self.rig, self.qs, kp.map, rng, detector or DetectorSettings()
        )
        self.folders = KeypointFolders.open(write_detections(folder, self.rig, det), self.rig)
        self.truth = PoseTable.from_configurations(body, range(len(self.qs)), list(self.qs))
        self.true_centres = centres(kp, body, self.truth)

    def error(self, body: Body, kp: BodyKeypoints, table: PoseTable) -> np.ndarray:
        """Joint-centre error per frame [mm] of ``table`` (on ``body``) against the truth."""
        c = centres(kp, body, table)
        n = min(len(c), len(self.true_centres))
        return np.linalg.norm(c[:n] - self.true_centres[:n], axis=2).mean(axis=1) * 1e3

    def error_at(self, body: Body, kp: BodyKeypoints, table: PoseTable, frame: int) -> float:
        """Joint-centre error [mm] of ``table``'s one pose, at image ``frame``."""
        c = centres(kp, body, table)[0]
        return float(np.linalg.norm(c - self.true_centres[frame], axis=1).mean() * 1e3)

    def start(self) -> PoseTable:
        """The true first pose as a start table."""
        t = self.truth
        return PoseTable(t.frames[:1], t.base[:1], t.joints[:1], periodic=t.periodic)


def fusion_runs(scene: Scene, args: argparse.Namespace) -> None:
    body, kp = scene.body, scene.kp
    jitter = np.linalg.norm(np.diff(scene.true_centres, 2, axis=0), axis=2).mean() * 1e3
    print(
        f"1. from the true start, {args.frames} frames (truth's second difference {jitter:.2f} mm)"
    )
    runs = {
        "flow only": (scene.obs, None, None, TrackerOptions()),
        "keypoints only": (None, scene.folders, kp, TrackerOptions(motion_prior=0.0)),
        "fused": (scene.obs, scene.folders, kp, TrackerOptions()),
    }
    curves = {}
    for name, (obs, folders, kmap, opts) in runs.items():
        seq = track_sequence(
            body, scene.rig, obs, scene.start(), opts, keypoints=folders, keypoint_map=kmap
        )
        err = scene.error(body, kp, seq.table)
        c = centres(kp, body, seq.table)
        jit = np.linalg.norm(np.diff(c, 2, axis=0), axis=2).mean() * 1e3
        e = pose_errors(scene.truth, seq.table)
        k = min(100, len(err) // 3)
        curves[name] = err
        print(
            f"  {name:>14}: joint centres {err.mean():6.2f} mm (first {k} {err[:k].mean():6.2f}, "
            f"last {k} {err[-k:].mean():6.2f}, ratio {err[-k:].mean() / err[:k].mean():4.2f}), "
            f"angles RMS {np.degrees(e.joint_rms):5.2f} deg, second difference {jit:5.2f} mm"
        )
    if args.plot:
        from kctrack.plots import plt, save_figure

        fig, ax = plt.subplots(figsize=(8, 3.2))
        for name, err in curves.items():
            ax.plot(err, lw=1.2, label=name)
        ax.set_yscale("log")
        ax.set_xlabel("frame (30 fps)")
        ax.set_ylabel("joint-centre error [mm]")
        ax.set_title("erd_human, 3 cameras: 0.5 px flow noise, 3 px keypoint noise, a distractor")
        ax.legend()
        ax.grid(alpha=0.3, which="both")
        path = Path(args.plot)
        print(f"  wrote {save_figure(fig, path.parent, path.name, dpi=110)}")


def cpu_name() -> str:
    """The processor's model name (Linux), else what the platform module says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def speed(scene: Scene, frames: int) -> None:
    """Flow-only and fused steps in turn on the same frames; median times and their ratio."""
    flow = Tracker(scene.body, scene.rig, scene.qs[0], TrackerOptions())
    fused = Tracker(scene.body, scene.rig, scene.qs[0], TrackerOptions(), scene.kp)
    times: dict[str, list[float]] = {"flow": [], "fused": []}
    obs = scene.obs
    for f in range(frames):
        rows = obs.rows(f)
        pixels = (f, obs.uv[rows], obs.duv[rows], obs.camera[rows], obs.weight[rows])
        detections = scene.folders.detections(f + 1)
        for name, tracker, kw in (("flow", flow, {}), ("fused", fused, {"keypoints": detections})):
            t0 = time.perf_counter()
            tracker.step(*pixels, **kw)
            times[name].append(time.perf_counter() - t0)
    a, b = (np.median(times[k]) * 1e3 for k in ("flow", "fused"))
    print(
        f"2. speed over {frames} frames, in turn: flow-only step {a:.2f} ms, fused step {b:.2f} ms "
        f"(median), ratio {b / a:.2f}; CPU: {cpu_name()}"
    )


def track_from_init(scene: Scene, body: Body, kp: BodyKeypoints) -> tuple[float, np.ndarray]:
    """Fit the first image, track fused; the fit's error and the track's error per frame [mm]."""
    fit = fit_start_pose(body, scene.rig, kp, scene.folders.detections(0))
    start = PoseTable.from_configurations(body, [0], [fit.q])
    seq = track_sequence(
        body,
        scene.rig,
        scene.obs,
        start,
        TrackerOptions(),
        keypoints=scene.folders,
        keypoint_map=kp,
        start_covariance=fit.covariance,
    )
    return float(scene.error(body, kp, start)[0]), scene.error(body, kp, seq.table)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--inits", type=int, default=10, help="random starts for init")
    parser.add_argument("--plot", help="write the joint-centre error per frame as a PNG")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    body = Body.from_urdf(body_urdf("erd_human"))
    kp = named_map("COCO_133", body).on_body(body)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scene = Scene(body, kp, upright(body), args.frames, rng, tmp / "fusion")
        fusion_runs(scene, args)
        speed(scene, min(args.frames, 150))

        print(f"3. init at {args.inits} random headings and places (one image, 3 px noise)")
        errors = []
        for _ in range(args.inits):
            q = upright(body, rng)
            det = simulate_detections(body, scene.rig, q[None], kp.map, rng, DetectorSettings())[0]
            fit = fit_start_pose(body, scene.rig, kp, det)
            gap = kp.world_points(body, fit.q) - kp.world_points(body, q)
            errors.append(np.linalg.norm(gap, axis=1).mean() * 1e3)
        print(
            f"  joint centres: mean {np.mean(errors):.2f} mm, median {np.median(errors):.2f}, "
            f"worst {np.max(errors):.2f}"
        )
        fit_err, track_err = track_from_init(scene, body, kp)
        print(
            f"  tracking from init (first image fitted: {fit_err:.2f} mm): "
            f"joint centres {track_err.mean():.2f} mm"
        )

        print("4. scale: a subject with segments up to +-10 % off the model")
        scaling = BodyScaling.of(body)
        s = rng.uniform(0.9, 1.1, len(scaling.names))
        write_scaled_urdf(body.urdf_path, tmp / "subject.urdf", *scaling.urdf_factors(body, s))
        subject = Body.from_urdf(tmp / "subject.urdf")
        kp_subject = named_map("COCO_133", subject).on_body(subject)
        scene2 = Scene(
            subject, kp_subject, upright(subject), min(args.frames, 150), rng, tmp / "scaled"
        )
        fitted_body = Body.from_urdf(body_urdf("erd_human"))
        images = {f: scene2.folders.detections(f) for f in range(0, 60, 6)}
        fit = fit_scale(
            fitted_body, scene2.rig, named_map("COCO_133", fitted_body).on_body(fitted_body), images
        )
        print("  factors true   " + " ".join(f"{v:.3f}" for v in s))
        print("  factors fitted " + " ".join(f"{v:.3f}" for v in fit.factors))
        write_scaled_urdf(
            body.urdf_path, tmp / "fitted.urdf", *fit.scaling.urdf_factors(body, fit.factors)
        )
        fitted = Body.from_urdf(tmp / "fitted.urdf")
        for label, model in (("unscaled model", body), ("fitted model", fitted)):
            mkp = named_map("COCO_133", model).on_body(model)
            fit_e, err = track_from_init(scene2, model, mkp)
            print(f"  {label:>14}: init {fit_e:6.2f} mm, tracking {err.mean():6.2f} mm")


if __name__ == "__main__":
    main()
