"""Undistorting pixels: kctrack's Newton iteration against OpenCV's ``undistortPoints``.

The association undistorts every observed pixel of every frame. Times
``Camera.undistort`` (Newton's method on OpenCV's model, OpenCV as fallback)
and ``cv2.undistortPoints`` iterated to the same 1e-9 px reprojection error,
on 15,000 pixels spread over a 640x480 image, for three lens models; prints
both, their ratio and the largest difference of the results.

    python benchmarks/undistortion_speed.py [--pixels 15000] [--repeats 50]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from kctrack.camera.camera import _UNDISTORT_CRITERIA
from kctrack.simulate.rig import ring_rig

LENSES = {
    "k1 = -0.15": [-0.15, 0.0, 0.0, 0.0, 0.0],
    "k1..k3, p1, p2": [-0.2, 0.05, 1e-3, -2e-3, 0.01],
    "wide angle": [-0.35, 0.12, 2e-3, -1e-3, -0.02],
}


def best_of(fn, repeats: int) -> float:
    """Fastest of ``repeats`` calls [ms]."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pixels", type=int, default=15000)
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    pixels = np.column_stack([rng.uniform(0, 639, args.pixels), rng.uniform(0, 479, args.pixels)])
    for name, dist in LENSES.items():
        cam = ring_rig(1, distortion=np.array(dist)).cameras[0]

        def opencv(cam=cam):
            return cv2.undistortPoints(
                pixels.reshape(-1, 1, 2), cam.matrix, cam.distortion, None, None, None,
                _UNDISTORT_CRITERIA,
            ).reshape(-1, 2)  # fmt: skip

        difference = np.abs(cam.undistort(pixels) - opencv()).max()
        t_ours = best_of(lambda cam=cam: cam.undistort(pixels), args.repeats)
        t_cv = best_of(opencv, args.repeats)
        print(
            f"{name:15s} Camera.undistort {t_ours:6.2f} ms, cv2.undistortPoints {t_cv:6.2f} ms "
            f"({t_cv / t_ours:4.1f}x) for {args.pixels} pixels; largest difference "
            f"{difference * cam.matrix[0, 0]:.1e} px"
        )


if __name__ == "__main__":
    main()
