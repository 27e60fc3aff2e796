"""The body's regions in a camera (kctrack.trial.body_flow): boxes, part labels, outlines."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kctrack import Body
from kctrack.association import RayCaster
from kctrack.data import bundled_urdf
from kctrack.simulate.rig import body_center, ring_rig
from kctrack.trial.body_flow import BodyRegions


@pytest.fixture(scope="module")
def scene() -> tuple[Body, BodyRegions, list, object]:
    body = Body.from_urdf(bundled_urdf("human"))
    q = body.random_configuration(np.random.default_rng(3), 0.4)
    q[:3] = [0.0, 0.0, 1.0]
    rig = ring_rig(3, 3.0, body_center(body, q), size=(640.0, 480.0), focal=600.0)
    return body, BodyRegions(body), body.part_placements(q), rig


def test_outlines_are_each_parts_hull_as_opencv_projects_it(scene):
    """One projection for every part, split back: each part's own hull, OpenCV's pixels."""
    _, regions, placements, rig = scene
    for cam in rig:
        outlines = regions.outlines(cam, placements, regions.hulls)
        for hull, M, outline in zip(regions.hulls, placements, outlines, strict=True):
            world = hull @ M.rotation.T + M.translation
            uv, _ = cv2.projectPoints(world, cam.rvec, cam.tvec, cam.matrix, cam.distortion)
            expected = cv2.convexHull(uv.reshape(-1, 2).astype(np.float32)).reshape(-1, 2)
            assert outline is not None
            np.testing.assert_allclose(outline, expected, atol=1e-3)


def test_part_labels_agree_with_the_ray_cast_parts(scene):
    """Where a labelled pixel's ray hits the body, it hits the labelled part (or one before it).

    A label is the nearest part's convex hull, so it covers a little more
    than the mesh: off-mesh labelled pixels are allowed, but a ray through a
    pixel labelled 0 must miss the body, and a hit must lie on the labelled
    part in at least 98.5 % of pixels (the rest: a hull drawn over a nearer
    part's concave edge).
    """
    body, regions, placements, rig = scene
    caster = RayCaster(body)
    for k, cam in enumerate(rig):
        box = regions.box(None, cam, 0.1, placements)
        assert box is not None
        x0, y0, x1, y1 = box
        labels = regions.part_labels(None, cam, box, (y1 - y0, x1 - x0), placements)
        v, u = np.mgrid[y0:y1, x0:x1]
        pixels = np.column_stack([u.ravel(), v.ravel()]).astype(float)
        hits = caster.cast_pixels(placements, rig, np.full(len(pixels), k), pixels)
        label = labels.ravel().astype(int) - 1
        assert not hits.hit[label < 0].any()  # nothing of the body outside the labels
        on = hits.hit & (label >= 0)
        assert on.sum() > 2000
        assert np.mean(hits.part[on] == label[on]) > 0.985  # measured 0.989-0.994
