"""Displacements alone, keypoints alone and both fused, on one synthetic sequence.

example-robot-data's human standing upright, 3 cameras on a 3.5 m ring
(640x480, f = 800 px), 300 frames at 30 fps, 0.5 px noise on the
displacements; detections of a whole-body detector (COCO-WholeBody: joint
centres, face, feet and two knuckles per hand) with 3 px noise, 10 % missing,
2 % junk anywhere in the image and a second person in view. Each run
starts from the true pose and goes through ``track_sequence``:

* flow only: the paper's estimator with the motion prior (drifts);
* keypoints only: each frame fitted to its detections alone (jitters);
* fused: both in one objective with the pose filter.

Printed per run: joint-centre error (mean 3D distance of the map's points
to the truth) over all frames and over the first and last 100, its ratio
(drift), joint-angle RMS, the mean second difference of the joint centres
(jitter; the truth's own is printed too) and the time per frame.

    python benchmarks/fusion.py [--frames 300] [--seed 0]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from kctrack import Body, PoseTable, TrackerOptions, track_sequence
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors
from kctrack.io.openpose import KeypointFolders
from kctrack.keypoints.keypoint_map import named_map
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections, write_detections
from kctrack.simulate.motion import smooth_motion
from kctrack.simulate.observe import observe
from kctrack.simulate.rig import body_center, ring_rig


def upright(body: Body) -> np.ndarray:
    """example-robot-data's human is y-up: stand it on the world's z."""
    q = body.neutral()
    q[:7] = pin.SE3ToXYZQUAT(pin.SE3(pin.rpy.rpyToMatrix(np.pi / 2, 0, 0), np.array([0, 0, 1.0])))
    return q


def centres(kp, body: Body, table: PoseTable) -> np.ndarray:
    """The map's points (F, K, 3) [m] at every row of ``table``."""
    return np.array(
        [kp.world_points(body, table.configuration(body, r)) for r in range(len(table.frames))]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--drift", type=float, default=TrackerOptions.drift)
    parser.add_argument("--kp-noise", type=float, default=3.0)
    parser.add_argument("--flow-noise", type=float, default=0.5)
    parser.add_argument("--start-std", type=float, default=TrackerOptions.start_std)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    body = Body.from_urdf(body_urdf("erd_human"))
    qs = smooth_motion(
        body,
        args.frames + 1,
        30.0,
        rng,
        amplitude=0.15,
        q_start=upright(body),
        base_speed=0.3,
        base_turn=0.5,
    )
    rig = ring_rig(3, 3.5, np.mean([body_center(body, q) for q in qs], axis=0), height=0.5)
    obs = observe(body, rig, qs, rng, stride=3.0, noise=args.flow_noise)
    kmap = named_map("COCO_133", body)
    kp = kmap.on_body(body)
    detections = simulate_detections(
        body, rig, qs, kmap, rng, DetectorSettings(noise=args.kp_noise)
    )
    truth = PoseTable.from_configurations(body, range(len(qs)), list(qs))
    start = PoseTable(truth.frames[:1], truth.base[:1], truth.joints[:1], periodic=truth.periodic)
    true_c = centres(kp, body, truth)
    second = np.linalg.norm(np.diff(true_c, 2, axis=0), axis=2).mean() * 1e3
    print(
        f"erd_human, {args.frames} frames, 3 cameras; truth's mean second difference {second:.2f} mm"
    )
    with tempfile.TemporaryDirectory() as tmp:
        folders = KeypointFolders.open(write_detections(Path(tmp), rig, detections), rig)
        runs = {
            "flow only": dict(observations=obs),
            "keypoints only": dict(observations=None, keypoints=folders, keypoint_map=kp),
            "fused": dict(observations=obs, keypoints=folders, keypoint_map=kp),
        }
        for name, kwargs in runs.items():
            opts = TrackerOptions(drift=args.drift, start_std=args.start_std)
            if name == "keypoints only":
                opts = TrackerOptions(motion_prior=0.0)
            seq = track_sequence(body, rig, kwargs.pop("observations"), start, opts, **kwargs)
            c = centres(kp, body, seq.table)
            n = min(len(c), len(true_c))
            err = np.linalg.norm(c[:n] - true_c[:n], axis=2).mean(axis=1) * 1e3
            jit = np.linalg.norm(np.diff(c, 2, axis=0), axis=2).mean() * 1e3
            e = pose_errors(truth, seq.table)
            k = min(100, n // 3)
            print(
                f"{name:>15}: joint centres {err.mean():6.2f} mm (first {k} {err[:k].mean():6.2f}, "
                f"last {k} {err[-k:].mean():6.2f}, ratio {err[-k:].mean() / err[:k].mean():5.2f}), "
                f"angles RMS {np.degrees(e.joint_rms):5.2f} deg, second difference {jit:5.2f} mm, "
                f"{1e3 * seq.seconds / len(seq.results):5.1f} ms/frame"
            )


if __name__ == "__main__":
    main()
