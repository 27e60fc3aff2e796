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

from kctrack.camera.camera import Camera
from kctrack.camera.rig import Rig
from kctrack.exceptions import InputError, SettingsError
from kctrack.io.observations import Observations
from kctrack.outputs import silenced_stderr
from kctrack.settings import FINEST_SCALE, SMOOTHNESS

#: images may differ from the calibrated size by this many pixels (1080 against 1088)
SIZE_TOLERANCE = 16

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}

# DIS's finest level and smoothness: kctrack.settings (measured in docs/benchmarks.md)


def _natural_key(path: Path) -> list[int | str]:
    """Sort key of a file name with its runs of digits compared as numbers."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]


def read_frames(
    source: str | Path, colour: bool = False, threads: int | None = None
) -> Iterator[np.ndarray]:
    """Grey (or, with ``colour``, BGR) 8-bit images from a folder of images or a video file.

    A folder's images come in natural order of their names (``frame2`` before
    ``frame10``), as image sequences are numbered with or without zero padding.
    ``threads``: the video decoder's threads (None: the backend's choice, as
    many as cores); one decoder per camera on a machine with few cores is
    cheapest with 1 (an HD H.264 image: 5.1 ms of CPU against 6.4 with 2, on
    a 2-core AMD EPYC).
    """
    source = Path(source)
    if source.is_dir():
        images = (p for p in source.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        files = sorted(images, key=_natural_key)
        if not files:
            raise InputError("no image files (png, jpg, bmp, tif) in the folder", source)
        for path in files:
            with silenced_stderr():
                image = cv2.imread(str(path), cv2.IMREAD_COLOR if colour else cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise InputError("cannot read image", path)
            yield image
        return
    if not source.is_file():
        raise InputError("image folder or video not found", source)
    params = [] if threads is None else [cv2.CAP_PROP_N_THREADS, max(int(threads), 1)]
    with silenced_stderr():
        capture = cv2.VideoCapture(str(source), cv2.CAP_ANY, params)
        if not capture.isOpened() and params:  # a backend that takes no thread count
            capture = cv2.VideoCapture(str(source))
    if not capture.isOpened():
        raise InputError("cannot open as a video", source)
    try:
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            if colour:
                yield frame if frame.ndim == 3 else cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
            else:
                yield cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
    finally:
        capture.release()


def pixel_grid(shape: tuple[int, ...], stride: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns ``(v, u)`` of whole pixels every ``stride`` (rounded), 2-D arrays."""
    h, w = shape[:2]
    rows = np.unique(np.clip(np.rint(np.arange(0, h, stride)), 0, h - 1).astype(int))
    cols = np.unique(np.clip(np.rint(np.arange(0, w, stride)), 0, w - 1).astype(int))
    return np.meshgrid(rows, cols, indexing="ij")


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
        raise InputError(f"images differ in size: {first.shape} and {second.shape}")
    if finest_scale < 0:
        raise SettingsError(f"finest_scale must be >= 0, got {finest_scale}")
    if not smoothness >= 0.0:
        raise SettingsError(f"smoothness must be >= 0, got {smoothness}")
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    dis.setFinestScale(int(finest_scale))
    dis.setVariationalRefinementAlpha(float(smoothness))
    forward = dis.calc(first, second, None)
    backward = dis.calc(second, first, None)
    v, u = pixel_grid(first.shape, stride)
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
    keep, weight = _fb_weight(fb_error, max_fb_error, fb_scale)
    uv = np.column_stack([u[keep], v[keep]]).astype(float)
    return uv, duv[keep].astype(float), weight


def _fb_weight(fb_error: np.ndarray, max_fb_error: float, fb_scale: float) -> tuple:
    """Kept rows (forward-backward error finite and within ``max_fb_error``) and their weights."""
    keep = np.isfinite(fb_error) & (fb_error <= max_fb_error)
    weight = np.clip(np.exp(-((fb_error[keep] / fb_scale) ** 2)), 1e-3, 1.0)
    return keep, weight


