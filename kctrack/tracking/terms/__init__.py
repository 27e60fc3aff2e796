"""The terms of each frame's objective: a sum of robust least-squares pieces.

Each term owns its residuals, its robust scale and loss, its Gauss-Newton
block and its cost, all evaluated on one :class:`~kctrack.tracking.configuration.Configuration`
(see :mod:`kctrack.tracking.terms.base`). The common loop
(:mod:`kctrack.tracking.gauss_newton`) owns the QP with the joint limits,
the line search and the stopping rule. A new cue is a new file here.
"""

from kctrack.tracking.terms.base import Term
from kctrack.tracking.terms.gaussian import GaussianTerm
from kctrack.tracking.terms.keypoints import KeypointTerm
from kctrack.tracking.terms.pixels import PixelTerm

__all__ = ["GaussianTerm", "KeypointTerm", "PixelTerm", "Term"]
