"""Synthetic 2D detections of a moving body, as a whole-body pose detector gives them.

The body's keypoints (a :class:`~kctrack.keypoints.keypoint_map.KeypointMap`)
are projected at the true poses with Gaussian noise; a share is missing
(c = 0), a share is junk anywhere in the image, and a second person, the
same body moving otherwise and standing apart, is listed too, in random
order. With ``swap``, a share of the views mixes up the person's sides as
real detectors do: half of them the legs' (hips down), half the whole
person's. Written as Pose2Sim lays detections out (contract section 5).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.io.openpose import write_openpose_json
from kctrack.keypoints.keypoint_map import KeypointMap
from kctrack.simulate.motion import smooth_motion


@dataclass
class DetectorSettings:
    """Detector errors: ``noise`` [px] per axis, shares, a distractor.

    ``missing``, ``junk`` and ``swap`` are shares of keypoints, keypoints and
    views (sides mixed up).
    """

    noise: float = 3.0
    missing: float = 0.1
    junk: float = 0.02
    swap: float = 0.0
    distractor: bool = True
    distractor_offset: tuple[float, float, float] = (0.0, 1.6, 0.0)


def _detect(
    kmap: KeypointMap,
    body: Body,
    rig: Rig,
    q: np.ndarray,
    count: int,
    rng: np.random.Generator,
    settings: DetectorSettings,
) -> list[np.ndarray]:
    """One person's detections ``(count, 3)`` per camera (all c = 0 if out of view)."""
    world = kmap.on_body(body).world_points(body, q)
    out = []
    for cam in rig:
        person = np.zeros((count, 3))
        front = cam.in_front(world)
        if front.any():
            uv = np.full((len(world), 2), np.nan)
            uv[front] = cam.project(world[front]) + rng.normal(0, settings.noise, (front.sum(), 2))
            seen = front & cam.in_image(np.nan_to_num(uv, nan=-1e9))
            seen &= rng.uniform(size=len(world)) >= settings.missing
            junk = seen & (rng.uniform(size=len(world)) < settings.junk)
            uv[junk] = rng.uniform((0, 0), cam.size, (junk.sum(), 2))
            person[kmap.indices[seen], :2] = uv[seen]
            person[kmap.indices[seen], 2] = rng.uniform(0.5, 1.0, seen.sum())
            if settings.swap > 0 and rng.uniform() < settings.swap:  # no draw when 0
                person = sides_swapped(kmap, person, legs_only=rng.uniform() < 0.5)
        out.append(person)
    return out


def sides_swapped(kmap: KeypointMap, person: np.ndarray, legs_only: bool) -> np.ndarray:
    """``person`` (N, 3) with its left/right pairs exchanged: the legs' or all of them."""
    legs = ("hip", "knee", "ankle", "toe", "heel")
    out = person.copy()
    for a, b in kmap.mirror_pairs:
        if legs_only and not any(w in kmap.names[a].lower() for w in legs):
            continue
        i, j = kmap.indices[a], kmap.indices[b]
        out[[i, j]] = person[[j, i]]
    return out


def simulate_detections(
    body: Body,
    rig: Rig,
    qs: np.ndarray,
    kmap: KeypointMap,
    rng: np.random.Generator,
    settings: DetectorSettings | None = None,
    fps: float = 30.0,
    count: int | None = None,
) -> list[list[np.ndarray]]:
    """Per image, per camera, the people detected ``(P, N, 3)`` (see module docstring).

    ``count`` is the detector's number of keypoints ``N`` (a whole-body
    detector lists all 133 whether mapped or not); default: the map's
    largest index + 1.
    """
    settings = settings or DetectorSettings()
    count = count or int(kmap.indices.max()) + 1
    others = None
    if settings.distractor:  # the same body, moving otherwise, standing apart
        others = smooth_motion(
            body, len(qs), fps, rng, amplitude=0.3, base_speed=0.2, q_start=qs[0]
        )
        others[:, :3] += np.asarray(settings.distractor_offset, float)
    frames = []
    for f, q in enumerate(qs):
        people = [_detect(kmap, body, rig, q, count, rng, settings)]
        if others is not None:
            people.append(_detect(kmap, body, rig, others[f], count, rng, settings))
        per_camera = []
        for c in range(len(rig)):
            seen = [p[c] for p in people if (p[c][:, 2] > 0).any()]
            order = rng.permutation(len(seen))
            per_camera.append(np.array([seen[k] for k in order]).reshape(-1, count, 3))
        frames.append(per_camera)
    return frames


def write_detections(folder: str | Path, rig: Rig, frames: list[list[np.ndarray]]) -> Path:
    """Write ``folder/<camera>_json/<camera>.<frame>.json`` as Pose2Sim names them."""
    folder = Path(folder)
    for c, cam in enumerate(rig):
        sub = folder / f"{cam.name}_json"
        sub.mkdir(parents=True, exist_ok=True)
        for f, per_camera in enumerate(frames):
            write_openpose_json(sub / f"{cam.name}.{f:05d}.json", list(per_camera[c]))
    return folder
