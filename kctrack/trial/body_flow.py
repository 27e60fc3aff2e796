"""Optical flow only where the body is: its projected box, at a resolution that serves the tracker.

The body's meshes, projected at the current pose, give each camera a box;
DIS flow runs on that crop only (with a margin for the motion to the next
image), scaled so that its longer side is at most ``max_side`` px, and is
sampled on a grid of ``stride`` px of the scaled crop. Positions and
displacements come back in the full image's pixels. Pixels off the body
stay in: the tracker's association drops every pixel whose ray misses the
body, and so the background and other people carry no weight.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from kctrack.body.body import Body
from kctrack.camera.camera import Camera
from kctrack.flow import grid_flow


@dataclass(frozen=True)
class RegionFlowSettings:
    """``margin`` (share of the box added on each side), ``max_side`` [px], ``stride`` [px]."""

    margin: float = 0.15
    max_side: int = 480
    stride: float = 3.0
    max_fb_error: float = 1.0


class BodyRegions:
    """The body's box in each camera at a pose, from a subset of its mesh vertices."""

    def __init__(self, body: Body, per_part: int = 200) -> None:
        self.body = body
        self.vertices = []
        for part in body.parts:
            v = part.mesh.vertices
            step = max(1, len(v) // per_part)
            self.vertices.append(np.asarray(v[::step], float))

    def box(self, q: np.ndarray, camera: Camera, margin: float) -> tuple[int, int, int, int] | None:
        """``(x0, y0, x1, y1)`` of the body in ``camera``, with ``margin``; None if unseen."""
        placements = self.body.part_placements(q)
        world = np.concatenate(
            [
                v @ M.rotation.T + M.translation
                for v, M in zip(self.vertices, placements, strict=True)
            ]
        )
        front = camera.in_front(world)
        if not front.any():
            return None
        uv = camera.project(world[front])
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        pad = margin * (hi - lo).max()
        w, h = camera.size
        x0, y0 = max(int(lo[0] - pad), 0), max(int(lo[1] - pad), 0)
        x1, y1 = min(int(hi[0] + pad) + 1, int(w)), min(int(hi[1] + pad) + 1, int(h))
        return (x0, y0, x1, y1) if x1 - x0 >= 16 and y1 - y0 >= 16 else None


def region_flow(
    first: np.ndarray,
    second: np.ndarray,
    box: tuple[int, int, int, int],
    settings: RegionFlowSettings,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """DIS flow of the crop ``box`` of two grey images, in full-image pixels (module doc)."""
    x0, y0, x1, y1 = box
    h, w = first.shape[:2]
    x1, y1 = min(x1, w), min(y1, h)
    # DIS wants contiguous images: a crop of a wider image is a strided view
    a = np.ascontiguousarray(first[y0:y1, x0:x1])
    b = np.ascontiguousarray(second[y0:y1, x0:x1])
    scale = min(1.0, settings.max_side / max(a.shape))
    if scale < 1.0:
        size = (max(int(round(a.shape[1] * scale)), 8), max(int(round(a.shape[0] * scale)), 8))
        a = cv2.resize(a, size, interpolation=cv2.INTER_AREA)
        b = cv2.resize(b, size, interpolation=cv2.INTER_AREA)
    sx, sy = a.shape[1] / (x1 - x0), a.shape[0] / (y1 - y0)
    uv, duv, weight = grid_flow(a, b, settings.stride, settings.max_fb_error * min(sx, sy))
    # pixel centres: x_full + 0.5 = (x_small + 0.5) / s + x0
    full = np.column_stack([(uv[:, 0] + 0.5) / sx - 0.5 + x0, (uv[:, 1] + 0.5) / sy - 0.5 + y0])
    return full, duv / np.array([sx, sy]), weight
