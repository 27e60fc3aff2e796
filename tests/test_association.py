"""First-hit association against trimesh's float64 ray-triangle reference."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from trimesh.ray.ray_triangle import RayMeshIntersector

from kctrack.association import RayCaster
from kctrack.motion.point_velocity import placements_arrays, world_points
from kctrack.simulate.rig import ring_rig


@pytest.mark.parametrize("name", ["human", "paper_chain", "panda"])
def test_first_hits_match_a_brute_force_caster(body_cache, name):
    from conftest import load_body

    body = load_body(body_cache, name)
    rng = np.random.default_rng(4)
    q = body.random_configuration(rng, scale=0.4)
    placements = body.part_placements(q)
    rig = ring_rig(3, distance=3.0, distortion=np.array([-0.15, 0.0, 0.0, 0.0, 0.0]))
    # pixels on the body (some hidden behind other parts) and pixels anywhere (most miss)
    part, local = body.sample_surface(40, 2)
    X = world_points(*placements_arrays(placements), part, local)
    camera = rng.integers(0, 3, len(X) + 300)
    pixels = np.empty((len(camera), 2))
    for c, cam in enumerate(rig):
        on_body = np.flatnonzero(camera[: len(X)] == c)
        pixels[on_body] = cam.project(X[on_body])
        anywhere = len(X) + np.flatnonzero(camera[len(X) :] == c)
        pixels[anywhere] = rng.uniform(0, cam.size, (len(anywhere), 2))

    hits = RayCaster(body).cast_pixels(placements, rig, camera, pixels)

    posed = [
        p.mesh.copy().apply_transform(M.homogeneous)
        for p, M in zip(body.parts, placements, strict=True)
    ]
    first_tri = np.cumsum([0] + [len(m.faces) for m in posed])
    reference = RayMeshIntersector(trimesh.util.concatenate(posed))
    origins = np.array([rig.cameras[c].center for c in camera])
    directions = np.empty((len(camera), 3))
    for c, cam in enumerate(rig):
        directions[camera == c] = cam.rays(pixels[camera == c])[1]
    where, ray, tri = reference.intersects_location(origins, directions, multiple_hits=False)
    ref_hit = np.zeros(len(camera), bool)
    ref_hit[ray] = True
    ref_part = np.searchsorted(first_tri, tri, side="right") - 1

    agree = hits.hit == ref_hit
    assert agree.mean() > 0.99  # rays grazing a silhouette may differ in float32
    assert ref_hit.sum() > 0.3 * len(X) and (~ref_hit).sum() > 50  # both kinds occur
    both = hits.hit[ray]
    same_part = hits.part[ray][both] == ref_part[both]
    assert same_part.mean() > 0.99  # where parts interpenetrate, first hits are ties
    got = world_points(*placements_arrays(placements), hits.part[ray], hits.local[ray])
    # Embree traverses in float32 from the camera (3 m away): near a crease it may report
    # the neighbouring triangle, whose float64 plane is microns off (1 px is about 4 mm)
    np.testing.assert_allclose(got[both][same_part], where[both][same_part], atol=1e-5)


def test_instanced_scene_reports_the_moved_part_and_triangle():
    """Embree's instance id is the part index, and a new placement moves the part's triangles."""
    from kctrack.association import embree4
    from kctrack.association.ray_caster import _cast

    square = (
        np.array([[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], float),
        np.array([[0, 1, 2], [0, 2, 3]]),
    )
    scene = embree4.InstancedScene([square, square])
    # part 0 at z = 2, part 1 at z = 1 shifted 3.55 to the side: x / z > 0.55 sees part 1
    R = np.stack([np.eye(3)] * 2)
    t = np.array([[0.0, 0.0, 2.0], [3.55, 0.0, 1.0]])
    scene.set_placements(R, t)
    xs = np.linspace(-0.9, 0.9, 19)
    normalized = np.stack([xs, np.zeros_like(xs)], axis=1)  # camera at the origin, looking +z
    cos = 1.0 / np.sqrt(1.0 + xs**2)  # depth along z per unit of ray length
    eye = np.zeros((1, 3))
    every = np.concatenate([square[0][square[1]]] * 2)
    normals = np.cross(every[:, 1] - every[:, 0], every[:, 2] - every[:, 0])
    planes = np.c_[normals, np.einsum("ti,ti->t", normals, every[:, 0])]
    best, part, local = np.full(19, np.inf), np.full(19, -1), np.zeros((19, 3))

    def cast() -> None:
        _cast(
            embree4.INTERSECT,
            scene.top,
            scene.arguments,
            embree4.aligned_words(embree4.PACKET_WORDS),
            embree4.aligned_words(embree4.PACKET).view(np.int32),
            normalized,
            np.array([0, 19]),
            np.eye(3)[None],
            eye,
            np.einsum("pji,cpj->cpi", R, eye[:, None, :] - t[None]),
            R,
            np.array([0, 2]),
            planes,
            np.arange(19),
            best,
            part,
            local,
        )

    cast()
    near = xs > 0.55
    np.testing.assert_array_equal(part, np.where(near, 1, 0))
    np.testing.assert_allclose(best * cos, np.where(near, 1.0, 2.0), atol=1e-12)
    np.testing.assert_allclose(local[:, 2], 0.0, atol=1e-12)  # on the square, in its frame
    t[1] = (0.0, 0.0, 3.0)  # part 1 moves behind part 0
    scene.set_placements(R, t)
    best[:] = np.inf
    cast()
    np.testing.assert_array_equal(part, 0)
    np.testing.assert_allclose(best * cos, 2.0, atol=1e-12)


def test_hits_do_not_depend_on_the_order_of_the_pixels(body_cache):
    from conftest import load_body

    body = load_body(body_cache, "human")
    rng = np.random.default_rng(7)
    placements = body.part_placements(body.random_configuration(rng, scale=0.3))
    rig = ring_rig(3, distance=3.0)
    camera = rng.integers(0, 3, 3000)
    pixels = rng.uniform((200, 100), (440, 380), (3000, 2))
    caster = RayCaster(body)
    hits = caster.cast_pixels(placements, rig, camera, pixels)
    shuffle = rng.permutation(3000)
    again = caster.cast_pixels(placements, rig, camera[shuffle], pixels[shuffle])
    assert hits.hit.sum() > 300
    np.testing.assert_array_equal(again.hit, hits.hit[shuffle])
    np.testing.assert_array_equal(again.part, hits.part[shuffle])
    np.testing.assert_array_equal(again.local, hits.local[shuffle])
    # a NaN pixel misses and leaves the others alone, whatever its camera
    spoiled = pixels.copy()
    spoiled[::7] = np.nan
    nan_hits = caster.cast_pixels(placements, rig, camera, spoiled)
    assert not nan_hits.hit[::7].any()
    keep = np.ones(3000, bool)
    keep[::7] = False
    np.testing.assert_array_equal(nan_hits.part[keep], hits.part[keep])
    np.testing.assert_array_equal(nan_hits.local[keep], hits.local[keep])


def test_a_missing_or_wrong_embree_library_is_a_clear_error(monkeypatch):
    import ctypes.util

    from kctrack.association import embree4
    from kctrack.exceptions import KctrackError

    monkeypatch.setattr(embree4, "_library_candidates", lambda: ["/nonexistent/libembree4.so"])
    with pytest.raises(KctrackError, match="cannot load Embree 4.*nonexistent"):
        embree4._load_library()
    libc = ctypes.util.find_library("c")
    if libc:  # a loadable library without Embree's symbols is passed over
        monkeypatch.setattr(embree4, "_library_candidates", lambda: [libc])
        with pytest.raises(KctrackError, match="not Embree 4"):
            embree4._load_library()


def test_raster_order_sorts_by_camera_then_row_and_keeps_ordered_rows():
    from types import SimpleNamespace

    from kctrack.association.ray_caster import _camera_raster_order

    rig = [SimpleNamespace(size=(640.0, 480.0))] * 3
    rng = np.random.default_rng(0)
    camera = np.sort(rng.integers(0, 3, 500))
    pixels = rng.uniform(0, [640, 480], (500, 2))
    pixels[7] = np.nan  # a NaN pixel gets a finite key inside its camera's range
    order, bounds = _camera_raster_order(rig, camera, pixels)
    cams, rows = camera[order], np.rint(pixels[order, 1])
    assert np.all(np.diff(cams) >= 0)
    np.testing.assert_array_equal(bounds, np.searchsorted(camera, np.arange(4)))
    for c in range(3):
        sel = (cams == c) & np.isfinite(rows)
        assert np.all(np.diff(rows[sel]) >= 0)
    # rows already in that order come back as they are, and so do their bounds
    again, bounds_again = _camera_raster_order(rig, cams, pixels[order])
    np.testing.assert_array_equal(again, np.arange(500))
    np.testing.assert_array_equal(bounds_again, bounds)
