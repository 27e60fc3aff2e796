"""A contract sequence made without kctrack: yourdfpy kinematics, trimesh rays, OpenCV cameras.

The tests track it through ``kctrack track`` only, so a convention that
kctrack's own simulator shares with its tracker (Rodrigues direction,
quaternion order, pixel centres, distortion, the base pose, continuous and
mimic joints) cannot hide there. Nothing here imports kctrack.
"""

from __future__ import annotations

import csv
import site
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import trimesh
import yourdfpy
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class Camera:
    name: str
    K: np.ndarray
    dist: np.ndarray
    rvec: np.ndarray
    tvec: np.ndarray
    size: tuple[int, int] = (640, 480)

    def project(self, X: np.ndarray) -> np.ndarray:
        uv, _ = cv2.projectPoints(X.reshape(-1, 1, 3), self.rvec, self.tvec, self.K, self.dist)
        return uv.reshape(-1, 2)

    def rays(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # OpenCV's default (5 iterations) is approximate; observe() reprojects each hit anyway
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), self.K, self.dist)
        R = cv2.Rodrigues(self.rvec)[0]
        d = np.c_[xy.reshape(-1, 2), np.ones(len(uv))] @ R  # R^T (x, y, 1), row-wise
        return np.broadcast_to(-R.T @ self.tvec, d.shape), d / np.linalg.norm(d, axis=1)[:, None]


def ring(center: np.ndarray, n: int, distance: float, dist: np.ndarray) -> list[Camera]:
    """``n`` cameras on a ring around ``center``, slightly above it, looking at it."""
    cams = []
    for k in range(n):
        a = 2 * np.pi * k / n + 0.3
        eye = center + np.array([distance * np.cos(a), distance * np.sin(a), 0.6])
        z = (center - eye) / np.linalg.norm(center - eye)
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z])  # rows: camera axes in the world
        K = np.array([[810.0 + 7 * k, 0.0, 322.0 - k], [0.0, 790.0 + 5 * k, 236.0 + k], [0, 0, 1]])
        cams.append(Camera(f"view{k}", K, dist, cv2.Rodrigues(R)[0].ravel(), -R @ eye))
    return cams


def write_toml(path: Path, cams: list[Camera]) -> None:
    lines = ["[metadata]\nadjusted = false\n"]
    for k, c in enumerate(cams):
        lines.append(
            f'[cam_{k}]\nname = "{c.name}"\nsize = [{c.size[0]:.1f}, {c.size[1]:.1f}]\n'
            f"matrix = {c.K.tolist()}\ndistortions = {c.dist.tolist()}\n"
            f"rotation = {c.rvec.tolist()}\ntranslation = {c.tvec.tolist()}\nfisheye = false\n"
        )
    path.write_text("\n".join(lines))


class Model:
    """A URDF's visual triangles per link, and its forward kinematics, by yourdfpy."""

    def __init__(self, urdf: Path) -> None:
        self.urdf = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False)
        self.joints = list(self.urdf.actuated_joint_names)
        self.links, self.meshes = [], []
        for link in self.urdf.robot.links:
            pieces = [self._visual(v, urdf.parent) for v in link.visuals]
            if pieces:
                self.links.append(link.name)
                self.meshes.append(trimesh.util.concatenate(pieces))
        sizes = [len(m.faces) for m in self.meshes]
        self.face_link = np.repeat(np.arange(len(sizes)), sizes)

    @staticmethod
    def _visual(visual: yourdfpy.Visual, folder: Path) -> trimesh.Trimesh:
        g = visual.geometry
        if g.box is not None:
            mesh = trimesh.creation.box(extents=g.box.size)
        elif g.cylinder is not None:  # trimesh's primitives, as yourdfpy's own scenes use
            mesh = trimesh.primitives.Cylinder(g.cylinder.radius, g.cylinder.length).to_mesh()
        elif g.sphere is not None:
            mesh = trimesh.primitives.Sphere(g.sphere.radius).to_mesh()
        else:
            mesh = trimesh.load(str(_resolve(g.mesh.filename, folder)), force="mesh")
            if g.mesh.scale is not None:
                mesh.apply_scale(np.broadcast_to(g.mesh.scale, 3))
        if visual.origin is not None:
            mesh.apply_transform(visual.origin)
        return mesh

    def link_poses(self, base: np.ndarray, cfg: np.ndarray) -> np.ndarray:
        """World poses (L, 4, 4) of the links with geometry; ``base`` the root link's (4, 4)."""
        self.urdf.update_cfg(cfg)
        root = self.urdf.base_link
        return np.array([base @ self.urdf.get_transform(link, root) for link in self.links])

    def posed(self, poses: np.ndarray) -> trimesh.Trimesh:
        meshes = [m.copy().apply_transform(T) for m, T in zip(self.meshes, poses, strict=True)]
        return trimesh.util.concatenate(meshes)


def _resolve(uri: str, folder: Path) -> Path:
    """A mesh path: relative to the URDF, or ``package://`` in site-packages' cmeel prefix."""
    if not uri.startswith("package://"):
        return folder / uri
    for entry in site.getsitepackages():
        path = Path(entry) / "cmeel.prefix" / "share" / uri.removeprefix("package://")
        if path.is_file():
            return path
    raise FileNotFoundError(uri)


