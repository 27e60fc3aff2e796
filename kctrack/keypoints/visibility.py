r"""How deep other parts of the body hide each keypoint from each camera, and the weight left.

A detector still places a keypoint it cannot see (the far hip of a person
seen from the side, a knee behind the other leg), and places it badly: on
the shared balancing trial such hips and knees were 40-55 px off where the
cameras that saw them agreed within 10. Pose2Sim's triangulation finds them
afterwards, as the camera whose exclusion lowers the reprojection most; the
body model can tell beforehand. Along camera c's ray to keypoint k at the
predicted pose, the first surface of a part *other than the keypoint's own*
lies at distance :math:`t_{ck}` and the keypoint at :math:`d_{ck}`; the
depth it is hidden at is

.. math::

    b_{ck} = \max(0,\ d_{ck} - t_{ck}),

and the detection's weight is divided by :math:`1 + (b_{ck} / L)^2` with
:math:`L` = :data:`HIDDEN_DEPTH`: a Cauchy fall-off, so a keypoint hidden by
one length keeps half its say and one hidden by three a tenth.

A joint centre lies inside its own segment from every side, deeper along the
segment than across it, so its own parts do not hide it (:func:`own_parts`):
the part on the keypoint's joint and on the joints that share its origin
(the femur on the hip's last axis), and the segment it ends (the forearm
for a wrist). A trunk part that several chains hinge from (the pelvis for a
hip, the torso for a shoulder) hides it by the depth beyond the least any
camera sees through it, :math:`t` there measured to that part alone: from
the front a hip centre lies 5 cm inside the pelvis, from the far side 25.

A hidden detection keeps its weight where fewer than :data:`MIN_SEEN` of
the cameras that detected the keypoint see it unhidden (weight factor at
least one half): it is then still needed for the depth, as Pose2Sim's
triangulation excludes a camera only while two remain
(:meth:`KeypointVisibility.detection_weights`).
"""

from __future__ import annotations

import numpy as np

from kctrack.body.body import Body
from kctrack.camera.rig import Rig
from kctrack.keypoints.keypoint_map import BodyKeypoints

#: depth [m] behind another part at which a detection keeps half its weight
HIDDEN_DEPTH = 0.05
#: cameras that must see a keypoint unhidden before its hidden detections lose weight
MIN_SEEN = 2


def own_parts(body: Body, joint: int) -> tuple[set[int], int | None]:
    """Parts (indices into ``body.parts``) that do not hide a keypoint on ``joint``, and its trunk.

    Its own: the parts on ``joint`` and on its descendants through joints at
    the same origin, and the part of the nearest ancestor joint that carries
    one when that part leads to no other part. Otherwise that part is the
    keypoint's trunk, returned apart (None when it has none).
    """
    model = body.model
    part_of = {p.joint_id: i for i, p in enumerate(body.parts)}
    children = [[c for c in range(model.njoints) if c and model.parents[c] == j]
                for j in range(model.njoints)]  # fmt: skip

    def carried(j: int, same_origin: bool) -> set[int]:
        """Parts on ``j`` and below (through joints at ``j``'s origin only, if ``same_origin``)."""
        out = {part_of[j]} if j in part_of else set()
        for c in children[j]:
            if not same_origin or np.linalg.norm(model.jointPlacements[c].translation) < 1e-9:
                out |= carried(c, same_origin)
        return out

    own = carried(joint, True)
    a = joint
    while a > 0:
        a = model.parents[a]
        if a in part_of:
            # the parts below the ancestor's own (same-origin) ones, by child chain
            chains = [carried(c, False) - carried(a, True) for c in children[a]]
            if sum(1 for chain in chains if chain) <= 1:
                return own | {part_of[a]}, None
            return own, part_of[a]
    return own, None


