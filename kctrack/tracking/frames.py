"""One frame loop for every source of frames: tables, keypoint folders, videos.

A *frame source* yields, step after step, a :class:`Frame`: image f's
pixel displacements and image f + 1's detections (and, from videos, image
f + 1's decoded images, for the overlays). It is handed the tracker, so
that a source measuring displacements around the body (``kctrack run``'s
videos, :class:`kctrack.trial.frame_loop.VideoFrames`) reads the pose
tracked so far. :func:`track_frames` runs the steps
(:class:`~kctrack.tracking.sequence.FusedSteps`) over any source and hands
each step's result to the caller's sink: ``track`` keeps the poses and
their standard deviations, ``run`` writes rows and draws overlays.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from kctrack.io.observations import Observations
from kctrack.io.openpose import KeypointFolders
from kctrack.tracking.frame_result import FrameResult

#: image f's pixels: ``(uv, duv, camera, weight)``, (N, 2), (N, 2), (N,), (N,)
Pixels = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass
class Frame:
    """One step's inputs: image ``frame``'s displacements, image ``frame + 1``'s detections.

    ``images``: image ``frame + 1`` of every camera, when the source decoded them.
    """

    frame: int
    pixels: Pixels
    detections: list[np.ndarray] | None
    images: list[np.ndarray] | None = None


class Tracked(Protocol):
    """What a source may read of the tracker: the pose tracked so far."""

    q: np.ndarray


class FrameSource(Protocol):
    """Where the frames come from (module docstring)."""

    def frames(self, tracker: Tracked) -> Iterator[Frame]:
        """The steps' inputs, in order; ``tracker`` holds the pose tracked so far."""
        ...


class Steps(Protocol):
    """The steps the loop runs (:class:`kctrack.tracking.sequence.FusedSteps`)."""

    tracker: Tracked

    def step(
        self, frame: int, pixels: Pixels, detections: list[np.ndarray] | None
    ) -> tuple[FrameResult, list[tuple[int, np.ndarray]]]:
        """One step: its result and the smoothed poses that became ready."""
        ...


def no_pixels() -> Pixels:
    """An image without displacements."""
    return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, int), np.zeros(0)


class TableFrames:
    """Steps ``start`` .. ``last`` from an observation table and/or keypoint folders."""

    def __init__(
        self,
        observations: Observations | None,
        keypoints: KeypointFolders | None,
        start: int,
        last: int,
    ) -> None:
        self.observations, self.keypoints = observations, keypoints
        self.start, self.last = start, last

    def frames(self, tracker: Tracked) -> Iterator[Frame]:
        """Image f's rows of the table and image f + 1's detections, f = start .. last."""
        obs, kp = self.observations, self.keypoints
        for f in range(self.start, self.last + 1):
            pixels = no_pixels()
            if obs is not None:
                rows = obs.rows(f)
                pixels = (obs.uv[rows], obs.duv[rows], obs.camera[rows], obs.weight[rows])
            yield Frame(f, pixels, kp.detections(f + 1) if kp is not None else None)


def track_frames(
    steps: Steps,
    source: FrameSource,
    sink: Callable[[Frame, FrameResult, list[tuple[int, np.ndarray]]], None],
) -> None:
    """Every step of ``source`` through ``steps``; ``sink(frame, result, ready)`` after each.

    ``ready``: the smoothed poses that left the smoother's window at that step.
    """
    for frame in source.frames(steps.tracker):
        result, ready = steps.step(frame.frame, frame.pixels, frame.detections)
        sink(frame, result, ready)
