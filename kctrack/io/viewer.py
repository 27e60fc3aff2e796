"""A self-contained 3D player of a tracked body and its cameras: one HTML file, no network.

The page is meshcat's three.js viewer (the one Pinocchio's ``MeshcatVisualizer``
drives), saved as a static scene the way meshcat's own ``static_html`` saves
one: its ``main.min.js`` inlined, then the scene as msgpack commands
(``set_object``, ``set_transform``, ``set_animation``) decoded in the page.
Nothing else is loaded, so the file opens anywhere, offline.

Scene (world frame W of the calibration, z up; meshcat's frame is z up too):

- ``/kctrack`` is W shifted by minus the track's centre, so that the body is
  at the viewer's orbit target; meshcat's grid lies at the lowest height the
  body reaches (the floor), its axes at W's origin.
- ``/kctrack/body/<part>``: each part's mesh, in its part frame, animated by
  the part placements ``W_T_part(q_k)`` of every image k at the video's rate.
- ``/kctrack/cameras/<name>``: each camera's frustum (0.4 m deep) and name,
  at its placement ``W_T_C`` (C: x right, y down, z forward).

The viewer's Animations panel plays, pauses and scrubs through the images.
"""

from __future__ import annotations

import base64
from importlib import resources
from pathlib import Path

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.camera import Camera
from kctrack.camera.rig import Rig
from kctrack.outputs import atomic_write

BODY_COLOUR = 0xE8A33C
CAMERA_COLOUR = 0x3FA7D6
FRUSTUM_DEPTH = 0.4  # [m]

_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>kctrack: {title}</title>
<style>body{{margin:0;overflow:hidden}}#meshcat-pane{{width:100vw;height:100vh}}
#caption{{position:fixed;left:8px;bottom:8px;color:#222;font:13px sans-serif;
background:#fffc;padding:4px 8px;border-radius:3px}}</style></head><body>
<div id="meshcat-pane"></div><div id="caption">{caption}</div>
<script>{viewer}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
const commands = {commands};
for (const c of commands) {{
  const bytes = Uint8Array.from(atob(c), ch => ch.charCodeAt(0));
  viewer.handle_command_bytearray(bytes);
}}
</script></body></html>
"""


def _viewer_script() -> str:
    """The three.js viewer meshcat bundles (``meshcat/viewer/dist/main.min.js``)."""
    try:
        dist = resources.files("meshcat") / "viewer" / "dist" / "main.min.js"
        return dist.read_text(encoding="utf-8")
    except (ModuleNotFoundError, FileNotFoundError) as err:
        raise RuntimeError(
            "viewer.html needs meshcat's viewer (pip install meshcat): " + str(err)
        ) from err


def _homogeneous(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def _frustum(camera: Camera) -> np.ndarray:
    """The frustum's edges in the camera frame C, (3, 16): apex to corners, then the rim."""
    w, h = camera.size
    corners = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    rays = np.linalg.solve(camera.matrix, np.c_[corners, np.ones(4)].T).T
    rim = FRUSTUM_DEPTH * rays / rays[:, 2:3]
    edges = []
    for k in range(4):
        edges += [np.zeros(3), rim[k], rim[k], rim[(k + 1) % 4]]
    return np.array(edges).T


