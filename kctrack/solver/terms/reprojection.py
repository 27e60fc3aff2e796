r"""Points fixed on the body reprojected onto target pixels, with a robust loss.

What the pixel and the keypoint terms share. Point ``n`` is ``p_n`` in the
frame of body index ``k_n`` (a part or a joint), seen by camera ``c_n`` and
meant to project to ``x_n`` (distorted pixels). With
:math:`e_n = \|x_n - \pi_{c_n}({}^oM_{k_n}(q)\, p_n)\|` and the robust scale
:math:`\sigma` (the Rayleigh median of the norms, :mod:`kctrack.solver.robust`):

.. math::

    F = \frac{1}{\sigma^2} \sum_n w_n\, \rho_c(e_n), \qquad
    H = \frac{1}{\sigma^2} \sum_n \lambda_n J_n^\top B_n^\top B_n J_n, \qquad
    g = \frac{1}{\sigma^2} \sum_n \lambda_n J_n^\top B_n^\top r_n

with :math:`B_n = C^c W(X_n)` of eqs. (7)-(8), :math:`J_n` the WORLD joint
Jacobian of the point's frame, :math:`\lambda_n = w_n\, \rho'(e_n)/e_n` the
IRLS weight and :math:`c = k \sigma` the loss threshold.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kctrack.motion.fused_kernels import PackedRig, PointResiduals, residuals_and_blocks
from kctrack.motion.pixel_jacobian import NormalEquations, normal_equations
from kctrack.solver.configuration import Configuration
from kctrack.solver.robust import (
    Loss,
    masked_median,
    robust_cost,
    robust_weights,
    scale_from_median,
)


@dataclass
class ReprojectionState:
    """The points evaluated at ``x``: residuals, norms, validity and B blocks.

    ``J`` holds the Jacobians of the frames the points sit on, ``rows`` each
    point's row in it.
    """

    x: Configuration
    points: PointResiduals
    J: np.ndarray
    rows: np.ndarray
    _normal: dict = field(default_factory=dict, repr=False)

    @property
    def median(self) -> float:
        """Median residual norm of the valid points [px] (NaN if none)."""
        if "median" not in self._normal:
            self._normal["median"] = masked_median(self.points.norm, self.points.valid)
        return self._normal["median"]


class ReprojectionTerm:
    """Robust reprojection of body points (module docstring); ``on_joints`` picks the index set.

    Args:
        index: body index of each point (N,): a part (``on_joints`` False) or a
            Pinocchio joint id.
        local: the points in those frames (N, 3) [m].
        camera: rig index of each point (N,).
        target: the pixels they must project to (N, 2) [px, distorted].
        weight: confidences (N,).
        rig: the cameras, packed.
        loss, k: robust loss and its threshold in units of the scale.
        min_scale: floor of the scale [px].
    """

    name = "reprojection"
    on_joints = False

    def __init__(
        self,
        index: np.ndarray,
        local: np.ndarray,
        camera: np.ndarray,
        target: np.ndarray,
        weight: np.ndarray,
        rig: PackedRig,
        loss: Loss,
        k: float,
        min_scale: float,
    ) -> None:
        self.index, self.local, self.camera = index, local, camera
        self.target, self.weight, self.rig = target, weight, rig
        self.loss, self.k, self.min_scale = loss, k, min_scale
        self.sigma = min_scale
        self.threshold = k * min_scale

    @property
    def needs_parts(self) -> bool:
        """Whether the points sit on parts."""
        return not self.on_joints

    @property
    def joints(self) -> np.ndarray | None:
        """The joints the points sit on (None for parts)."""
        return np.unique(self.index) if self.on_joints else None

    def __len__(self) -> int:
        return len(self.index)

    def evaluate(self, x: Configuration) -> ReprojectionState:
        """Residuals and B blocks at ``x``."""
        if self.on_joints:
            R, t, J = x.joint_R, x.joint_t, x.joint_J
            index = x.joint_rows(self.index)
        else:
            R, t, J = x.part_R, x.part_t, x.part_J
            index = self.index
        points = residuals_and_blocks(R, t, index, self.local, self.camera, self.rig, self.target)
        return ReprojectionState(x, points, J, index)

    def rescale(self, state: ReprojectionState) -> None:
        """The scale from the median residual norm, floored at ``min_scale``."""
        self.sigma = scale_from_median(state.median, self.min_scale)
        self.threshold = self.k * self.sigma

    def base_weights(self, state: ReprojectionState) -> np.ndarray:
        """Confidences of the valid points (0 behind a camera)."""
        return self.weight * state.points.valid

    def robust_cost(self, state: ReprojectionState) -> float:
        r""":math:`\sum_n w_n \rho(e_n)` [px^2], not divided by the scale."""
        p = state.points
        return robust_cost(p.norm, self.threshold, self.loss, self.base_weights(state))

    def cost(self, state: ReprojectionState) -> float:
        """:math:`F` (module docstring)."""
        return self.robust_cost(state) / self.sigma**2

    def raw_normal_equations(
        self, state: ReprojectionState, with_squared: bool = False
    ) -> NormalEquations:
        """IRLS normal equations in [px^2] (not divided by the scale)."""
        key = ("raw", self.threshold, with_squared)
        if not with_squared and ("raw", self.threshold, True) in state._normal:
            return state._normal[("raw", self.threshold, True)]  # H and g are the same
        if key not in state._normal:
            p = state.points
            w = self.base_weights(state) * robust_weights(p.norm, self.threshold, self.loss)
            state._normal[key] = normal_equations(
                p.B, state.rows, state.J, p.residual, w, with_squared
            )
        return state._normal[key]

    def normal_equations(self, state: ReprojectionState) -> tuple[np.ndarray, np.ndarray]:
        """:math:`(H, g)` (module docstring)."""
        ne = self.raw_normal_equations(state)
        s2 = self.sigma**2
        return ne.H / s2, ne.g / s2

    def exact(self, state: ReprojectionState, tolerance: float) -> bool:
        """Whether the RMS residual is below ``tolerance`` [px] (no points: True)."""
        return 2.0 * self.robust_cost(state) < tolerance**2 * max(len(self), 1)

    def noise_ratio(self, state: ReprojectionState) -> float:
        """Unfloored scale over the scale in use (inf without valid points)."""
        if not np.any(state.points.valid):
            return float("inf")
        return scale_from_median(state.median, 0.0) / self.sigma
