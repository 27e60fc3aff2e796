"""Overlay videos: each camera's images with the tracked body and the detections drawn.

The body's parts are drawn filled and translucent (each part's projected
vertices' convex hull), its keypoints as cyan rings, the detections of the
person used (the one whose mapped keypoints lie nearest the drawn body's,
by their median distance, as the tracker chooses) as red dots and anybody
else's as small grey ones, so a person sees at a glance where the track
holds and who it follows.
Frames are written as they come, to a temporary file renamed at the end.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from kctrack.camera.camera import Camera
from kctrack.trial.body_flow import BodyRegions

BODY_COLOUR = (80, 200, 255)  # BGR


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


def draw_body(
    image: np.ndarray,
    regions: BodyRegions,
    q: np.ndarray,
    camera: Camera,
    model_points: np.ndarray | None = None,
    people: np.ndarray | None = None,
    indices: np.ndarray | None = None,
) -> np.ndarray:
    """``image`` (BGR) with the body at ``q`` drawn (module docstring).

    ``model_points`` (M, 3) the map's keypoints on the body [m, world];
    ``people`` (P, K, 3) the camera's detections and ``indices`` (M,) the
    map's detector indices.
    """
    layer = image.copy()
    for vertices, M in zip(regions.vertices, regions.body.part_placements(q), strict=True):
        world = vertices @ M.rotation.T + M.translation
        front = camera.in_front(world)
        if front.sum() < 3:
            continue
        uv = camera.project(world[front]).astype(np.float32)
        hull = cv2.convexHull(uv).astype(np.int32)
        cv2.fillConvexPoly(layer, hull, BODY_COLOUR, lineType=cv2.LINE_AA)
    out = cv2.addWeighted(layer, 0.45, image, 0.55, 0.0)
    radius = max(3, int(round(out.shape[0] / 300)))
    used = None
    if people is not None and people.size and model_points is not None and indices is not None:
        used = person_used(people, camera.project(model_points), indices)
    for p, person in enumerate(people if people is not None and people.size else []):
        colour, size = ((0, 0, 255), radius) if p == used else ((150, 150, 150), radius // 2 + 1)
        for u, v, c in person:
            if c > 0:
                cv2.circle(out, (int(round(u)), int(round(v))), size, colour, -1)
    if model_points is not None:
        front = camera.in_front(model_points)
        for u, v in camera.project(model_points[front]) if front.any() else []:
            cv2.circle(out, (int(round(u)), int(round(v))), radius + 2, (255, 255, 0), 2)
    return out


class OverlayWriter:
    """One camera's overlay video, written to ``<final>.tmp.mp4`` until :meth:`close`."""

    def __init__(self, final: Path, fps: float, size: tuple[int, int]) -> None:
        self.final = final
        self.tmp = final.with_name(f".{final.stem}.{os.getpid()}.tmp{final.suffix}")
        final.parent.mkdir(parents=True, exist_ok=True)
        self.writer = cv2.VideoWriter(str(self.tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
        if not self.writer.isOpened():
            raise OSError(f"cannot write a video to {final}")

    def write(self, image: np.ndarray) -> None:
        """Append one BGR frame."""
        self.writer.write(image)

    def close(self) -> Path:
        """Finish the file and give it its name."""
        self.writer.release()
        self.tmp.replace(self.final)
        return self.final

    def discard(self) -> None:
        """Drop the unfinished file, and its folder if that is left empty."""
        self.writer.release()
        self.tmp.unlink(missing_ok=True)
        try:
            self.final.parent.rmdir()
        except OSError:  # other files in it, or already gone
            pass