#: pyramidal Lucas-Kanade: widest window [px], pyramid levels above the image
LK_WINDOW, LK_LEVELS = 15, 3
#: each level's iterations stop after 20 or below a 0.03 px update: on the rendered HD pairs
#: of ``benchmarks/body_flow.py`` the error is the same as with 30 and 0.01 px (median
#: 0.122 px, 90th percentile 0.305 against 0.123 and 0.309) for a fifth less time
LK_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 0.03)
#: smallest eigenvalue of a window's gradient matrix (per pixel, OpenCV's scaling) kept
LK_MIN_EIGEN = 1e-3


def point_flow(
    first: np.ndarray,
    second: np.ndarray,
    points: np.ndarray,
    max_fb_error: float = 1.0,
    fb_scale: float = 0.5,
    window: int = LK_WINDOW,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Displacements of ``first`` -> ``second`` at ``points`` only: pyramidal Lucas-Kanade.

    OpenCV's ``calcOpticalFlowPyrLK`` forward from ``points`` (N, 2) [px],
    then backward from where they went; a point is kept when both converge,
    its window has texture (smallest gradient eigenvalue over
    :data:`LK_MIN_EIGEN`) and it comes back within ``max_fb_error`` px,
    weighted as :func:`grid_flow` weights. ``window`` [px, odd]: the side of
    the square each point is matched by. Returns ``uv``, ``duv`` and weights.
    """
    if first.shape != second.shape:
        raise InputError(f"images differ in size: {first.shape} and {second.shape}")
    if not len(points):
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
    p0 = np.ascontiguousarray(points, np.float32).reshape(-1, 1, 2)
    lk = dict(
        winSize=(int(window), int(window)),
        maxLevel=LK_LEVELS,
        criteria=LK_CRITERIA,
        flags=cv2.OPTFLOW_LK_GET_MIN_EIGENVALS,
        minEigThreshold=LK_MIN_EIGEN,
    )
    fb_error = np.full(len(p0), np.nan)
    # the texture test first, alone: OpenCV tests each window's smallest eigenvalue at the
    # full-resolution level only after matching it through the coarser ones, and computes
    # it around the starting point, whatever the guess; one level-0 pass with one iteration
    # gives the same verdict, so the pyramid matching runs on textured windows only
    screen = dict(lk, maxLevel=0, criteria=(cv2.TERM_CRITERIA_COUNT, 1, 0.0))
    _, textured, _ = cv2.calcOpticalFlowPyrLK(first, second, p0, None, **screen)
    rows = np.flatnonzero(textured.ravel())
    p1 = p0.copy()
    if len(rows):
        p1[rows], ok1, _ = cv2.calcOpticalFlowPyrLK(first, second, p0[rows], None, **lk)
        rows = rows[ok1.ravel() == 1]  # backward from the points that converged only
    if len(rows):
        back, ok2, _ = cv2.calcOpticalFlowPyrLK(second, first, p1[rows], None, **lk)
        error = np.linalg.norm((back - p0[rows]).reshape(-1, 2), axis=1)
        fb_error[rows] = np.where(ok2.ravel() == 1, error, np.nan)
    keep, weight = _fb_weight(fb_error, max_fb_error, fb_scale)
    uv = p0.reshape(-1, 2)[keep].astype(float)
    return uv, (p1 - p0).reshape(-1, 2)[keep].astype(float), weight


def check_size(image: np.ndarray, camera: Camera, source: str | Path) -> bool:
    """Refuse images whose size is not the calibration's; True when a few pixels off."""
    h, w = image.shape[:2]
    cw, ch = camera.size
    if abs(w - cw) > SIZE_TOLERANCE or abs(h - ch) > SIZE_TOLERANCE:
        raise InputError(
            f"images are {w} x {h} px, camera {camera.name!r} is calibrated for {cw:g} x {ch:g}",
            source,
        )
    return (w, h) != (int(cw), int(ch))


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
    counts = {}
    for name, source in sources.items():
        k = rig.index(name)
        previous = None
        f = -1
        for f, image in enumerate(read_frames(source)):
            if f == 0:
                check_size(image, rig.cameras[k], source)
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
        counts[name] = f + 1
    if len(set(counts.values())) > 1:
        shown = ", ".join(f"{n} {c}" for n, c in counts.items())
        raise InputError(f"the cameras have different numbers of images ({shown})")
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
