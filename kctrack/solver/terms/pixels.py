r"""The paper's pixel-displacement term (eqs. 8-10, iterated to remove the bias).

Each associated pixel ``x`` of image f is a surface point ``p`` of a part
(cast at the frame's start pose); at image f + 1 it must project to
:math:`x + dx`. The term is :class:`~kctrack.solver.terms.reprojection.ReprojectionTerm`
on the parts, floored at 0.05 px for exact data; it is *relative*: it
measures the motion from image f, not where the body is.
"""

from __future__ import annotations

from kctrack.solver.terms.reprojection import ReprojectionTerm


class PixelTerm(ReprojectionTerm):
    """Pixel displacements of one frame as a term (module docstring)."""

    name = "pixels"
    on_joints = False
