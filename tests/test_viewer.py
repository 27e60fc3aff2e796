"""The 3D viewer: one self-contained HTML file whose script draws the body (run under Node.js)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from conftest import load_body

from kctrack.io.viewer import write_viewer
from kctrack.simulate.rig import ring_rig

# a canvas that counts what is drawn, and the few DOM calls the page makes
STUB = """
const calls = {fill: 0, stroke: 0, text: 0};
const ctx = new Proxy({}, {get: (t, k) => k === 'fill' ? () => calls.fill++ :
  k === 'stroke' ? () => calls.stroke++ : k === 'fillText' ? () => calls.text++ : () => {},
  set: () => true});
const el = {getContext: () => ctx, width: 0, height: 0, value: 0, max: 0, style: {},
            textContent: ''};
global.innerWidth = 800; global.innerHeight = 600;
global.addEventListener = () => {}; global.setInterval = () => 0;
global.document = {getElementById: id => id === 'data' ? {textContent: DATA} : el};
"""


def test_viewer_is_self_contained_and_draws_the_body(tmp_path, body_cache):
    node = shutil.which("node")
    if node is None:
        pytest.skip("Node.js is not installed")
    body = load_body(body_cache, "human")
    rng = np.random.default_rng(0)
    qs = [body.random_configuration(rng, 0.3) for _ in range(3)]
    rig = ring_rig(3, 3.0, np.zeros(3))
    write_viewer(tmp_path / "v.html", body, rig, [0, 1, 2], qs, 30.0, "test")
    page = (tmp_path / "v.html").read_text()
    assert "http://" not in page and "https://" not in page and "<script src" not in page
    data = re.search(r'<script id="data" type="application/json">(.*?)</script>', page, re.S)
    parsed = json.loads(data.group(1))
    assert len(parsed["parts"]) == len(body.parts) and len(parsed["frames"]) == 3
    script = re.findall(r"<script>(.*?)</script>", page, re.S)[-1]
    program = STUB.replace("DATA", json.dumps(data.group(1))) + script
    program += "\nconsole.log(JSON.stringify(calls));"
    (tmp_path / "run.js").write_text(program)
    out = subprocess.run([node, str(tmp_path / "run.js")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    calls = json.loads(out.stdout.strip().splitlines()[-1])
    faces = sum(len(p["f"]) for p in parsed["parts"])
    assert calls["fill"] > 0.3 * faces  # the parts' facing triangles are drawn
    assert calls["text"] == len(rig)  # every camera labelled


def test_viewer_shows_the_body_in_a_headless_browser(tmp_path, body_cache):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no Chromium on this machine (Debian's package chromium)")
    import cv2

    body = load_body(body_cache, "human")
    q = body.neutral()
    write_viewer(tmp_path / "v.html", body, ring_rig(3, 3.0, np.zeros(3)), [0], [q], 30.0)
    shot = tmp_path / "shot.png"
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}", "--window-size=800,600"]  # fmt: skip
    subprocess.run(
        [browser, *flags, f"--screenshot={shot}", (tmp_path / "v.html").as_uri()],
        capture_output=True,
        timeout=120,
    )
    image = cv2.imread(str(shot))
    assert image is not None
    b, g, r = (image[..., k].astype(int) for k in range(3))
    body_pixels = (r > 120) & (r > b + 60)  # the parts' orange, not the dark background
    assert body_pixels.sum() > 2000
