"""The terms of each frame's objective: a sum of robust least-squares pieces.

Each term owns its residuals, its robust scale and loss, its Gauss-Newton
block and its cost, all evaluated on one :class:`~kctrack.solver.configuration.Configuration`
(see :mod:`kctrack.solver.terms.base`). The common loop
(:mod:`kctrack.solver.gauss_newton`) owns the QP with the joint limits,
the line search and the stopping rule. A new cue is a new file here.
"""

from kctrack.solver.terms.base import Term
from kctrack.solver.terms.gaussian import GaussianTerm
from kctrack.solver.terms.keypoints import KeypointTerm
from kctrack.solver.terms.pixels import PixelTerm

__all__ = ["GaussianTerm", "KeypointTerm", "PixelTerm", "Term"]
