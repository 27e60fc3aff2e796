"""Detections whose left and right are mixed up: fused tracking with and without the correction.

Real detectors now and then give a person's sides the wrong way round (the
whole person seen from behind, or the legs seen from the side); Pose2Sim
leaves its own correction off by default. The scene of ``fusion.py``
(erd_human, 3 cameras, 0.5 px flow noise, COCO-WholeBody detections with
3 px noise, misses, junk and a second person), and in a share ``--swap``
of the views the sides mixed up, half of them the legs', half the whole
person's. Tracked twice from the true start on the same data: as kctrack
tracks (each person also compared mirrored, each left/right pair exchanged
when that halves its distance to the prediction), and with the map's names
stripped of their sides, so that no pair is known (what a tracker without
the correction does). Printed: joint-centre error (mean and worst frame),
joint-angle RMS and the mean second difference of the joint centres.

    python benchmarks/side_swaps.py [--frames 150] [--swap 0.1] [--seed 0]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import fusion
import numpy as np
from fusion import Scene, centres, cpu_name, upright

from kctrack import Body
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors
from kctrack.keypoints.keypoint_map import named_map
from kctrack.simulate.keypoints import DetectorSettings
from kctrack.tracking.sequence import track_sequence
from kctrack.tracking.tracker import TrackerOptions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--swap", type=float, default=0.1, help="share of views, sides mixed up")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    fusion.DetectorSettings = lambda: DetectorSettings(swap=args.swap)  # the scene's detector
    body = Body.from_urdf(body_urdf("erd_human"))
    kmap = named_map("COCO_133", body)
    kp = kmap.on_body(body)
    sideless = dataclasses.replace(kmap, names=tuple(f"point {k}" for k in range(len(kmap))))
    print(f"{args.frames} frames, sides mixed up in {args.swap:.0%} of views; CPU: {cpu_name()}")
    with tempfile.TemporaryDirectory() as tmp:
        scene = Scene(body, kp, upright(body, np.random.default_rng(args.seed)), args.frames,
                      np.random.default_rng(args.seed), Path(tmp))  # fmt: skip
        for label, tracked in (("corrected", kp), ("no side known", sideless.on_body(body))):
            seq = track_sequence(body, scene.rig, scene.obs, scene.start(), TrackerOptions(),
                                 keypoints=scene.folders, keypoint_map=tracked)  # fmt: skip
            err = scene.error(body, kp, seq.table)
            c = centres(kp, body, seq.table)
            jitter = np.linalg.norm(np.diff(c, 2, axis=0), axis=2).mean() * 1e3
            angles = np.degrees(pose_errors(scene.truth, seq.table).joint_rms)
            print(
                f"  {label:>14}: joint centres {err.mean():5.2f} mm (worst frame "
                f"{err.max():5.1f}), angles RMS {angles:4.2f} deg, "
                f"second difference {jitter:4.2f} mm"
            )


if __name__ == "__main__":
    main()