def motion(
    model: Model,
    frames: int,
    fps: float,
    seed: int,
    fixed_base: bool = False,
    amplitude: float = 0.35,
) -> tuple[np.ndarray, np.ndarray]:
    """Smooth joint motion inside the limits, and a walking, turning base: (F, 4, 4), (F, J).

    Each joint swings by ``amplitude`` times its range about the middle; a
    fixed base stays where the walk starts.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / fps
    cfg = np.zeros((frames, len(model.joints)))
    for j, name in enumerate(model.joints):
        joint = model.urdf.joint_map[name]
        lo, hi = (-1.0, 1.0) if joint.limit is None else (joint.limit.lower, joint.limit.upper)
        if joint.type == "continuous":
            lo, hi = -np.pi, np.pi
        mid, half = 0.5 * (lo + hi), amplitude * (hi - lo)
        cfg[:, j] = mid + half * np.sin(2 * np.pi * rng.uniform(0.3, 0.6) * t + rng.uniform(0, 6))
    base = np.tile(np.eye(4), (frames, 1, 1))
    for f, s in enumerate(0.0 * t if fixed_base else t):
        base[f, :3, :3] = Rotation.from_euler("zyx", [0.4 * s, 0.1 * np.sin(s), 0.05]).as_matrix()
        base[f, :3, 3] = [0.25 * s, 0.05 * np.sin(2 * s), 1.0]
    return base, cfg


def observe(
    model: Model, cams: list[Camera], base: np.ndarray, cfg: np.ndarray, stride: int
) -> dict[str, list]:
    """Pixels on a grid that see the body in each image, with their exact displacements."""
    rows: dict[str, list] = {k: [] for k in ("frame", "camera", "u", "v", "du", "dv")}
    grid = np.stack(np.meshgrid(np.arange(0, 640, stride), np.arange(0, 480, stride)), -1)
    grid = grid.reshape(-1, 2).astype(float)
    for f in range(len(cfg) - 1):
        now, later = model.link_poses(base[f], cfg[f]), model.link_poses(base[f + 1], cfg[f + 1])
        caster = trimesh.ray.ray_pyembree.RayMeshIntersector(model.posed(now))
        for cam in cams:
            origins, dirs = cam.rays(grid)
            X, ray, tri = caster.intersects_location(origins, dirs, multiple_hits=False)
            link = model.face_link[tri]
            local = np.einsum("nji,nj->ni", now[link, :3, :3], X - now[link, :3, 3])
            X1 = np.einsum("nij,nj->ni", later[link, :3, :3], local) + later[link, :3, 3]
            uv0 = cam.project(X)  # the hit's own pixel: consistent with the point it sees
            duv = cam.project(X1) - uv0
            for key, col in (("u", uv0[:, 0]), ("v", uv0[:, 1]), ("du", duv[:, 0])):
                rows[key].extend(col)
            rows["dv"].extend(duv[:, 1])
            rows["frame"].extend([f] * len(X))
            rows["camera"].extend([cam.name] * len(X))
    return rows


def write_poses(path: Path, model: Model, base: np.ndarray, cfg: np.ndarray) -> None:
    with open(path, "w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(["frame", *[f"base_{a}" for a in "x y z qx qy qz qw".split()], *model.joints])
        for f in range(len(cfg)):
            quat = Rotation.from_matrix(base[f, :3, :3]).as_quat()  # x, y, z, w
            out.writerow([f, *base[f, :3, 3], *quat, *cfg[f]])


def read_poses(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        table = list(csv.DictReader(fh))
    return {key: np.array([float(r[key]) for r in table]) for key in table[0]}


def write_sequence(
    urdf: Path,
    out: Path,
    frames: int,
    stride: int,
    seed: int,
    fixed_base: bool = False,
    amplitude: float = 0.35,
    noise: float = 0.0,
    fps: float = 30.0,
    distance: float = 3.0,
    distortion: tuple[float, ...] = (-0.12, 0.03, 1e-3, -5e-4, 0.01),
) -> Model:
    """calibration.toml, observations.csv, start.csv and truth.csv of a new sequence in ``out``.

    ``noise`` [px]: Gaussian noise of that standard deviation on each displacement axis;
    three cameras ``distance`` [m] from the start, with OpenCV ``distortion``.
    """
    model = Model(urdf)
    base, cfg = motion(model, frames + 1, fps, seed, fixed_base, amplitude)
    cams = ring(base[0, :3, 3], 3, distance, np.asarray(distortion, dtype=float))
    write_toml(out / "calibration.toml", cams)
    rows = observe(model, cams, base, cfg, stride)
    rng = np.random.default_rng(seed)
    for key in ("du", "dv"):
        rows[key] = list(np.asarray(rows[key]) + rng.normal(0.0, noise, len(rows[key])))
    with open(out / "observations.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(rows)
        writer.writerows(zip(*rows.values(), strict=True))
    write_poses(out / "truth.csv", model, base, cfg)
    write_poses(out / "start.csv", model, base[:1], cfg[:1])
    return model
