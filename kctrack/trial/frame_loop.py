"""The frame loop of ``kctrack run``: decode, displacements in the body's box, fuse, per image.

Each image's cameras are decoded and their displacements measured in
worker threads (OpenCV releases Python's lock), one task per camera; the
body's kinematics run once per image in the caller's thread, whose part
placements the workers read. The tracker then fuses the displacements with
the image's keypoints in the one frame loop
(:func:`kctrack.tracking.frames.track_frames`), :class:`VideoFrames` its source.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from kctrack.camera.rig import Rig
from kctrack.io.openpose import KeypointFolders
from kctrack.tracking.frame_result import FrameResult
from kctrack.tracking.frames import Frame, Tracked, no_pixels
from kctrack.tracking.reacquire import PATIENCE
from kctrack.tracking.sequence import FusedSteps
from kctrack.trial.body_flow import BodyRegions, RegionFlowSettings, region_flow


def say(text: str) -> None:
    """A line of progress on stderr."""
    print(f"kctrack: {text}", file=sys.stderr, flush=True)


class VideoFrames:
    """Steps from the trial's videos and keypoint folders (module docstring).

    ``readers`` yield each camera's images after ``previous`` (image
    ``start``'s, decoded already); images after ``last`` are not read. After
    the loop, :attr:`end` is the last image tracked and :attr:`dry` the
    cameras whose video ended before ``last``.
    """

    def __init__(
        self,
        readers: list[Iterator[np.ndarray]],
        previous: list[np.ndarray],
        folders: KeypointFolders,
        regions: BodyRegions,
        rig: Rig,
        flow_settings: RegionFlowSettings,
        start: int,
        last: int,
        pool: ThreadPoolExecutor,
    ) -> None:
        self.readers, self.previous, self.folders = readers, previous, folders
        self.regions, self.rig, self.flow_settings = regions, rig, flow_settings
        self.start, self.last, self.pool = start, last, pool
        self.end, self.dry = start, []

    def frames(self, tracker: Tracked) -> Iterator[Frame]:
        """Decode, measure flow in the body's box at ``tracker``'s pose, image after image."""
        regions, rig, settings = self.regions, self.rig, self.flow_settings
        previous = self.previous
        f = self.start
        while f + 1 <= self.last:
            # the placements once, in this thread; each camera's decoding and flow in a worker
            placements = regions.body.part_placements(tracker.q)

            def camera_step(
                k: int, placements: list = placements, previous: list = previous
            ) -> tuple | None:
                image = next(self.readers[k], None)
                if image is None:
                    return None
                grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
                box = regions.box(None, rig.cameras[k], settings.margin, placements)
                if box is None:
                    return image, grey, None

                def labels(shape: tuple[int, int]) -> np.ndarray:
                    return regions.part_labels(None, rig.cameras[k], box, shape, placements)

                return image, grey, region_flow(previous[k], grey, box, settings, labels)

            done = list(self.pool.map(camera_step, range(len(rig))))
            if any(d is None for d in done):
                self.dry = [rig.cameras[k].name for k, d in enumerate(done) if d is None]
                return
            flows = [(k, d[2]) for k, d in enumerate(done) if d[2] is not None]
            pixels = no_pixels()
            if flows:
                pixels = (
                    np.concatenate([flow[0] for _, flow in flows]),
                    np.concatenate([flow[1] for _, flow in flows]),
                    np.concatenate([np.full(len(flow[0]), k) for k, flow in flows]).astype(int),
                    np.concatenate([flow[2] for _, flow in flows]),
                )
            yield Frame(f, pixels, self.folders.detections(f + 1), [d[0] for d in done])
            previous = [d[1] for d in done]
            f += 1
            self.end = f


def image_news(steps: FusedSteps, frame: int, result: FrameResult) -> None:
    """Say when the step of image ``frame`` refitted the body or a lost chain."""
    if steps.restarts[-1:] == [frame + 1]:
        say(f"image {frame + 1}: nobody agreed with the body for {PATIENCE} images: refitted")
    if result.reacquired:
        say(
            f"image {frame + 1}: {', '.join(result.reacquired)} lost (their detections agree "
            "in 2+ cameras, far from the body): the chain refitted to them"
        )
