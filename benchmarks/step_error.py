"""How far one displacement step errs on real optical flow: what the drift floor stands for.

The rendered trial of ``benchmarks/run_accuracy.py`` (a scaled subject, 3
cameras, textured renders, blur and noise). For each image pair, a flow-only
tracker starts at the true pose of image f, takes ``kctrack run``'s DIS flow
in the body's region at that pose (``kctrack.trial.body_flow``, part
boundaries dropped or not) and makes one displacement step. Its error
against the truth's own step, per tangent coordinate, is what the pose
filter's random walk ``TrackerOptions.drift`` stands for. Printed: the RMS
per frame of the base's rotation [rad] and translation [m] and the median
over the joints [rad], the mean lag-1 correlation of the errors over the
frames (a bias that wanders slowly, not white noise, if near 1), beside the
drift floor's default.

    python benchmarks/step_error.py [--frames 150] [--seed 0]
"""

from __future__ import annotations

import argparse
import tempfile
from functools import partial
from pathlib import Path

import cv2
import numpy as np
import pinocchio as pin
from fusion import cpu_name
from run_accuracy import write_trial

from kctrack import Tracker, TrackerOptions, read_calibration
from kctrack.trial.body_flow import BodyRegions, RegionFlowSettings, region_flow


def step_errors(root: Path, subject, qs: np.ndarray, settings: RegionFlowSettings) -> np.ndarray:
    """(frames, nv) error of one displacement step from each true pose (module docstring)."""
    rig = read_calibration(root / "session" / "calibration" / "calibration.toml")
    videos = root / "session" / "trial" / "videos"
    regions = BodyRegions(subject)
    tracker = Tracker(subject, rig, qs[0], TrackerOptions())

    def image(camera: str, f: int) -> np.ndarray:
        return cv2.imread(str(videos / camera / f"{f:04d}.png"), cv2.IMREAD_GRAYSCALE)

    errors, previous = [], [image(c.name, 0) for c in rig]
    for f in range(len(qs) - 1):
        uv, duv, cam = [], [], []
        current = [image(c.name, f + 1) for c in rig]
        for k, camera in enumerate(rig):
            a, b = previous[k], current[k]
            box = regions.box(qs[f], camera, settings.margin)
            if box is None:
                continue
            mask = partial(regions.part_labels, qs[f], camera, box)
            p, d, _ = region_flow(a, b, box, settings, mask)
            uv, duv, cam = uv + [p], duv + [d], cam + [np.full(len(p), k)]
        previous = current
        tracker.restart(qs[f])
        result = tracker.step(f, np.concatenate(uv), np.concatenate(duv), np.concatenate(cam))
        errors.append(pin.difference(subject.model, qs[f + 1], result.q))
    return np.array(errors)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        subject, qs, _ = write_trial(root, args.frames, rng, "COCO_133")
        print(f"{args.frames} image pairs, 3 cameras; CPU: {cpu_name()}")
        print(f"the drift floor's default: {TrackerOptions().drift:g} per frame")
        for label, parts in (("outline dropped", False), ("and part boundaries (run's)", True)):
            e = step_errors(root, subject, qs, RegionFlowSettings(part_edges=parts))
            rms = np.sqrt(np.mean(e**2, axis=0))
            c = e - e.mean(axis=0)
            lag1 = np.sum(c[1:] * c[:-1], axis=0) / np.maximum(np.sum(c**2, axis=0), 1e-30)
            print(
                f"  {label:>28}: one step's error RMS: base rotation "
                f"{np.array2string(rms[3:6], precision=5)} rad, translation "
                f"{np.array2string(rms[:3], precision=5)} m, joints' median "
                f"{np.median(rms[6:]):.5f} rad (largest {rms[6:].max():.5f}); "
                f"lag-1 correlation, mean {lag1.mean():.2f}"
            )


if __name__ == "__main__":
    main()
