"""The solver every estimate shares: robust terms on the configuration manifold.

A frame's or a fit's objective is a sum of terms (:mod:`kctrack.solver.terms`),
each evaluated on one :class:`~kctrack.solver.configuration.Configuration`;
:mod:`kctrack.solver.gauss_newton` minimises it, each step a proxsuite QP
with the URDF's joint limits (:mod:`kctrack.solver.qp`), under the robust
losses of :mod:`kctrack.solver.robust`.
"""
