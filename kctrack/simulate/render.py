"""Synthetic camera images of a posed body, by ray casting, for testing the video pipeline.

Every pixel's ray (through the camera's distortion model) is cast onto the
body; a hit takes the value of a smooth procedural texture fixed to the
part's surface (so brightness constancy holds exactly as the body moves), a
miss the value of a static background texture. The images feed
``kctrack flow``; no lighting or blur is modelled.
"""

from __future__ import annotations

import numpy as np

from kctrack.association import RayCaster
from kctrack.body.body import Body
from kctrack.camera.camera import Camera
from kctrack.camera.rig import Rig


def surface_texture(points: np.ndarray, part: np.ndarray) -> np.ndarray:
    """Grey values (N,) in [0, 255] of a band-limited texture on part-frame points [m]."""
    x, y, z = points[:, 0] * 60.0, points[:, 1] * 60.0, points[:, 2] * 60.0
    phase = part * 1.7
    value = (
        np.sin(x + phase) * np.cos(1.3 * y - phase)
        + np.sin(0.8 * y + 1.1 * z + 2 * phase)
        + np.cos(1.2 * z - 0.7 * x)
    )
    return 127.5 + 40.0 * value


def background_texture(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Grey values of the static background at pixel coordinates."""
    return 127.5 + 35.0 * (np.sin(u * 0.31) * np.cos(v * 0.23) + np.sin((u + v) * 0.17))


def render(caster: RayCaster, body: Body, q: np.ndarray, rig: Rig, camera: int) -> np.ndarray:
    """An 8-bit grey image (height, width) of ``body`` at ``q`` seen by ``rig.cameras[camera]``."""
    cam: Camera = rig.cameras[camera]
    width, height = int(round(cam.size[0])), int(round(cam.size[1]))
    v, u = np.mgrid[0:height, 0:width]
    pixels = np.column_stack([u.ravel(), v.ravel()]).astype(float)
    hits = caster.cast_pixels(body.part_placements(q), rig, np.full(len(pixels), camera), pixels)
    image = background_texture(pixels[:, 0], pixels[:, 1])
    image[hits.hit] = surface_texture(hits.local[hits.hit], hits.part[hits.hit])
    return np.clip(image, 0, 255).astype(np.uint8).reshape(height, width)
