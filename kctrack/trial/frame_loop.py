"""The frame loop of ``kctrack run``: decode, displacements in the body's box, fuse, per image.

Each image's cameras are decoded and their displacements measured in
worker threads (OpenCV releases Python's lock), one task per camera; the
body's kinematics run once per image in the caller's thread, whose part
placements the workers read. The tracker then fuses the displacements with
the image's keypoints (:class:`~kctrack.tracking.sequence.FusedSteps`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from kctrack.camera.rig import Rig
from kctrack.io.openpose import KeypointFolders
from kctrack.tracking.frame_result import FrameResult
from kctrack.tracking.reacquire import PATIENCE
from kctrack.tracking.sequence import FusedSteps
from kctrack.trial.body_flow import BodyRegions, RegionFlowSettings, region_flow


def say(text: str) -> None:
    """A line of progress on stderr."""
    print(f"kctrack: {text}", file=sys.stderr, flush=True)


def track_images(
    steps: FusedSteps,
    readers: list[Iterator[np.ndarray]],
    previous: list[np.ndarray],
    folders: KeypointFolders,
    regions: BodyRegions,
    rig: Rig,
    flow_settings: RegionFlowSettings,
    start: int,
    last: int,
    progress: Callable[[int, int, FrameResult], None] | None,
    each: Callable[[list[np.ndarray], np.ndarray, list[np.ndarray], list], None],
    pool: ThreadPoolExecutor,
) -> tuple[int, list[str]]:
    """Decode, measure flow in the body's box, fuse with the keypoints, image after image.

    ``each(images, q, detections, ready)`` gets every tracked image, its pose,
    its detections and the smoothed poses that became ready; images after
    ``last`` are not tracked. Returns the last image tracked and the cameras
    whose video ended before ``last``.
    """
    tracker = steps.tracker
    total = max(last - start + 1, 1)
    f = start
    while f + 1 <= last:
        # the body's placements once, in this thread; each camera's decoding and flow in a worker
        placements = regions.body.part_placements(tracker.q)

        def camera_step(
            k: int, placements: list = placements, previous: list = previous
        ) -> tuple | None:
            image = next(readers[k], None)
            if image is None:
                return None
            grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
            box = regions.box(None, rig.cameras[k], flow_settings.margin, placements)
            if box is None:
                return image, grey, None

            def labels(shape: tuple[int, int]) -> np.ndarray:
                return regions.part_labels(None, rig.cameras[k], box, shape, placements)

            return image, grey, region_flow(previous[k], grey, box, flow_settings, labels)

        done = list(pool.map(camera_step, range(len(rig))))
        if any(d is None for d in done):
            return f, [rig.cameras[k].name for k, d in enumerate(done) if d is None]
        current, grey = [d[0] for d in done], [d[1] for d in done]
        uv, duv, cam, w = [], [], [], []
        for k, (_, _, flow) in enumerate(done):
            if flow is None:
                continue
            uv += [flow[0]]
            duv += [flow[1]]
            w += [flow[2]]
            cam += [np.full(len(flow[0]), k)]
        detections = folders.detections(f + 1)
        pixels = (
            np.concatenate(uv) if uv else np.zeros((0, 2)),
            np.concatenate(duv) if duv else np.zeros((0, 2)),
            np.concatenate(cam).astype(int) if cam else np.zeros(0, int),
            np.concatenate(w) if w else np.zeros(0),
        )
        result, ready = steps.step(f, pixels, detections)
        if steps.restarts[-1:] == [f + 1]:
            say(f"image {f + 1}: nobody agreed with the body for {PATIENCE} images: refitted")
        if result.reacquired:
            say(
                f"image {f + 1}: {', '.join(result.reacquired)} lost (their detections agree "
                "in 2+ cameras, far from the body): the chain refitted to them"
            )
        each(current, result.q, detections, ready)
        if progress is not None:
            progress(len(steps.results) + 1, total, result)
        previous = grey
        f += 1
    return f, []
