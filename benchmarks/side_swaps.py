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
joint-angle RMS and the mean second difference of the joint centres. Then
``init`` (the start fit from one image, no prediction) on ``--inits``
images spread over the scene, both ways: its joint-centre error (median,
worst) and how many fits turned the body more than 90 deg from the truth,
over the images where it fitted the subject (the second person, 1.6 m away,
is as good a person for a single image: those are counted apart).

    python benchmarks/side_swaps.py [--frames 150] [--swap 0.1] [--seed 0] [--inits 30]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import numpy as np
from fusion import Scene, centres, cpu_name, upright

from kctrack import Body, PoseTable
from kctrack.data import body_urdf
from kctrack.evaluation import pose_errors
from kctrack.fitting.start_pose import fit_start_pose
from kctrack.keypoints.keypoint_map import named_map
from kctrack.simulate.keypoints import DetectorSettings
from kctrack.tracking.options import TrackerOptions
from kctrack.tracking.sequence import track_sequence


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--swap", type=float, default=0.1, help="share of views, sides mixed up")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--inits", type=int, default=30, help="images for the start fit")
    args = parser.parse_args()
    body = Body.from_urdf(body_urdf("erd_human"))
    kmap = named_map("COCO_133", body)
    kp = kmap.on_body(body)
    sideless = dataclasses.replace(kmap, names=tuple(f"point {k}" for k in range(len(kmap))))
    print(f"{args.frames} frames, sides mixed up in {args.swap:.0%} of views; CPU: {cpu_name()}")
    with tempfile.TemporaryDirectory() as tmp:
        scene = Scene(body, kp, upright(body, np.random.default_rng(args.seed)), args.frames,
                      np.random.default_rng(args.seed), Path(tmp),
                      DetectorSettings(swap=args.swap))  # fmt: skip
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
        images = np.linspace(0, args.frames, args.inits).astype(int)
        for label, tracked in (("init, corrected", kp), ("init, no side", sideless.on_body(body))):
            err, turned, other = [], 0, 0
            for f in images:
                q = fit_start_pose(body, scene.rig, tracked, scene.folders.detections(f)).q
                fit = PoseTable.from_configurations(body, [f], [q])
                e = scene.error_at(body, kp, fit, f)
                if e > 500.0:  # the second person, 1.6 m away: one image cannot tell them apart
                    other += 1
                    continue
                err.append(e)
                turned += np.degrees(pose_errors(scene.truth, fit).base_rotation[0]) > 90.0
            print(
                f"  {label:>15}: joint centres median {np.median(err):5.1f} mm, worst "
                f"{max(err):5.1f} mm, {turned} turned > 90 deg ({len(err)} of {len(images)} "
                f"images; {other} fitted the other person)"
            )


if __name__ == "__main__":
    main()
