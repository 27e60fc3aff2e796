r"""Observations from images: dense optical flow sampled on a grid (OpenCV DIS).

For each camera and each pair of consecutive images, OpenCV's DIS optical
flow (its "medium" preset, refined down to the full image resolution and
with a lighter variational smoothing by default: ``finest_scale`` 0,
``smoothness`` 5) is computed forwards and backwards; flow vectors are
sampled on a pixel grid, and each is weighted by its forward-backward consistency
:math:`w = \exp(-(e_{fb} / \tau)^2)`, rows with :math:`e_{fb}` above
``max_fb_error`` being dropped (tau = ``fb_scale``, 0.5 px). The result is
the contract's observation table, ready for ``kctrack track``; pixels off the
body are left in, since the tracker ignores pixels whose ray misses the body.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

import cv2
import numpy as np

from kctrack.camera.calibration import Rig
from kctrack.exceptions import InputError
from kctrack.observations import Observations

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}

#: DIS's finest pyramid level by default: 0 is the full resolution. The "medium"
#: preset stops at 1 (half resolution), 4x faster (16.5 against 68 ms per 640x480
#: flow here), but on examples/video_pipeline.py (both with the preset's smoothness
#: 20) the track then drifts twice as far (joint RMS 3.47 against 1.74 deg over 15
#: frames; 3.76 against 2.99 deg with image noise of 3 grey levels and a 0.7 px blur).
FINEST_SCALE = 0

#: Weight of DIS's variational refinement smoothness term (OpenCV's alpha; the
#: presets use 20). On examples/video_pipeline.py lighter smoothing gives noisier
#: but, for the tracker, better flow: with 5 against 20 the flow's median error
#: grows (0.072 against 0.057 px) while the track's joint RMS falls (1.31 against
#: 1.74 deg); 2.28 against 2.99 deg with image noise of 3 grey levels and a 0.7 px
#: blur, 3.81 against 4.16 deg with 8 grey levels and a 1 px blur. Our reading,
#: not isolated: the robust least squares averages independent errors over
#: thousands of vectors, but not the correlated errors that smoothing makes.
SMOOTHNESS = 5.0


def _natural_key(path: Path) -> list[int | str]:
    """Sort key of a file name with its runs of digits compared as numbers."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]


def read_frames(source: str | Path) -> Iterator[np.ndarray]:
    """Grey 8-bit images from a folder of images or a video file.

    A folder's images come in natural order of their names (``frame2`` before
    ``frame10``), as image sequences are numbered with or without zero padding.
    """
    source = Path(source)
    if source.is_dir():
        images = (p for p in source.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        files = sorted(images, key=_natural_key)
        if not files:
            raise InputError("no image files (png, jpg, bmp, tif) in the folder", source)
        for path in files:
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise InputError("cannot read image", path)
            yield image
        return
    if not source.is_file():
        raise InputError("image folder or video not found", source)
    capture = cv2.VideoCapture(str(source))
    if not capture.isOpened():
        raise InputError("cannot open as a video", source)
    try:
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            yield cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
    finally:
        capture.release()


def grid_flow(
    first: np.ndarray,
    second: np.ndarray,
    stride: float,
    max_fb_error: float = 1.0,
    fb_scale: float = 0.5,
    finest_scale: int = FINEST_SCALE,
    smoothness: float = SMOOTHNESS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flow of ``first`` -> ``second`` on a pixel grid: positions, displacements, weights.

    ``finest_scale`` is DIS's finest pyramid level (0: full resolution),
    ``smoothness`` the weight of its variational refinement's smoothness term.
    Returns ``uv`` (N, 2), ``duv`` (N, 2) [px] and weights (N,) in (0, 1].
    """
    if first.shape != second.shape:
        raise ValueError(f"images differ in size: {first.shape} and {second.shape}")
    if finest_scale < 0:
        raise ValueError(f"finest_scale must be >= 0, got {finest_scale}")
    if not smoothness >= 0.0:
        raise ValueError(f"smoothness must be >= 0, got {smoothness}")
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    dis.setFinestScale(int(finest_scale))
    dis.setVariationalRefinementAlpha(float(smoothness))
    forward = dis.calc(first, second, None)
    backward = dis.calc(second, first, None)
    h, w = first.shape
    # whole pixels every ``stride`` (rounded when the stride is fractional), where the
    # flow field is sampled
    rows = np.unique(np.clip(np.rint(np.arange(0, h, stride)), 0, h - 1).astype(int))
    cols = np.unique(np.clip(np.rint(np.arange(0, w, stride)), 0, w - 1).astype(int))
    v, u = np.meshgrid(rows, cols, indexing="ij")
    grid = v.shape  # remap's maps keep this 2-D shape: OpenCV limits each side to 32767
    duv = forward[v.ravel(), u.ravel()]
    u, v = u.ravel().astype(np.float32), v.ravel().astype(np.float32)
    # backward flow at the forward-displaced position, bilinear
    map_x = (u + duv[:, 0]).reshape(grid)
    map_y = (v + duv[:, 1]).reshape(grid)
    back = cv2.remap(
        backward,
        map_x,
        map_y,
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=(np.nan, np.nan),
    ).reshape(-1, 2)
    fb_error = np.linalg.norm(duv + back, axis=1)
    keep = np.isfinite(fb_error) & (fb_error <= max_fb_error)
    weight = np.exp(-((fb_error[keep] / fb_scale) ** 2))
    weight = np.clip(weight, 1e-3, 1.0)
    uv = np.column_stack([u[keep], v[keep]]).astype(float)
    return uv, duv[keep].astype(float), weight


def observations_from_images(
    rig: Rig,
    sources: Mapping[str, str | Path],
    stride: float = 4.0,
    max_fb_error: float = 1.0,
    progress: Callable[[str, int], None] | None = None,
    finest_scale: int = FINEST_SCALE,
    smoothness: float = SMOOTHNESS,
) -> Observations:
    """The observation table of image sequences, one source per camera name of ``rig``."""
    columns: dict[str, list[np.ndarray]] = {k: [] for k in ("frame", "camera", "uv", "duv", "w")}
    for name, source in sources.items():
        k = rig.index(name)
        previous = None
        for f, image in enumerate(read_frames(source)):
            if previous is not None:
                uv, duv, weight = grid_flow(
                    previous,
                    image,
                    stride,
                    max_fb_error,
                    finest_scale=finest_scale,
                    smoothness=smoothness,
                )
                columns["frame"].append(np.full(len(uv), f - 1))
                columns["camera"].append(np.full(len(uv), k))
                columns["uv"].append(uv)
                columns["duv"].append(duv)
                columns["w"].append(weight)
                if progress is not None:
                    progress(name, f)
            previous = image
    if not columns["frame"]:
        raise InputError("fewer than two images per camera: no displacement to measure")
    return Observations(
        np.concatenate(columns["frame"]),
        np.concatenate(columns["camera"]),
        np.concatenate(columns["uv"]),
        np.concatenate(columns["duv"]),
        np.concatenate(columns["w"]),
        rig.names,
    )
