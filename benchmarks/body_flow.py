"""Optical flow where the body is: error and cost by region, resolution and DIS setting.

The bundled human moves in front of 2 portrait HD cameras (1088 x 1920,
f = 1700 px, 3.5 m away, as Pose2Sim's demo rig), rendered, blurred (0.7 px)
and noisy (3 grey levels). For each setting, the flow of every image pair
is compared, on the pixels that see the body, with the true displacements
(each pixel's ray cast at the true pose, its point projected at the next):
median and 90th percentile error [px], vectors on the body per image pair,
and the time per image pair [ms], all in the same run.

* whole image: ``kctrack flow``'s grid flow on the full frame (stride 4);
* body box: :func:`kctrack.trial.body_flow.region_flow` on the body's
  projected box (15 % margin), the crop scaled to at most ``max_side`` px,
  every pixel of the box kept or only those inside the body's silhouette
  eroded by ``edge`` px, and also away from the boundaries between parts
  (``kctrack run``'s default: 480 px, edge 4, part boundaries too).

    python benchmarks/body_flow.py [--frames 6]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from kctrack import Body
from kctrack.association import RayCaster
from kctrack.data import bundled_urdf
from kctrack.image_flow import grid_flow
from kctrack.simulate.motion import smooth_motion
from kctrack.simulate.observe import displaced_pixels
from kctrack.simulate.render import render
from kctrack.simulate.rig import body_center, ring_rig
from kctrack.trial.body_flow import BodyRegions, RegionFlowSettings, region_flow


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=6)
    args = parser.parse_args()
    body = Body.from_urdf(bundled_urdf("human"))
    rng = np.random.default_rng(0)
    q0 = body.neutral()
    q0[2] = 1.0
    qs = smooth_motion(body, args.frames + 1, 60.0, rng, amplitude=0.3, q_start=q0)
    rig = ring_rig(2, 3.5, body_center(body, qs[0]), size=(1088.0, 1920.0), focal=1700.0)
    caster = RayCaster(body)
    images = []
    for k in range(len(rig)):
        frames = []
        for q in qs:
            im = cv2.GaussianBlur(render(caster, body, q, rig, k).astype(float), (0, 0), 0.7)
            frames.append(np.clip(im + rng.normal(0, 3.0, im.shape), 0, 255).astype(np.uint8))
        images.append(frames)
    regions = BodyRegions(body)
    settings = {
        "whole image, stride 4, finest scale 0": ("whole", 0, None, -1, False),
        "whole image, stride 4, finest scale 1": ("whole", 1, None, -1, False),
        "body box, at most 960 px": ("box", 0, 960, -1, False),
        "body box, at most 480 px": ("box", 0, 480, -1, False),
        "body box, at most 240 px": ("box", 0, 240, -1, False),
        "body box, 480 px, silhouette": ("box", 0, 480, 0, False),
        "body box, 480 px, silhouette - 4 px": ("box", 0, 480, 4, False),
        "body box, 480 px, - 4 px, part edges too (DIS)": ("box", 0, 480, 4, True),
        "same pixels, Lucas-Kanade at full resolution": ("lk", 0, 480, 4, True),
    }
    print(f"bundled human, {args.frames} image pairs, 2 cameras 1088 x 1920, 3 grey levels noise")
    for label, (kind, finest, side, edge, parts) in settings.items():
        errors, counts, seconds = [], [], []
        for k, cam in enumerate(rig):
            for f in range(args.frames):
                a, b = images[k][f], images[k][f + 1]
                t0 = time.perf_counter()
                if kind == "whole":
                    uv, duv, _ = grid_flow(a, b, 4.0, finest_scale=finest)
                else:
                    box = regions.box(qs[f], cam, 0.15)
                    stride = 3.0
                    method = "lk" if kind == "lk" else "dis"
                    uv, duv, _ = region_flow(
                        a,
                        b,
                        box,
                        RegionFlowSettings(
                            max_side=side, edge=edge, part_edges=parts, stride=stride, method=method
                        ),
                        lambda shape, q=qs[f], cam=cam, box=box: regions.part_labels(
                            q, cam, box, shape
                        ),
                    )
                seconds.append(time.perf_counter() - t0)
                rows, uv1 = displaced_pixels(caster, rig, qs[f], qs[f + 1], np.full(len(uv), k), uv)
                errors.append(np.linalg.norm(duv[rows] - (uv1 - uv[rows]), axis=1))
                counts.append(len(rows))
        e = np.concatenate(errors)
        print(
            f"  {label:>48}: error median {np.median(e):.3f} px, 90th pct "
            f"{np.percentile(e, 90):.3f} px, {int(np.median(counts))} vectors on the body, "
            f"{1e3 * np.median(seconds):.0f} ms per image pair"
        )


if __name__ == "__main__":
    main()
