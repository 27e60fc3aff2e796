"""Overlay videos: each camera's images with the tracked body and the detections drawn.

The body's parts are drawn filled and translucent (each part's projected
vertices' convex hull), its keypoints as cyan rings, the detections of the
person used (the one whose mapped keypoints lie nearest the drawn body's,
by their median distance, as the tracker chooses) as red dots and anybody
else's as small grey ones, so a person sees at a glance where the track
holds and who it follows.
The geometry is computed in the caller's thread (the body's kinematics are
not shared across threads); drawing and encoding run in a worker thread per
video, which OpenCV lets run beside the tracker (it releases Python's lock),
so the overlays stay off the tracker's path. Frames are written as they
come, to a temporary file renamed at the end.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pinocchio as pin

from kctrack.camera.camera import Camera
from kctrack.trial.body_flow import BodyRegions

BODY_COLOUR = (80, 200, 255)  # BGR
#: images each overlay video may hold queued for its encoder
QUEUE_IMAGES = 3
#: the overlay videos' longer side [px]: an HD camera's at half size (a quarter of the
#: encoding; enough to see where the body sits)
MAX_SIDE = 960


def person_used(people: np.ndarray, projected: np.ndarray, indices: np.ndarray) -> int | None:
    """Which of ``people`` (P, K, 3) agrees with the body's keypoints ``projected`` (M, 2).

    ``indices`` (M,) are the map's detector indices; the person whose
    detected ones lie nearest, by median distance [px]; None if nobody has one.
    """
    if not people.size or indices.max() >= people.shape[1]:
        return None
    mapped = people[:, indices]  # (P, M, 3)
    distance = np.linalg.norm(mapped[:, :, :2] - projected[None], axis=2)
    distance[mapped[:, :, 2] <= 0] = np.nan
    seen = np.isfinite(distance).any(axis=1)
    if not seen.any():
        return None
    median = np.full(len(people), np.inf)
    median[seen] = np.nanmedian(distance[seen], axis=1)
    return int(np.argmin(median))


@dataclass
class Shapes:
    """What :func:`draw_shapes` draws: part outlines, detections and keypoints [px]."""

    hulls: list[np.ndarray]
    dots: list[tuple[np.ndarray, tuple[int, int, int], bool]]  # (uv (N, 2), BGR, small)
    rings: np.ndarray

    def scaled(self, s: float) -> Shapes:
        """The shapes on an image scaled by ``s``."""
        return Shapes(
            [np.round(h * s).astype(np.int32) for h in self.hulls],
            [(uv * s, colour, small) for uv, colour, small in self.dots],
            self.rings * s,
        )


def body_shapes(
    regions: BodyRegions,
    placements: list[pin.SE3],
    camera: Camera,
    model_points: np.ndarray | None = None,
    people: np.ndarray | None = None,
    indices: np.ndarray | None = None,
) -> Shapes:
    """The body with its parts at ``placements`` as ``camera`` sees it, and the detections.

    ``placements``: every part's ``oMi`` (:meth:`Body.part_placements`, once
    per image for all cameras); ``model_points`` (M, 3) the map's keypoints
    on the body [m, world]; ``people`` (P, K, 3) the camera's detections and
    ``indices`` (M,) the map's detector indices. Geometry only; it reads
    nothing that changes, so a worker thread may compute it from copies of
    the placements.
    """
    hulls = [
        np.round(outline).astype(np.int32)
        for outline in regions.outlines(camera, placements)
        if outline is not None
    ]
    used = None
    if people is not None and people.size and model_points is not None and indices is not None:
        used = person_used(people, camera.project(model_points), indices)
    dots = []
    for p, person in enumerate(people if people is not None and people.size else []):
        colour = (0, 0, 255) if p == used else (150, 150, 150)
        dots.append((person[person[:, 2] > 0, :2], colour, p != used))
    rings = np.zeros((0, 2))
    if model_points is not None:
        front = camera.in_front(model_points)
        rings = camera.project(model_points[front]) if front.any() else rings
    return Shapes(hulls, dots, rings)


def draw_shapes(image: np.ndarray, shapes: Shapes) -> np.ndarray:
    """``image`` (BGR) with ``shapes`` drawn: translucent parts, dots, rings."""
    layer = image.copy()
    for hull in shapes.hulls:
        cv2.fillConvexPoly(layer, hull, BODY_COLOUR, lineType=cv2.LINE_AA)
    out = cv2.addWeighted(layer, 0.45, image, 0.55, 0.0)
    radius = max(3, int(round(out.shape[0] / 300)))
    for uv, colour, small in shapes.dots:
        for u, v in uv:
            size = radius // 2 + 1 if small else radius
            cv2.circle(out, (int(round(u)), int(round(v))), size, colour, -1)
    for u, v in shapes.rings:
        cv2.circle(out, (int(round(u)), int(round(v))), radius + 2, (255, 255, 0), 2)
    return out


class OverlayWriter:
    """One camera's overlay video, drawn and encoded in a worker thread (module docstring).

    Frames go through a bounded queue (:data:`QUEUE_IMAGES`), so the
    tracker is held up only when the encoder falls that far behind. The file
    is ``<final>.<pid>.tmp`` until :meth:`close` renames it.
    """

    def __init__(
        self, final: Path, fps: float, size: tuple[int, int], max_side: int = MAX_SIDE
    ) -> None:
        self.final = final
        self.tmp = final.with_name(f".{final.stem}.{os.getpid()}.tmp{final.suffix}")
        final.parent.mkdir(parents=True, exist_ok=True)
        self.scale = min(1.0, max_side / max(size))
        self.size = (max(round(size[0] * self.scale), 2), max(round(size[1] * self.scale), 2))
        fourcc = cv2.VideoWriter_fourcc(*"mp4v")
        self.writer = cv2.VideoWriter(str(self.tmp), fourcc, fps, self.size)
        if not self.writer.isOpened():
            raise OSError(f"cannot write a video to {final}")
        self.written = 0
        self._queue: queue.Queue = queue.Queue(maxsize=QUEUE_IMAGES)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name=f"overlay {final.stem}")
        self._thread.daemon = True
        self._thread.start()

    def _work(self) -> None:
        while (item := self._queue.get()) is not None:
            if self._error is not None:
                continue  # drain: the caller hears of it at its next call
            try:
                image, shapes = item
                shapes = shapes() if callable(shapes) else shapes
                if self.scale < 1.0:
                    image = cv2.resize(image, self.size, interpolation=cv2.INTER_AREA)
                    shapes = shapes.scaled(self.scale) if shapes is not None else None
                self.writer.write(image if shapes is None else draw_shapes(image, shapes))
                self.written += 1
            except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
                self._error = exc

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def write(self, image: np.ndarray, shapes: Shapes | Callable[[], Shapes] | None = None) -> None:
        """Queue one BGR frame, with ``shapes`` to draw on it first.

        ``shapes`` may be a function that computes them, called in the worker
        thread: the projection of the parts then leaves the tracker's thread too.
        """
        self._raise()
        self._queue.put((image, shapes))

    def _finish(self) -> None:
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        self.writer.release()

    def close(self) -> Path:
        """Encode what is queued, finish the file and give it its name."""
        self._finish()
        self._raise()
        self.tmp.replace(self.final)
        return self.final

    def discard(self) -> None:
        """Drop the unfinished file, and its folder if that is left empty."""
        self._finish()
        self.tmp.unlink(missing_ok=True)
        try:
            self.final.parent.rmdir()
        except OSError:  # other files in it, or already gone
            pass
