"""A self-contained 3D player of a tracked body and its cameras: one HTML file, no network.

Each part is drawn as the convex hull of a subset of its mesh's vertices,
flat-shaded on a 2D canvas (painter's order); the part placements of every
frame and the cameras' centres and axes are embedded as JSON. Drag to orbit,
the wheel zooms, the slider and the space bar play. No library is loaded,
so the file opens anywhere, offline.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.io_utils import atomic_write

_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>kctrack: TITLE</title>
<style>body{margin:0;background:#1d2126;color:#ddd;font:13px sans-serif}
#bar{position:fixed;left:0;right:0;bottom:0;padding:8px;background:#0008;display:flex;gap:8px}
#t{flex:1}canvas{display:block}</style></head><body>
<canvas id="c"></canvas>
<div id="bar"><button id="play">play</button><input id="t" type="range" min="0" value="0">
<span id="lab"></span></div>
<script id="data" type="application/json">DATA</script>
<script>
const D = JSON.parse(document.getElementById('data').textContent);
const cv = document.getElementById('c'), g = cv.getContext('2d');
const slider = document.getElementById('t'), lab = document.getElementById('lab');
slider.max = D.frames.length - 1;
let frame = 0, playing = false, yaw = 0.6, pitch = 0.35, dist = D.radius * 3.2;
function resize() { cv.width = innerWidth; cv.height = innerHeight; }
addEventListener('resize', () => { resize(); draw(); }); resize();
function apply(M, v) {  // M: 12 numbers, R row-major then t
  return [M[0]*v[0]+M[1]*v[1]+M[2]*v[2]+M[9], M[3]*v[0]+M[4]*v[1]+M[5]*v[2]+M[10],
          M[6]*v[0]+M[7]*v[1]+M[8]*v[2]+M[11]];
}
function view(p) {  // orbit camera around the track's centre, z up
  const x = p[0]-D.centre[0], y = p[1]-D.centre[1], z = p[2]-D.centre[2];
  const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
  const xr = cy*x + sy*y, yr = -sy*x + cy*y;
  const depth = cp*yr + sp*z + dist, up = -sp*yr + cp*z;
  const f = Math.min(cv.width, cv.height) * 0.9;
  return [cv.width/2 + f*xr/depth, cv.height/2 - f*up/depth, depth];
}
function draw() {
  g.fillStyle = '#1d2126'; g.fillRect(0, 0, cv.width, cv.height);
  const tris = [];
  D.parts.forEach((part, k) => {
    const M = D.frames[frame][k];
    const w = part.v.map(v => apply(M, v)), s = w.map(view);
    part.f.forEach(([a, b, c]) => {
      if (s[a][2] <= 0 || s[b][2] <= 0 || s[c][2] <= 0) return;
      const u = [w[b][0]-w[a][0], w[b][1]-w[a][1], w[b][2]-w[a][2]];
      const v = [w[c][0]-w[a][0], w[c][1]-w[a][1], w[c][2]-w[a][2]];
      const n = [u[1]*v[2]-u[2]*v[1], u[2]*v[0]-u[0]*v[2], u[0]*v[1]-u[1]*v[0]];
      const len = Math.hypot(n[0], n[1], n[2]) || 1;
      const shade = 0.35 + 0.65 * Math.abs((0.3*n[0] + 0.4*n[1] + 0.86*n[2]) / len);
      tris.push([s[a], s[b], s[c], (s[a][2]+s[b][2]+s[c][2])/3, shade]);
    });
  });
  tris.sort((p, q) => q[3] - p[3]);
  // cameras behind the body are drawn before it, those before it after: no label over the body
  const depth = tris.length ? tris.reduce((d, t) => d + t[3], 0) / tris.length : 0;
  const cameras = behind => {
    g.strokeStyle = '#7fd4ff'; g.fillStyle = '#7fd4ff';
    for (const cam of D.cameras) {
      const o = view(cam.centre), z = view(cam.axis);
      if (o[2] <= 0 || z[2] <= 0 || (o[2] > depth) !== behind) continue;
      g.beginPath(); g.moveTo(o[0], o[1]); g.lineTo(z[0], z[1]); g.stroke();
      g.fillRect(o[0]-3, o[1]-3, 6, 6); g.fillText(cam.name, o[0]+6, o[1]-6);
    }
  };
  cameras(true);
  for (const [a, b, c, , shade] of tris) {
    g.fillStyle = `rgb(${Math.round(255*shade)},${Math.round(200*shade)},${Math.round(80*shade)})`;
    g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.lineTo(c[0], c[1]);
    g.closePath(); g.fill();
  }
  cameras(false);
  lab.textContent = `frame ${D.frames_index[frame]} / ${D.frames_index[D.frames.length-1]}`;
  slider.value = frame;
}
slider.oninput = () => { frame = +slider.value; draw(); };
document.getElementById('play').onclick = () => { playing = !playing; };
addEventListener('keydown', e => { if (e.code === 'Space') playing = !playing; });
let drag = null;
cv.onmousedown = e => { drag = [e.clientX, e.clientY]; };
addEventListener('mouseup', () => { drag = null; });
addEventListener('mousemove', e => {
  if (!drag) return;
  yaw += (e.clientX - drag[0]) * 0.01; pitch += (e.clientY - drag[1]) * 0.01;
  pitch = Math.max(-1.5, Math.min(1.5, pitch)); drag = [e.clientX, e.clientY]; draw();
});
cv.onwheel = e => { dist *= Math.exp(e.deltaY * 0.001); draw(); e.preventDefault(); };
setInterval(() => { if (playing) { frame = (frame + 1) % D.frames.length; draw(); } },
            1000 / D.fps);
draw();
</script></body></html>
"""


def viewer_data(body: Body, rig: Rig, frames: list[int], qs: list[np.ndarray], fps: float) -> dict:
    """The JSON the page plays: part hulls, per-frame placements, cameras, framing."""
    parts = []
    for part in body.parts:
        v = np.asarray(part.mesh.vertices, float)
        v = v[:: max(1, len(v) // 300)]
        hull = trimesh.convex.convex_hull(v) if len(v) >= 4 else None
        if hull is None:
            parts.append({"v": v.round(4).tolist(), "f": []})
        else:
            parts.append({"v": hull.vertices.round(4).tolist(), "f": hull.faces.tolist()})
    placements = []
    centres = []
    for q in qs:
        row = []
        for M in body.part_placements(q):
            row.append(
                [*np.asarray(M.rotation).ravel().round(5), *np.asarray(M.translation).round(5)]
            )
            centres.append(M.translation)
        placements.append(row)
    centres = np.array(centres)
    centre = centres.mean(axis=0)
    radius = float(np.linalg.norm(centres - centre, axis=1).max()) + 0.5
    cameras = [
        {"name": c.name, "centre": c.center.tolist(), "axis": (c.center + 0.4 * c.R[2]).tolist()}
        for c in rig
    ]
    return {
        "parts": parts,
        "frames": placements,
        "frames_index": [int(f) for f in frames],
        "cameras": cameras,
        "centre": centre.tolist(),
        "radius": radius,
        "fps": float(fps),
    }


def write_viewer(
    path: str | Path,
    body: Body,
    rig: Rig,
    frames: list[int],
    qs: list[np.ndarray],
    fps: float,
    title: str = "",
) -> None:
    """Write the self-contained player (module docstring)."""
    data = json.dumps(viewer_data(body, rig, frames, qs, fps), separators=(",", ":"))
    page = _PAGE.replace("TITLE", title or "tracked body").replace(
        "DATA", data.replace("</", "<\\/")
    )
    with atomic_write(path) as handle:
        handle.write(page)
