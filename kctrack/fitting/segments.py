r"""Segment groups of a body: which joint origins one size factor scales (``kctrack scale``).

Each URDF joint whose origin is offset from its parent's (a hip, a knee, a
shoulder...) starts a segment of length :math:`\|t_j\|`; left and right
joints of the same name (``_l``/``_r``, ``left_``/``right_``) share one
factor, so a segment group ``g`` scales as :math:`t_j \leftarrow s_g t_j`.
A keypoint offset on a part scales with the segment the part spans (its
child segments' mean factor; a leaf such as a foot, a hand or the head
takes the factor of the segment it hangs from).
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kctrack.body.body import Body
from kctrack.exceptions import KctrackError
from kctrack.keypoints.keypoint_map import BodyKeypoints


class ScaleError(KctrackError):
    """The fitted segment lengths are implausible, or there is too little to fit."""


def segment_group(name: str) -> str:
    """A joint name without its side: ``knee_angle_r`` and ``left_knee_Z`` -> ``knee_angle``..."""
    out = re.sub(r"^(left|right|l|r)_", "", name, flags=re.IGNORECASE)
    return re.sub(r"_(l|r|left|right)(?=_|$)", "", out, flags=re.IGNORECASE)


@dataclass
class BodyScaling:
    """Segment groups of a body and what each factor moves.

    ``joints`` the Pinocchio joints with an offset origin, ``group`` each
    one's group index, ``t0`` their original translations (n, 3);
    ``link_group`` per Pinocchio joint the groups whose mean factor scales
    the geometry and keypoint offsets of its part; ``links`` per group the
    link its segment lies on (the parent's, side removed: ``femur`` for
    ``knee_angle``), what a person calls the segment; ``chains`` which of
    the ``joints`` each Pinocchio joint hangs from.
    """

    names: list[str]
    joints: np.ndarray
    group: np.ndarray
    t0: np.ndarray
    link_groups: list[list[int]]
    links: list[str]
    #: ``(njoints, n)``: 1 where joint ``joints[a]`` is on the chain from the root to joint j
    chains: np.ndarray

    @classmethod
    def of(cls, body: Body) -> BodyScaling:
        """The groups of ``body``'s model."""
        model = body.model
        first = 1 if body.fixed_base else 2
        joints, groups, t0 = [], [], []
        names: list[str] = []
        for j in range(first, model.njoints):
            t = np.array(model.jointPlacements[j].translation)
            if body.fixed_base and model.parents[j] == 0:
                continue  # where the base is mounted, not a segment
            if np.linalg.norm(t) < 1e-6:
                continue
            g = segment_group(model.names[j])
            if g not in names:
                names.append(g)
            joints.append(j)
            groups.append(names.index(g))
            t0.append(t)
        if not joints:
            raise ScaleError("the body has no segment to scale (no offset joint)")
        parents = list(model.parents)
        link_groups: list[list[int]] = []
        for j in range(model.njoints):
            children = [g for jj, g in zip(joints, groups, strict=True) if parents[jj] == j]
            if not children:  # a leaf: the segment it hangs from
                k = j
                while k > 0 and k not in joints:
                    k = parents[k]
                children = [groups[joints.index(k)]] if k > 0 else []
            link_groups.append(children)
        links = []
        for g in range(len(names)):
            parent = model.parents[joints[groups.index(g)]]
            on = [f.name for f in model.frames if f.type == pin.BODY and f.parentJoint == parent]
            links.append(segment_group(on[0]) if on else names[g])
        chains = np.zeros((model.njoints, len(joints)))
        for j in range(model.njoints):
            for a in model.supports[j]:
                if a in joints:
                    chains[j, joints.index(a)] = 1.0
        return cls(
            names, np.array(joints), np.array(groups), np.array(t0), link_groups, links, chains
        )

    @functools.cached_property
    def _averaging(self) -> tuple[np.ndarray, np.ndarray]:
        """Per joint, the weights of its groups' mean ``(njoints, ngroups)``; joints without."""
        M = np.zeros((len(self.link_groups), len(self.names)))
        for j, g in enumerate(self.link_groups):
            for k in g:
                M[j, k] += 1.0 / len(g)
        return M, np.array([not g for g in self.link_groups])

    def link_factors(self, s: np.ndarray) -> np.ndarray:
        """Per Pinocchio joint, the factor of its part's geometry and offsets.

        The mean of its groups' factors; a part without one takes the factors'
        geometric mean.
        """
        M, alone = self._averaging
        out = M @ s
        out[alone] = float(np.exp(np.mean(np.log(s))))
        return out

    def scaled(self, body: Body, s: np.ndarray) -> Body:
        """A copy of ``body`` with its joint placements at the factors ``s``; ``body`` unchanged."""
        out = body.copy()
        self.place(out, s)
        return out

    def place(self, body: Body, s: np.ndarray) -> None:
        """Set ``body``'s joint placements to the factors ``s``, in place.

        For a fit's own working copy (:func:`kctrack.fitting.scale.fit_scale`);
        elsewhere :meth:`scaled` leaves the caller's body alone.
        """
        for j, g, t in zip(self.joints, self.group, self.t0, strict=True):
            body.model.jointPlacements[int(j)].translation = s[g] * t

    def urdf_factors(self, body: Body, s: np.ndarray) -> tuple[dict[str, float], dict[str, float]]:
        """The factors by URDF name: joint origins (fixed joints too) and link geometry."""
        model = body.model
        link_f = self.link_factors(s)
        joint = {
            model.names[int(j)]: float(s[g]) for j, g in zip(self.joints, self.group, strict=True)
        }
        link = {}
        for frame in model.frames:
            if frame.type == pin.BODY:
                link[frame.name] = float(link_f[frame.parentJoint])
            elif frame.type == pin.FIXED_JOINT:
                joint[frame.name] = float(link_f[frame.parentJoint])
        return joint, link

    def point_jacobian(
        self, body: Body, data: pin.Data, joint: np.ndarray, local: np.ndarray, s: np.ndarray
    ) -> np.ndarray:
        r"""``(N, 3, G)``: :math:`\partial X / \partial \log s`, points on the body per log-factor.

        A point fixed on joint :math:`j` at :math:`f_j(s)\, p + \delta` (``local`` =
        :math:`p`, before its part's factor :math:`f_j`, :meth:`link_factors`)
        sits at :math:`X = {}^oM_j (f_j\, p + \delta)`. Each scaled joint
        :math:`a` on the chain from the root to :math:`j` shifts everything
        after it by :math:`{}^oR_{\lambda(a)}\, s_{g(a)} t^0_a` per unit
        :math:`\log s_{g(a)}` (its origin's offset in the parent's frame is
        :math:`s_g t^0_a`), and the part's own factor moves the point by
        :math:`{}^oR_j\, p\, \partial f_j / \partial \log s`. ``data``: the
        kinematics of ``body`` placed at ``s`` (:meth:`place`).
        """
        model, G = body.model, len(self.names)
        oMi = data.oMi.tolist()
        joint = np.asarray(joint, dtype=int)
        parents = [model.parents[int(a)] for a in self.joints]
        # each scaled joint's shift of all after it, per unit of its group's log-factor
        shift = np.array([oMi[p].rotation @ (s[g] * t) for p, g, t in
                          zip(parents, self.group, self.t0, strict=True)])  # fmt: skip
        chain = self.chains[joint]  # (N, n): the scaled joints from the root to j
        out = np.einsum("na,ai,ag->nig", chain, shift, np.eye(G)[self.group])
        M, alone = self._averaging
        f = self.link_factors(s)
        dlog_f = np.where(alone[joint, None], f[joint, None] / G, M[joint] * s)
        R = np.array([oMi[j].rotation for j in joint.tolist()]).reshape(-1, 3, 3)
        return out + np.einsum("nij,nj,ng->nig", R, np.asarray(local, float), dlog_f)

    def keypoints(self, kp: BodyKeypoints, s: np.ndarray) -> BodyKeypoints:
        """``kp`` with each offset scaled by its part's factor."""
        f = self.link_factors(s)[kp.joint]
        return BodyKeypoints(kp.map, kp.joint, kp.local * f[:, None])