class _PartSurface:
    """One part's mesh as an Embree scene of its own, for first hits of rays in its frame.

    What ``trimesh``'s ``intersects_location(multiple_hits=False)`` does,
    without its per-call overhead (half the depths' time): the same
    scene (vertices moved to the origin and scaled to about 100, in float32
    as Embree wants), then the hit's distance along the ray from its
    triangle's plane in float64.
    """

    def __init__(self, mesh: object) -> None:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        self.origin, self.scale = vertices.min(axis=0), 100.0 / float(mesh.scale)
        self.scene = rtcore_scene.EmbreeScene()
        TriangleMesh(
            scene=self.scene,
            vertices=((vertices - self.origin) * self.scale).astype(np.float32),
            indices=np.asarray(mesh.faces, dtype=np.int32),
        )
        self.corner = np.asarray(mesh.triangles[:, 0], dtype=np.float64)
        self.normal = np.asarray(mesh.face_normals, dtype=np.float64)

    def first_hits(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rays (origins ``o``, unit directions ``d``, (N, 3), part frame) that hit, and how far."""
        face = self.scene.run(
            ((o - self.origin) * self.scale).astype(np.float32), d.astype(np.float32)
        )
        rays = np.flatnonzero(face != -1)
        n = self.normal[face[rays]]
        along = np.einsum("ni,ni->n", d[rays], n)
        kept = np.abs(along) > 1e-5  # a ray in its triangle's plane: no single point
        rays, n, along = rays[kept], n[kept], along[kept]
        to_plane = np.einsum("ni,ni->n", self.corner[face[rays]] - o[rays], n)
        return rays, to_plane / along


class KeypointVisibility:
    """Per camera and keypoint, the depth other parts hide it at, and the weight left.

    Pure geometry: the keypoints' world points and the parts' placements at
    a pose come from the caller (:meth:`at` computes both from ``q``).
    """

    def __init__(self, body: Body, rig: Rig, keypoints: BodyKeypoints) -> None:
        self.body, self.rig, self.keypoints = body, rig, keypoints
        C, P, K = len(rig), len(body.parts), len(keypoints)
        hides, trunk = np.zeros((P, K), bool), np.zeros((P, K), bool)
        for k, j in enumerate(keypoints.joint):
            own, trunk_part = own_parts(body, int(j))
            hides[:, k] = [p not in own and p != trunk_part for p in range(P)]
            if trunk_part is not None:
                trunk[trunk_part, k] = True
        #: per part, the (camera, keypoint) rays it is tested on (row c * K + k) and which of
        #: them it is the trunk of
        self._rays = [np.flatnonzero(np.tile(hides[p] | trunk[p], C)) for p in range(P)]
        self._trunk = [np.tile(trunk[p], C)[rows] for p, rows in enumerate(self._rays)]
        self._eyes = np.array([cam.center for cam in rig])
        self._surfaces = [
            _PartSurface(p.mesh) if len(r) else None
            for p, r in zip(body.parts, self._rays, strict=True)
        ]

    def at(self, q: np.ndarray) -> tuple[np.ndarray, list]:
        """The keypoints' world points ``(K, 3)`` and the parts' placements at ``q``."""
        return self.keypoints.world_points(self.body, q), self.body.part_placements(q)

    def depths(self, world: np.ndarray, placements: list) -> np.ndarray:
        """``(C, K)``: :math:`b_{ck}` [m], 0 where nothing hides a keypoint.

        ``world`` (K, 3): the keypoints; ``placements``: the parts' ``oMi``
        (:meth:`Body.part_placements`), both at the same pose.
        """
        C, K = len(self.rig), len(self.keypoints)
        rays = world[None] - self._eyes[:, None]  # (C, K, 3)
        distance = np.linalg.norm(rays, axis=2).ravel()
        direction = rays.reshape(-1, 3) / distance[:, None]
        origin = np.repeat(self._eyes, K, axis=0)
        other = np.zeros(C * K)  # depth behind the nearest hiding part
        trunk = np.zeros(C * K)  # depth inside the trunk part
        for surface, M, rows, is_trunk in zip(
            self._surfaces, placements, self._rays, self._trunk, strict=True
        ):
            if surface is None:
                continue
            o = (origin[rows] - M.translation) @ M.rotation  # into the part frame
            d = direction[rows] @ M.rotation
            ray, t = surface.first_hits(o, d)
            if not len(ray):
                continue
            r = rows[ray]
            depth = np.maximum(distance[r] - t, 0.0)
            np.maximum.at(other, r[~is_trunk[ray]], depth[~is_trunk[ray]])
            trunk[r[is_trunk[ray]]] = depth[is_trunk[ray]]
        trunk = trunk.reshape(C, K)
        return np.maximum(other.reshape(C, K), trunk - trunk.min(axis=0))

    def weights(self, world: np.ndarray, placements: list) -> np.ndarray:
        """``(C, K)``: each detection's weight factor in (0, 1] (arguments of :meth:`depths`)."""
        return 1.0 / (1.0 + (self.depths(world, placements) / HIDDEN_DEPTH) ** 2)

    def detection_weights(
        self, world: np.ndarray, placements: list, camera: np.ndarray, index: np.ndarray
    ) -> np.ndarray:
        """The factors of detections ``(camera, index)`` (the module docstring's rule)."""
        w = self.weights(world, placements)[camera, index]
        seen = np.bincount(index[w >= 0.5], minlength=len(self.keypoints))
        return np.where(seen[index] >= MIN_SEEN, w, 1.0)
