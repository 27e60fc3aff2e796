r"""The interface every term of a frame's objective implements.

A frame minimises :math:`F(q) = \sum_t F_t(q)`, each :math:`F_t` in units of
its own noise (a negative log-likelihood, so terms measured in sub-pixel
flow and in pixel-sized keypoint errors add up correctly). At a
configuration a term returns its state, and from it its cost
:math:`F_t` and Gauss-Newton block :math:`(H_t, g_t)` with
:math:`F_t(q \oplus \delta) \approx F_t(q) - g_t^\top \delta + \tfrac12 \delta^\top H_t \delta`.

Pixel displacements and the motion prior measure the motion from the
previous frame's pose, whose own uncertainty the tracker then marginalises
(:mod:`kctrack.tracking.pose_filter`); keypoints measure the pose itself.
A term's length is its number of residuals (0 for a Gaussian prior): the
loop's cost test allows each a rounding error.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from kctrack.solver.configuration import Configuration


class Term(Protocol):
    """One piece of the objective (module docstring)."""

    name: str
    #: whether the term reads the parts' kinematics
    needs_parts: bool
    #: the Pinocchio joints whose kinematics it reads (None: none)
    joints: np.ndarray | None

    def __len__(self) -> int:
        """The number of residuals (points) the term holds."""
        ...

    def evaluate(self, x: Configuration) -> object:
        """The term's state at ``x`` (residuals, blocks): what the other methods take."""
        ...

    def rescale(self, state: object) -> None:
        """Re-estimate the robust scale from the residuals of ``state``."""
        ...

    def cost(self, state: object) -> float:
        """:math:`F_t` at the state's configuration (dimensionless)."""
        ...

    def normal_equations(self, state: object) -> tuple[np.ndarray, np.ndarray]:
        """:math:`(H_t, g_t)`, (nv, nv) and (nv,)."""
        ...

    def exact(self, state: object, tolerance: float) -> bool:
        """Whether the residuals are at numerical precision (RMS below ``tolerance`` [px])."""
        ...

    def noise_ratio(self, state: object) -> float:
        """Unfloored noise scale over the scale in use (inf when the term has no data)."""
        ...
