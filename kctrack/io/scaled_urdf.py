"""Writing a URDF with its segment lengths and meshes scaled (``kctrack scale``'s output).

Every joint origin is multiplied by its segment factor (fixed joints by the
factor of the part they belong to), and every link's visual and collision
geometry (origins, mesh scales, box sizes, cylinder and sphere dimensions)
by its part's factor, about the link's frame. Names, axes and limits are
kept. Relative mesh paths become absolute, so the file works wherever it is
written; ``package://`` URIs are kept.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from kctrack.outputs import atomic_write


def _scale_attr(element: ET.Element | None, attr: str, factor: float, default: str) -> None:
    if element is None:
        return
    values = np.array(element.get(attr, default).split(), dtype=float) * factor
    element.set(attr, " ".join(f"{v:.9g}" for v in values))


def write_scaled_urdf(
    source: Path,
    out: Path,
    joint_factor: dict[str, float],
    link_factor: dict[str, float],
) -> None:
    """Copy ``source`` to ``out`` with joint origins and link geometry scaled.

    ``joint_factor`` maps URDF joint names to the factor of their origin,
    ``link_factor`` link names to the factor of their geometry (missing: 1).
    """
    tree = ET.parse(source)
    root = tree.getroot()
    for joint in root.findall("joint"):
        _scale_attr(
            joint.find("origin"), "xyz", joint_factor.get(joint.get("name", ""), 1.0), "0 0 0"
        )
    for link in root.findall("link"):
        f = link_factor.get(link.get("name", ""), 1.0)
        for tag in ("visual", "collision"):
            for item in link.findall(tag):
                _scale_attr(item.find("origin"), "xyz", f, "0 0 0")
                geometry = item.find("geometry")
                if geometry is None:
                    continue
                mesh = geometry.find("mesh")
                if mesh is not None:
                    _scale_attr(mesh, "scale", f, "1 1 1")
                    name = mesh.get("filename", "")
                    if name and "://" not in name and not Path(name).is_absolute():
                        mesh.set("filename", str((source.parent / name).resolve()))
                _scale_attr(geometry.find("box"), "size", f, "0 0 0")
                for shape, attrs in (("cylinder", ("radius", "length")), ("sphere", ("radius",))):
                    element = geometry.find(shape)
                    for attr in attrs if element is not None else ():
                        _scale_attr(element, attr, f, "0")
    root.insert(
        0,
        ET.Comment(f" scaled by kctrack scale from {source.name}: lengths and meshes "),
    )
    with atomic_write(out, "wb") as handle:
        tree.write(handle, encoding="utf-8", xml_declaration=True)
