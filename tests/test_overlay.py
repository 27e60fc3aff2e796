"""Overlay drawing: the person the body follows in red, anybody else faded."""

from __future__ import annotations

import numpy as np

from kctrack.trial.overlay import person_used


def test_the_person_used_is_the_one_nearest_the_drawn_body():
    rng = np.random.default_rng(0)
    projected = rng.uniform(100, 400, (12, 2))
    indices = np.arange(3, 15)
    near = np.zeros((20, 3))
    near[indices, :2] = projected + rng.normal(0, 3, (12, 2))
    near[indices, 2] = 0.8
    far = near.copy()
    far[indices, :2] += 150.0  # a bystander
    far[indices[:6], :2] = projected[:6]  # who agrees with half the body
    for people, used in ((np.stack([far, near]), 1), (np.stack([near, far]), 0)):
        assert person_used(people, projected, indices) == used
    undetected = near.copy()
    undetected[:, 2] = 0.0
    assert person_used(undetected[None], projected, indices) is None
    assert person_used(np.zeros((0, 0, 3)), projected, indices) is None


def test_the_overlay_writer_keeps_every_frame_in_order(tmp_path):
    """Frames drawn and encoded in the worker: all there, in order, readable by OpenCV."""
    import cv2

    from kctrack.trial.overlay import OverlayWriter, Shapes

    final = tmp_path / "overlay" / "cam.mp4"
    writer = OverlayWriter(final, 30.0, (160, 120))
    box = np.array([[10, 10], [60, 10], [60, 60], [10, 60]], np.int32)
    for k in range(40):
        image = np.full((120, 160, 3), 5 * k, np.uint8)
        shapes = Shapes([box], [], np.zeros((0, 2)))
        # odd frames get shapes, every other one as the function the worker calls to compute them
        writer.write(image, (shapes if k % 4 == 1 else lambda s=shapes: s) if k % 2 else None)
    assert not final.exists()  # staged until closed
    writer.close()
    assert writer.written == 40 and not list(final.parent.glob(".*tmp*"))
    capture = cv2.VideoCapture(str(final))
    levels = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        inside = image[20:50, 20:50].astype(float)
        levels.append((image[100:, 100:].mean(), (inside[..., 1] - inside[..., 0]).mean()))
    assert len(levels) == 40
    background = [b for b, _ in levels]
    assert np.all(np.diff(background) > 1)  # in order: 5 grey levels a frame (measured 2.3-6)
    drawn = [d for _, d in levels]  # the body's colour (green over blue) on odd frames only
    # measured: 55 drawn, 3 not (the codec's colour bleed)
    assert all(d > 40 for d in drawn[1::2]) and all(abs(d) < 10 for d in drawn[::2])


def test_a_discarded_overlay_leaves_nothing(tmp_path):
    from kctrack.trial.overlay import OverlayWriter

    final = tmp_path / "overlay" / "cam.mp4"
    writer = OverlayWriter(final, 30.0, (64, 48))
    writer.write(np.zeros((48, 64, 3), np.uint8))
    writer.discard()
    assert not (tmp_path / "overlay").exists()
