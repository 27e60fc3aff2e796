"""A rendered Pose2Sim-style trial: an image folder and keypoint JSON per camera.

What ``kctrack demo`` and ``benchmarks/run_accuracy.py`` give ``kctrack run``
(contract section 7): under ``trial/``, ``videos/<camera>/NNNN.png``, each
image ray-cast (textured body and background,
:mod:`kctrack.simulate.render`), blurred by ``blur`` px and given ``noise``
grey levels of Gaussian noise, and ``pose/<camera>_json/`` with a
detector's keypoints (:mod:`kctrack.simulate.keypoints`). The calibration
goes one level up, where Pose2Sim keeps it (the caller writes it).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from kctrack.association import RayCaster
from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.keypoints.keypoint_map import named_map
from kctrack.keypoints.skeletons import KEYPOINT_COUNTS
from kctrack.simulate.keypoints import DetectorSettings, simulate_detections, write_detections
from kctrack.simulate.render import render


def write_rendered_trial(
    trial: str | Path,
    body: Body,
    qs: np.ndarray,
    rig: Rig,
    skeleton: str,
    rng: np.random.Generator,
    blur: float = 0.7,
    noise: float = 3.0,
    detector: DetectorSettings | None = None,
) -> Path:
    """Write the images of ``body`` at ``qs`` in every camera of ``rig`` and its detections.

    ``skeleton`` names the detector (a bundled map, e.g. ``HALPE_26``); its
    JSON lists that skeleton's number of keypoints. Returns ``trial``.
    """
    trial = Path(trial)
    caster = RayCaster(body)
    for k, cam in enumerate(rig):
        folder = trial / "videos" / cam.name
        folder.mkdir(parents=True)
        for f, q in enumerate(qs):
            image = render(caster, body, q, rig, k).astype(float)
            if blur > 0.0:
                image = cv2.GaussianBlur(image, (0, 0), blur)
            if noise > 0.0:
                image += rng.normal(0.0, noise, image.shape)
            cv2.imwrite(str(folder / f"{f:04d}.png"), np.clip(image, 0, 255).astype(np.uint8))
    kmap = named_map(skeleton, body)
    det = simulate_detections(
        body, rig, qs, kmap, rng, detector or DetectorSettings(), count=KEYPOINT_COUNTS[skeleton]
    )
    write_detections(trial / "pose", rig, det)
    return trial