def scene_commands(body: Body, rig: Rig, qs: list[np.ndarray], fps: float) -> list[bytes]:
    """The scene as packed meshcat commands (module docstring)."""
    import meshcat.geometry as g
    import umsgpack
    from meshcat.animation import Animation, AnimationFrameVisualizer
    from meshcat.commands import SetAnimation, SetObject, SetProperty, SetTransform
    from meshcat.path import Path as ScenePath

    _Sprite, _SpriteMaterial = _sprite_classes()
    placements = [
        [(np.array(M.rotation), np.array(M.translation)) for M in body.part_placements(q)]
        for q in qs
    ]
    centres = np.array([t for row in placements for _, t in row])
    centre = centres.mean(axis=0)
    root = ScenePath(("kctrack",))
    # W moved by -centre, so the orbit target (the origin) is the body; meshcat's grid is
    # laid at the lowest the body reaches over the track (the floor, wherever W's origin
    # is), its axes at W's origin
    floor = min(
        float((part.mesh.vertices[::16] @ R.T + t)[:, 2].min())
        for row in placements
        for part, (R, t) in zip(body.parts, row, strict=True)
    )
    shift = _homogeneous(np.eye(3), -centre)
    grid = _homogeneous(np.eye(3), [-centre[0], -centre[1], floor - centre[2]])
    commands = [SetTransform(shift, root), SetTransform(grid, ScenePath(("Grid",))),
                SetTransform(shift, ScenePath(("Axes",)))]  # fmt: skip
    reach = max([3.0] + [1.1 * float(np.linalg.norm(c.center - centre)) for c in rig])
    # the default view: from above and to the side, in meshcat's y-up camera frame
    eye = ScenePath(("Cameras", "default", "rotated", "<object>"))
    commands.append(SetProperty("position", [0.7 * reach, 0.5 * reach, 0.7 * reach], eye))
    skin = g.MeshLambertMaterial(color=BODY_COLOUR)
    animation = Animation(default_framerate=fps)
    for k, part in enumerate(body.parts):
        path = root.append(f"body/{k:02d}_{part.name}")
        mesh = g.TriangularMeshGeometry(
            np.asarray(part.mesh.vertices, np.float32), np.asarray(part.mesh.faces, np.uint32)
        )
        commands.append(SetObject(mesh, skin, path))
        commands.append(SetTransform(_homogeneous(*placements[0][k]), path))
        for i, row in enumerate(placements):
            AnimationFrameVisualizer(animation, path, i).set_transform(_homogeneous(*row[k]))
    line = g.LineBasicMaterial(color=CAMERA_COLOUR, linewidth=2)
    for camera in rig:
        path = root.append(f"cameras/{camera.name}")
        W_T_C = _homogeneous(camera.R.T, camera.center)
        commands.append(SetObject(g.LineSegments(g.PointsGeometry(_frustum(camera)), line),
                                  path=path.append("frustum")))  # fmt: skip
        commands.append(SetTransform(W_T_C, path))
        text = g.GenericTexture({"type": "_text", "text": camera.name, "font_size": 64,
                                 "font_face": "sans-serif"})  # fmt: skip
        label = _Sprite(
            g.Box([1.0, 1.0, 1.0]),
            _SpriteMaterial(map=text, transparent=True, sizeAttenuation=False),
        )
        # the label 0.15 m above the camera (C: y down), facing the viewer at a fixed size on
        # screen (a tenth of the view's height), however near or far the camera is
        C_T_label = _homogeneous(0.1 * np.eye(3), [0.0, -0.15, 0.0])
        commands.append(SetObject(label, path=path.append("label")))
        commands.append(SetTransform(C_T_label, path.append("label")))
    if len(qs) > 1:
        commands.append(SetAnimation(animation, play=True, repetitions=10_000))
    return [umsgpack.packb(c.lower()) for c in commands]


def _sprite_classes() -> tuple[type, type]:
    import meshcat.geometry as g

    class Sprite(g.Object):
        """three.js' ``Sprite``: a textured square that always faces the viewer."""

        _type = "Sprite"

    class SpriteMaterial(g.GenericMaterial):
        _type = "SpriteMaterial"

    return Sprite, SpriteMaterial


def write_viewer(
    path: str | Path,
    body: Body,
    rig: Rig,
    frames: list[int],
    qs: list[np.ndarray],
    fps: float,
    title: str = "",
) -> None:
    """Write the self-contained player (module docstring); ``frames`` index ``qs``."""
    packed = scene_commands(body, rig, qs, fps)
    encoded = ",".join(f'"{base64.b64encode(c).decode("ascii")}"' for c in packed)
    caption = (
        f"{title or 'tracked body'}: images {frames[0]}..{frames[-1]} at {fps:g}/s; "
        "drag to orbit, scroll to zoom, Open Controls &gt; Animations to play or scrub"
    )
    script = _viewer_script().replace("</script", "<\\/script")
    page = _PAGE.format(title=title or "tracked body", caption=caption, viewer=script,
                        commands=f"[{encoded}]")  # fmt: skip
    with atomic_write(path) as handle:
        handle.write(page)
