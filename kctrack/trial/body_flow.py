"""Optical flow only where the body is: its projected box, at a resolution that serves the tracker.

The body's meshes, projected at the current pose, give each camera a box;
DIS flow runs on that crop only (with a margin for the motion to the next
image), scaled so that its longer side is at most ``max_side`` px, and is
sampled on a grid of ``stride`` px of the scaled crop. Positions and
displacements come back in the full image's pixels.

Only pixels inside the body's silhouette at that pose, eroded by ``edge``
px of the scaled crop, are kept: the background and other people carry no
weight, and neither do the pixels next to the body's outline, whose DIS
patches straddle the background. On rendered HD frames
(``benchmarks/body_flow.py``) this cuts the flow error's 90th percentile
from 0.620 to 0.359 px (median 0.187 to 0.157) for 10 ms per image pair.
With ``part_edges`` the pixels within ``edge`` px of a boundary between two
parts go too: there a patch straddles two motions (an arm before the chest,
a thigh against the pelvis), and on those renders such pixels err two to
three times as much as the rest.

The silhouette is drawn part by part, far to near (by each part's centre),
each part as its convex hull projected (the 2D hull of its projected
vertices): one polygon fill per part gives a label image, whose erosion and
dilation agree exactly where a pixel's neighbourhood sees one part only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import pinocchio as pin

from kctrack.body.body import Body
from kctrack.camera.camera import Camera
from kctrack.image_flow import LK_WINDOW, grid_flow, pixel_grid, point_flow


@dataclass(frozen=True)
class RegionFlowSettings:
    """``margin`` (share of the box added on each side), ``max_side`` [px], ``stride`` [px].

    ``edge`` [px of the scaled crop]: pixels nearer than this to the body's
    outline are dropped (module docstring), and with ``part_edges`` those as
    near to a boundary between two parts; -1 keeps every pixel of the box.
    """

    margin: float = 0.15
    max_side: int = 480
    stride: float = 3.0
    max_fb_error: float = 1.0
    edge: int = 4
    part_edges: bool = True
    #: "dis": a dense field over the crop, sampled; "lk": Lucas-Kanade at the kept pixels only
    method: str = "lk"


class BodyRegions:
    """The body's box in each camera at a pose, from a subset of its mesh vertices."""

    def __init__(self, body: Body, per_part: int = 200) -> None:
        self.body = body
        self.vertices = []
        self.hulls: list[np.ndarray] = []
        for part in body.parts:
            v = part.mesh.vertices
            step = max(1, len(v) // per_part)
            self.vertices.append(np.asarray(v[::step], float))
            self.hulls.append(np.asarray(part.mesh.convex_hull.vertices, float))
        #: each part's centre (its hull vertices' mean) [m, part frame]: the drawing order
        self.centres = [hull.mean(axis=0) for hull in self.hulls]

    def part_labels(
        self,
        q: np.ndarray | None,
        camera: Camera,
        box: tuple[int, int, int, int],
        shape: tuple[int, int],
        placements: list[pin.SE3] | None = None,
    ) -> np.ndarray:
        """The body's parts in ``box`` of ``camera`` at ``q``, as a label image of ``shape`` (h, w).

        0 off the body, ``1 + i`` where part ``i``'s projected convex hull is
        the nearest drawn (parts drawn far to near by their centres); uint8,
        or uint16 for a body of 255 parts or more; the box scaled to ``shape``.
        With the parts' ``placements`` given (computed once by the caller) the
        body's kinematics are not run, and worker threads may call it.
        """
        x0, y0, x1, y1 = box
        h, w = shape
        sx, sy = w / (x1 - x0), h / (y1 - y0)
        mask = np.zeros(shape, np.uint8 if len(self.hulls) < 255 else np.uint16)
        placements = placements or self.body.part_placements(q)
        eye = camera.center
        far = [
            -np.linalg.norm(M.act(c) - eye) for c, M in zip(self.centres, placements, strict=True)
        ]
        outlines = self.outlines(camera, placements, self.hulls)
        drawn = [i for i in np.argsort(far, kind="stable") if outlines[i] is not None]
        if not drawn:
            return mask
        # pixel centres: x_small + 0.5 = (x_full + 0.5 - x0) * s; 4 bits of subpixel
        uv = np.concatenate([outlines[i] for i in drawn])
        fixed = np.round(((uv + 0.5 - (x0, y0)) * (sx, sy) - 0.5) * 16).astype(np.int32)
        ends = np.cumsum([len(outlines[i]) for i in drawn])
        for i, polygon in zip(drawn, np.split(fixed, ends[:-1]), strict=True):
            cv2.fillConvexPoly(mask, polygon, int(i) + 1, lineType=cv2.LINE_8, shift=4)
        return mask

    def outlines(
        self, camera: Camera, placements: list[pin.SE3], points: list[np.ndarray] | None = None
    ) -> list[np.ndarray | None]:
        """Each part's outline in ``camera`` [px]: the 2D convex hull of its projected ``points``.

        ``points``: per part, in its frame (default: :attr:`vertices`); all
        are projected in one call and split back. None for a part with fewer
        than 3 points in front of the camera.
        """
        points = self.vertices if points is None else points
        worlds = [p @ M.rotation.T + M.translation for p, M in zip(points, placements, strict=True)]
        ends = np.cumsum([len(world) for world in worlds])
        world = np.concatenate(worlds)
        front = camera.in_front(world)
        uv = np.zeros((len(world), 2), np.float32)
        if front.all():
            uv[:] = camera.project(world)
        elif front.any():
            uv[front] = camera.project(world[front])
        outlines: list[np.ndarray | None] = []
        for seen, pixels in zip(np.split(front, ends[:-1]), np.split(uv, ends[:-1]), strict=True):
            if not seen.all():
                pixels = pixels[seen]
            hull = cv2.convexHull(pixels) if len(pixels) >= 3 else None
            outlines.append(None if hull is None else hull.reshape(-1, 2).astype(float))
        return outlines

    def box(
        self,
        q: np.ndarray | None,
        camera: Camera,
        margin: float,
        placements: list[pin.SE3] | None = None,
    ) -> tuple[int, int, int, int] | None:
        """``(x0, y0, x1, y1)`` of the body in ``camera``, with ``margin``; None if unseen."""
        placements = placements or self.body.part_placements(q)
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


def _usable(
    labels: Callable[[tuple[int, int]], np.ndarray] | None,
    shape: tuple[int, int],
    settings: RegionFlowSettings,
) -> np.ndarray | None:
    """Where in the scaled crop displacements are kept (module docstring), or None for all."""
    if labels is None or settings.edge < 0:
        return None
    parts = labels(shape)
    mask = parts if settings.part_edges else (parts > 0).astype(parts.dtype)
    if settings.edge > 0:
        size = 2 * settings.edge + 1
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
        # off the body (0) or near another label: the neighbourhood's min and max differ
        low = cv2.erode(mask, kernel)
        mask = np.where(low == cv2.dilate(mask, kernel), low, 0)
    return mask > 0


def region_flow(
    first: np.ndarray,
    second: np.ndarray,
    box: tuple[int, int, int, int],
    settings: RegionFlowSettings,
    labels: Callable[[tuple[int, int]], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Displacements in the crop ``box`` of two grey images, in full-image pixels (module doc).

    ``labels(shape)`` gives the body's part labels in the scaled crop
    (:meth:`BodyRegions.part_labels`); with it (and ``settings.edge`` >= 0)
    only pixels at least ``edge`` px inside it, and with ``part_edges`` as far
    from a boundary between parts, are returned. ``settings.method``: "lk"
    measures only those pixels (:func:`kctrack.image_flow.point_flow`), "dis" a
    dense field over the crop, sampled there (:func:`kctrack.image_flow.grid_flow`).
    """
    x0, y0, x1, y1 = box
    h, w = first.shape[:2]
    x1, y1 = min(x1, w), min(y1, h)
    # DIS wants contiguous images: a crop of a wider image is a strided view
    a = full_a = np.ascontiguousarray(first[y0:y1, x0:x1])
    b = full_b = np.ascontiguousarray(second[y0:y1, x0:x1])
    scale = min(1.0, settings.max_side / max(a.shape))
    shape = a.shape[:2]  # the scaled crop's, where the pixels are chosen
    if scale < 1.0:
        shape = (max(int(round(a.shape[0] * scale)), 8), max(int(round(a.shape[1] * scale)), 8))
        if settings.method != "lk":  # Lucas-Kanade measures them at full size
            a = cv2.resize(a, shape[::-1], interpolation=cv2.INTER_AREA)
            b = cv2.resize(b, shape[::-1], interpolation=cv2.INTER_AREA)
    sx, sy = shape[1] / (x1 - x0), shape[0] / (y1 - y0)
    mask = _usable(labels, shape, settings)
    max_fb = settings.max_fb_error * min(sx, sy)
    if settings.method == "lk":  # the pixels chosen in the scaled crop, measured at full size
        v, u = pixel_grid(shape, settings.stride)
        inside = np.ones(v.shape, bool) if mask is None else mask[v, u]
        points = np.column_stack([(u[inside] + 0.5) / sx - 0.5, (v[inside] + 0.5) / sy - 0.5])
        # each window reaches no further than the pixels' margin from the outline and the
        # part boundaries (``edge`` px of the scaled crop, in full-size pixels), and at most
        # LK_WINDOW: wider costs time for no better fit on real video (docs/benchmarks.md)
        margin = round(max(settings.edge, 2) / min(sx, sy))
        window = 2 * max(2, min(margin, LK_WINDOW // 2)) + 1
        uv, duv, weight = point_flow(full_a, full_b, points, settings.max_fb_error, window=window)
        return uv + np.array([x0, y0]), duv, weight
    else:
        uv, duv, weight = grid_flow(a, b, settings.stride, max_fb)
        if mask is not None:
            inside = mask[uv[:, 1].astype(int), uv[:, 0].astype(int)]
            uv, duv, weight = uv[inside], duv[inside], weight[inside]
    # pixel centres: x_full + 0.5 = (x_small + 0.5) / s + x0
    full = np.column_stack([(uv[:, 0] + 0.5) / sx - 0.5 + x0, (uv[:, 1] + 0.5) / sy - 0.5 + y0])
    return full, duv / np.array([sx, sy]), weight
