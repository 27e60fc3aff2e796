"""The 3D viewer: one self-contained HTML page of meshcat's viewer and the scene's commands."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
import umsgpack
from conftest import load_body

from kctrack.io.viewer import write_viewer
from kctrack.simulate.rig import ring_rig


def _commands(page: str) -> list[dict]:
    blob = re.search(r"const commands = (\[.*?\]);", page, re.S).group(1)
    return [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(blob)]


def _rotation(quaternion_xyzw: list[float]) -> np.ndarray:
    x, y, z, w = quaternion_xyzw
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def test_viewer_page_is_self_contained_and_animates_every_part(tmp_path, body_cache):
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(0)
    qs = [body.random_configuration(rng, 0.3) for _ in range(4)]
    rig = ring_rig(3, 3.0, np.zeros(3))
    write_viewer(tmp_path / "v.html", body, rig, [5, 6, 7, 8], qs, 30.0, "test")
    page = (tmp_path / "v.html").read_text()
    assert "<script src" not in page and "<link" not in page and "MeshCat.Viewer" in page
    commands = _commands(page)
    meshes = [c for c in commands if c["type"] == "set_object" and "/body/" in c["path"]]
    assert len(meshes) == len(body.parts)
    for part, command in zip(body.parts, meshes, strict=True):
        (geometry,) = command["object"]["geometries"]
        vertices = np.frombuffer(geometry["data"]["attributes"]["position"]["array"].data, "f4")
        assert vertices.size == 3 * len(part.mesh.vertices)
    cameras = [c for c in commands if c["type"] == "set_object" and c["path"].endswith("frustum")]
    assert len(cameras) == len(rig)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    assert len(clips) == len(body.parts) and all(c["fps"] == 30.0 for c in clips.values())
    # the clips replay the part placements W_T_part(q_i) of every image (under /kctrack)
    for k, command in enumerate(meshes):
        tracks = {t["name"]: t for t in clips[command["path"]]["tracks"]}
        times = [key["time"] for key in tracks[".position"]["keys"]]
        position = [key["value"] for key in tracks[".position"]["keys"]]
        quaternion = [key["value"] for key in tracks[".quaternion"]["keys"]]
        assert times == list(range(len(qs)))  # in images, at the clip's fps
        for i, q in enumerate(qs):
            M = body.part_placements(q)[k]
            np.testing.assert_allclose(position[i], M.translation, atol=1e-12)
            np.testing.assert_allclose(_rotation(quaternion[i]), M.rotation, atol=1e-9)


def test_viewer_shows_the_body_in_a_headless_browser(tmp_path, body_cache):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no Chromium on this machine (Debian's package chromium)")
    import cv2

    body = load_body(body_cache, "human")
    q = body.neutral()
    write_viewer(tmp_path / "v.html", body, ring_rig(3, 3.0, np.zeros(3)), [0], [q], 30.0)
    shot = tmp_path / "shot.png"
    flags = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--disable-quic", "--no-first-run", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--virtual-time-budget=3000",
             f"--user-data-dir={tmp_path / 'profile'}", "--window-size=800,600"]  # fmt: skip
    subprocess.run(
        [browser, *flags, f"--screenshot={shot}", (tmp_path / "v.html").as_uri()],
        capture_output=True,
        timeout=120,
    )
    image = cv2.imread(str(shot))
    assert image is not None
    b, g, r = (image[..., k].astype(int) for k in range(3))
    body_pixels = (r > 120) & (r > b + 60)  # the parts' orange, not meshcat's blue background
    assert body_pixels.sum() > 2000
