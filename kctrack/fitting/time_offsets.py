r"""Each camera's time offset against the first camera, from the tracked person.

Camera ``c``'s image ``j`` shows the moment of the first camera's image
:math:`j + \delta_c` (contract section 8; :math:`\delta_0 = 0`). The body's
keypoints :math:`X(\tau)` are known on the first camera's clock at its
images (a pose fitted per image) and taken piecewise linear in between. Each
offset minimises its camera's robust keypoint cost

.. math::

    E_c(\delta) = \sum_{j, k} w_{jk}\, \rho\big(\| \pi_c(X_k(j + \delta)) - u_{jk} \|\big),

by Gauss-Newton on the scalar :math:`\delta`, whose derivative is the
pixel velocity of the paper's eq. (7)-(8),
:math:`\partial \pi_c / \partial \delta = C^c(X)\, \dot X` with
:math:`\dot X = X_{a+1} - X_a` on :math:`[a, a + 1]`
(:func:`offset_residuals`). A camera late by more than an image is first
placed by the whole-image shift of least cost (within :data:`SEARCH` images).

The poses and the offsets are then refined by blocks: the poses refitted with
every camera's keypoints taken at its offset
(:class:`kctrack.keypoints.shifted.ShiftedKeypoints`), the offsets
re-estimated one camera after the other (each against poses fitted without
its keypoints when there are three cameras or more), until no offset moves
by more than :data:`TOLERANCE` or a tenth of its standard deviation in a
round. Each camera's image shift found beside its offset is taken off its
keypoints in the next rounds' poses, so that a turned camera does not drag
the others. The standard deviation is the jackknife's over 5 blocks of
consecutive images, which, unlike the Gauss-Newton curvature, does not take
the errors of neighbouring images for independent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.camera import Camera
from kctrack.camera.projection_jacobian import pixel_jacobian_wrt_point
from kctrack.camera.rig import Rig
from kctrack.exceptions import KctrackError
from kctrack.fitting.cameras import camera_rows, chosen_views
from kctrack.fitting.start_pose import fit_keypoints, fit_start_pose, keypoint_term
from kctrack.keypoints.keypoint_map import BodyKeypoints
from kctrack.keypoints.shifted import ShiftedKeypoints, overlap
from kctrack.solver.robust import DEFAULT_K, median_and_scale, robust_weights

#: whole-image shifts tried first, either way [images]
SEARCH = 10
#: at least this many images must overlap; an offset less certain than this is refused
MIN_IMAGES = 20
MAX_STD = 0.5
BLOCKS = 5
#: with two cameras, the share of its confidence the measured camera keeps in the poses
#: it is measured against (measured, rendered, an offset of 1.3: 1.205 at 1, 1.261 at 0.1)
LENT = 0.1
#: images the track is smoothed over before offsets are measured against it
WINDOW = 9
#: rounds stop when no offset moves more than this [images] or this share of its
#: standard deviation in one
TOLERANCE = 0.005
SETTLED = 0.1


class SyncError(KctrackError):
    """The trial cannot determine a camera's time offset."""


@dataclass(frozen=True)
class TimeOffsets:
    """Per camera the offset [images] (first camera 0) and its standard deviation."""

    offsets: np.ndarray
    std: np.ndarray
    rounds: int


def smoothed(points: list[np.ndarray]) -> np.ndarray:
    """Keypoint positions ``(T, K, 3)`` smoothed over :data:`WINDOW` images (Savitzky-Golay).

    Each image's pose carries its own noise, and the pixel velocity is the
    difference of two neighbours: unsmoothed, the noise of the position a
    residual is taken at is also in its derivative, with the opposite sign,
    and biases every offset the same way (measured: +0.04 to +0.14 image at
    1 px keypoint noise on rendered data).
    """
    points = np.asarray(points)
    if len(points) < WINDOW:
        return points
    from scipy.signal import savgol_filter  # scipy.signal costs 0.5 s to import: --sync only

    return savgol_filter(points, WINDOW, 2, axis=0)


