"""Visual geometry of a URDF as one triangle mesh per link, in the link frame."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import trimesh
import yourdfpy

from kctrack.body.packages import resolve_uri
from kctrack.exceptions import MeshNotFound, UrdfError


def _primitive(geometry: yourdfpy.Geometry) -> trimesh.Trimesh | None:
    if geometry.box is not None:
        return trimesh.creation.box(extents=np.asarray(geometry.box.size, dtype=float))
    if geometry.cylinder is not None:
        return trimesh.creation.cylinder(
            radius=geometry.cylinder.radius, height=geometry.cylinder.length, sections=32
        )
    if geometry.sphere is not None:
        return trimesh.creation.icosphere(subdivisions=3, radius=geometry.sphere.radius)
    return None


def _load_mesh(path: Path, urdf_path: Path) -> trimesh.Trimesh | None:
    """The triangles of a mesh file; None (with a warning) for a file that has none.

    trimesh reads the file; when it finds no triangles (pycollada drops the
    geometry of COLLADA files with a broken material reference, for one),
    assimp reads it through coal, Pinocchio's geometry library, as Pinocchio
    itself would.
    """
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshNotFound(f"cannot read mesh {path}: {exc}", urdf_path) from exc
    if isinstance(loaded, trimesh.Trimesh) and len(loaded.faces):
        return loaded
    loaded = _load_with_assimp(path)
    if loaded is None:
        warnings.warn(f"{urdf_path}: mesh {path} holds no triangles; ignored", stacklevel=3)
    return loaded


def _load_with_assimp(path: Path) -> trimesh.Trimesh | None:
    """The mesh as assimp (through coal) reads it; None if coal is absent or finds nothing."""
    try:
        import coal
    except ImportError:
        return None
    try:
        bvh = coal.MeshLoader().load(str(path), np.ones(3))
    except Exception:  # coal raises RuntimeError/ValueError from C++ for unreadable files
        return None
    if bvh.num_tris == 0:
        return None
    vertices = np.asarray(bvh.vertices(), dtype=float)
    faces = np.array([[t[0], t[1], t[2]] for t in map(bvh.tri_indices, range(bvh.num_tris))])
    return trimesh.Trimesh(vertices, faces, process=False)


def link_meshes(
    urdf: yourdfpy.URDF, urdf_path: Path, package_dirs: Sequence[Path]
) -> dict[str, trimesh.Trimesh]:
    """Every link's visuals merged into one mesh expressed in the link frame.

    Links without visuals are absent from the result; a URDF with no visual
    geometry at all falls back to its collision geometry (with a warning). A
    mesh file that cannot be found raises :class:`MeshNotFound` naming the URDF
    and the URI.
    """
    if not any(link.visuals for link in urdf.robot.links):
        if any(link.collisions for link in urdf.robot.links):
            warnings.warn(
                f"{urdf_path}: no visual geometry; using the collision geometry", stacklevel=2
            )
            return _link_meshes(urdf, urdf_path, package_dirs, "collisions")
    return _link_meshes(urdf, urdf_path, package_dirs, "visuals")


def _link_meshes(
    urdf: yourdfpy.URDF, urdf_path: Path, package_dirs: Sequence[Path], kind: str
) -> dict[str, trimesh.Trimesh]:
    meshes: dict[str, trimesh.Trimesh] = {}
    for link in urdf.robot.links:
        pieces = []
        for visual in getattr(link, kind):
            geometry = visual.geometry
            if geometry is None:
                continue
            mesh = _primitive(geometry)
            if mesh is None and geometry.mesh is not None:
                path = resolve_uri(geometry.mesh.filename, urdf_path.parent, package_dirs)
                if path is None:
                    raise MeshNotFound(
                        f"link {link.name!r}: mesh {geometry.mesh.filename!r} not found "
                        f"(searched package dirs: {', '.join(map(str, package_dirs)) or 'none'})",
                        urdf_path,
                    )
                mesh = _load_mesh(path, urdf_path)
                if mesh is None:
                    continue
                if geometry.mesh.scale is not None:
                    mesh.apply_scale(np.broadcast_to(geometry.mesh.scale, 3))
            if mesh is None:
                raise UrdfError(f"link {link.name!r} has a visual without geometry", urdf_path)
            if visual.origin is not None:
                mesh.apply_transform(visual.origin)
            pieces.append(mesh)
        if pieces:
            meshes[link.name] = trimesh.util.concatenate(pieces)
    return meshes