def offset_residuals(
    camera: Camera, track: np.ndarray, image: np.ndarray, index: np.ndarray, uv: np.ndarray,
    delta: float,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Residuals ``(N, 2)`` [px] of camera image ``image`` (N,) at offset ``delta``, and d/d delta.

    ``track`` ``(T, K, 3)`` holds the keypoints at the first camera's images
    ``0 .. T-1``; rows outside it or behind the camera are NaN.
    """
    tau = image + delta
    a = np.floor(tau).astype(int)
    inside = (a >= 0) & (a + 1 < len(track))
    r = np.full(uv.shape, np.nan)
    dr = np.full(uv.shape, np.nan)
    if not inside.any():
        return r, dr
    a_in, k_in = a[inside], index[inside]
    w = (tau[inside] - a_in)[:, None]
    X0, X1 = track[a_in, k_in], track[a_in + 1, k_in]
    X = (1 - w) * X0 + w * X1
    front = camera.in_front(X)
    rows = np.flatnonzero(inside)[front]
    X, velocity = X[front], (X1 - X0)[front]
    r[rows] = camera.project(X) - uv[rows]
    dr[rows] = np.einsum("nij,nj->ni", pixel_jacobian_wrt_point(camera, X), velocity)
    return r, dr


def _estimate(
    camera: Camera, track: np.ndarray, obs: tuple, delta: float, iterations: int = 8
) -> tuple[float, float, np.ndarray]:
    r"""Robust Gauss-Newton on one camera's offset from ``delta``, with a constant image shift.

    Returns the offset, its standard deviation from the curvature (infinite
    where the person does not move in the camera's view) and the shift [px].

    The shift :math:`b` (2,) [px] is a nuisance unknown beside :math:`\delta`:
    a small error of the camera's calibration moves every keypoint alike, and
    where the person keeps moving one way in the image it would otherwise be
    taken for a time offset.
    """
    image, index, uv, conf = obs
    bias = np.zeros(2)
    std = np.inf
    for _ in range(iterations):
        r, dr = offset_residuals(camera, track, image, index, uv, delta)
        ok = np.isfinite(r).all(axis=1) & np.isfinite(dr).all(axis=1)
        if ok.sum() < 10:
            break
        r = r[ok] + bias
        norms = np.linalg.norm(r, axis=1)
        _, sigma = median_and_scale(norms, 0.05)
        w = conf[ok] * robust_weights(norms, DEFAULT_K["cauchy"] * sigma, "cauchy")
        J = np.concatenate([dr[ok][:, :, None], np.broadcast_to(np.eye(2), (ok.sum(), 2, 2))], 2)
        H = np.einsum("n,nai,naj->ij", w, J, J)
        g = np.einsum("n,nai,na->i", w, J, r)
        if np.linalg.cond(H) > 1e12:
            std = np.inf
            break
        std = float(np.sqrt(np.linalg.inv(H)[0, 0])) * sigma
        step = -np.linalg.solve(H, g)
        delta += float(np.clip(step[0], -0.5, 0.5))
        bias += step[1:]
        if abs(step[0]) < 1e-4:
            break
    return delta, std, bias


def _cost(camera: Camera, track: np.ndarray, obs: tuple, delta: float) -> float:
    """The median residual [px] of one camera at ``delta`` (the whole-image search's cost)."""
    r, _ = offset_residuals(camera, track, obs[0], obs[1], obs[2], delta)
    norms = np.linalg.norm(r, axis=1)
    norms = norms[np.isfinite(norms)]
    return float(np.median(norms)) if len(norms) >= 10 else np.inf


def _observations(views: list[list[np.ndarray | None]], c: int, frames: range, offset: float):
    """Camera ``c``'s chosen detections as (camera image, keypoint, uv, confidence) rows.

    ``views`` are at the first camera's images ``frames``; the camera's own
    (fractional) image is that minus its ``offset``.
    """
    image, index, uv, conf = camera_rows(views, c)
    return frames.start + image - offset, index, uv, conf


def _track(
    body: Body,
    rig: Rig,
    kp: BodyKeypoints,
    source: ShiftedKeypoints,
    frames: range,
    qs: list[np.ndarray],
    without: int,
) -> tuple[list[np.ndarray], list[list[np.ndarray | None]]]:
    """Poses at ``frames`` fitted without camera ``without``'s keypoints, and every camera's views.

    With two cameras, ``without`` keeps :data:`LENT` of its confidence. Each
    pose starts from ``qs`` (when it has one per image) or the last one.
    """
    out, views = [], []
    q = None
    for n, t in enumerate(frames):
        detections = source.detections(t)
        mapped = [kp.select(p) if p.size else np.zeros((0, len(kp), 3)) for p in detections]
        used = list(mapped)
        if len(rig) >= 3:
            used[without] = np.zeros((0, len(kp), 3))
        elif mapped[without].size:  # two cameras: the measured one only lends depth
            used[without] = mapped[without].copy()
            used[without][:, :, 2] *= LENT

        start = qs[n] if len(qs) == len(frames) else q
        if start is None:
            others = [np.zeros((0, 0, 3)) if c == without and len(rig) >= 3 else d
                      for c, d in enumerate(detections)]  # fmt: skip
            start = fit_start_pose(body, rig, kp, others, starts=2).q
        view = chosen_views(kp, rig, start, body, used)
        q = fit_keypoints(body, keypoint_term(kp, rig, view), start, rounds=1)[0]
        out.append(q)
        views.append(chosen_views(kp, rig, q, body, mapped))
    return out, views


def estimate_offsets(
    body: Body,
    rig: Rig,
    kp: BodyKeypoints,
    source,
    counts: list[int],
    images: int | None = None,
    rounds: int = 12,
) -> TimeOffsets:
    """Each camera's offset against the first and its standard deviation (module doc).

    ``source(c, j)``: camera ``c``'s people ``(P, K, 3)`` in its image ``j``
    (:meth:`BodyKeypoints.select` maps them); ``counts`` per camera its number
    of images; ``images``: at most this many images, from the first that
    every camera has (None: all). With three cameras or more, a camera's
    offset is measured against the poses the others give (so it does not
    pull them its way); with two, against poses to which it lends only
    :data:`LENT` of its confidence (the depth the other camera lacks).
    """
    offsets = np.zeros(len(rig))
    starts: dict[int, list[np.ndarray]] = {}
    tracks: dict[int, tuple[np.ndarray, list, range]] = {}
    done, history = 0, [offsets]
    shifts = np.zeros((len(rig), 2))  # each camera's image shift, taken off its keypoints

    def whole_image_shifts(c: int) -> list[int]:
        """Whole-image shifts of camera ``c`` that leave :data:`MIN_IMAGES` images in common."""
        out = []
        for s in range(-SEARCH, SEARCH + 1):
            trial = offsets.copy()
            trial[c] = s
            if len(overlap(counts, trial)) >= MIN_IMAGES:
                out.append(s)
        return out or [0]

    def span() -> range:
        frames = overlap(counts, offsets)
        return frames if images is None else frames[:images]

    for done in range(1, rounds + 1):
        frames = span()
        if len(frames) < MIN_IMAGES:
            raise SyncError(
                f"cannot synchronise the cameras: {len(frames)} images overlap in time; "
                f"synchronising needs {MIN_IMAGES}"
            )
        moved, spread = np.zeros(len(rig)), np.zeros(len(rig))
        for c in range(1, len(rig)):  # Gauss-Seidel: each camera with the others' newest
            frames = span()
            shifted = ShiftedKeypoints(source, counts, offsets, shifts)
            qs, views = _track(body, rig, kp, shifted, frames, starts.get(c, []), c)
            starts[c] = qs
            track = np.full((frames.stop, len(kp), 3), np.nan)
            track[frames.start :] = smoothed([kp.world_points(body, q) for q in qs])
            tracks[c] = (track, views, frames)
            obs = _observations(views, c, frames, offsets[c])
            guess = offsets[c]
            if done == 1:  # a whole-image shift first, where one fits clearly better than none
                cam = rig.cameras[c]
                costs = {s: _cost(cam, track, obs, float(s)) for s in whole_image_shifts(c)}
                best = min(costs, key=costs.__getitem__)
                guess = float(best) if costs[best] < 0.9 * costs[0] else 0.0
            new, _, shift = _estimate(rig.cameras[c], track, obs, guess)
            shifts[c] = shifts[c] + shift  # on top of the shift already taken off
            sd = _jackknife(rig, c, track, views, frames, new)
            if not sd <= MAX_STD:  # each round: a person who barely moves leads the rounds astray
                _refuse(rig.names[c], sd)
            moved[c], spread[c] = abs(new - offsets[c]), sd
            offsets = offsets.copy()
            offsets[c] = new
        history.append(offsets)
        if done > 1 and (moved < np.maximum(TOLERANCE, SETTLED * spread)).all():
            break
    else:  # rounds that settle into a small cycle: its middle
        offsets = 0.5 * (history[-1] + history[-2])
    std = np.zeros(len(rig))
    for c in range(1, len(rig)):
        std[c] = _jackknife(rig, c, *tracks[c], offsets[c])
        if not std[c] <= MAX_STD:
            _refuse(rig.names[c], std[c])
        if moved[c] > max(std[c], TOLERANCE):  # still wandering: nothing in the images pins it
            raise SyncError(
                f"cannot synchronise camera {rig.names[c]}: its offset still moved by "
                f"{moved[c]:.2f} images in the last of {rounds} rounds, more than its "
                f"+- {std[c]:.2f} (the person barely moves in its view?)"
            )
    return TimeOffsets(offsets, std, done)


def _refuse(camera: str, std: float) -> None:
    """Refuse a camera whose offset the trial does not determine."""
    known = "not at all" if not np.isfinite(std) else f"to +- {std:.2f} images only"
    raise SyncError(
        f"cannot synchronise camera {camera}: its offset is known {known} (the person barely "
        f"moves in its view?); synchronising needs +- {MAX_STD}"
    )


def _jackknife(
    rig: Rig, c: int, track: np.ndarray, views: list, frames: range, offset: float
) -> float:
    """Camera ``c``'s offset's standard deviation [images].

    The jackknife's over :data:`BLOCKS` image blocks, or the curvature's where
    that is larger (a person who does not move).
    """
    edges = np.linspace(frames.start, frames.stop, BLOCKS + 1)
    obs = _observations(views, c, frames, offset)
    reference = obs[0] + offset
    estimates = []
    for b in range(BLOCKS):
        keep = (reference < edges[b]) | (reference >= edges[b + 1])
        estimates.append(_estimate(rig.cameras[c], track, tuple(x[keep] for x in obs), offset))
    e = np.array([x[0] for x in estimates])
    jackknife = float(np.sqrt((BLOCKS - 1) / BLOCKS * np.sum((e - e.mean()) ** 2)))
    curvature = _estimate(rig.cameras[c], track, obs, offset)[1]
    return max(jackknife, curvature)
