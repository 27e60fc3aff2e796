"""The constraint registry (kctrack.solver.constraints): a new one is a class and one line."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_body

from kctrack.solver import constraints
from kctrack.solver.constraints import Linearised, build_constraints
from kctrack.solver.gauss_newton import LoopSettings, Objective, minimize
from kctrack.solver.manifold_gaussian import ManifoldGaussian
from kctrack.solver.qp import LimitedStep
from kctrack.solver.terms import GaussianTerm


class Wall:
    """The base origin at or behind the wall x = value (one row, written here as a user would)."""

    name, size = "wall", 1
    help = "the base at or behind x = 0, wall=X behind x = X [m]"

    def __init__(self, body, reference, x: float = 0.0) -> None:
        self.body, self.x = body, x

    @staticmethod
    def parse(value):
        return {} if value is None else {"x": float(value)}

    def _x_row(self, q):
        data = self.body.kinematics(q)
        J = self.body.joint_jacobians(np.array([1]), data)[0]  # the free-flyer joint, WORLD
        p = self.body.joint_placements(np.array([1]), data)[0].translation
        return p[0], J[0] + p[2] * J[4] - p[1] * J[5]  # e_x . (v + w x p)

    def linearise(self, q):
        x, row = self._x_row(q)
        return Linearised(row[None], np.array([-1e20]), np.array([self.x - x]))

    def violation(self, q):
        return max(self._x_row(q)[0] - self.x, 0.0)


def test_the_command_line_offers_a_registered_constraint_with_its_help(monkeypatch, capsys):
    from kctrack.cli import main

    monkeypatch.setitem(constraints.CONSTRAINTS, "wall", Wall)
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "wall: the base at or behind x = 0" in " ".join(capsys.readouterr().out.split())
    with pytest.raises(SystemExit) as stop:  # argparse refuses it before any work
        main(["run", "trial", "--constraint", "wall=x", "--out", "o"])
    assert stop.value.code == 2
    assert "--constraint: wall=x: could not convert" in capsys.readouterr().err


def test_a_constraint_registered_by_one_line_holds_in_the_loop(body_cache, monkeypatch):
    body = load_body(body_cache, "human")
    monkeypatch.setitem(constraints.CONSTRAINTS, "wall", Wall)
    limits, wall = build_constraints(body, ["wall=0.1"])
    assert wall.x == 0.1
    target = body.neutral()
    target[0] = 0.3  # a prior pulling the base through the wall
    objective = Objective(
        body, [GaussianTerm(ManifoldGaussian(body.model, target, np.eye(body.nv)))]
    )
    settings = LoopSettings(max_iterations=30, scale_iterations=0, step_sigma_tolerance=0.0)
    sol = minimize(
        objective,
        body.neutral(),
        LimitedStep(body, 1e-6, [limits, wall]),
        settings,
        np.zeros(body.nv, bool),
    )
    assert sol.x.q[0] == pytest.approx(0.1, abs=1e-9)
    np.testing.assert_allclose(np.delete(sol.x.q, 0), np.delete(target, 0), atol=1e-9)


class Unreachable:
    """A row no step within the joint limits can meet: knee_angle_r beyond its upper limit."""

    name, size = "unreachable", 1

    def __init__(self, body) -> None:
        self.body = body
        self.v = body.coordinate("knee_angle_r").idx_v

    def linearise(self, q):
        row = np.zeros((1, self.body.nv))
        row[0, self.v] = 1.0
        _, upper = self.body.limit_gaps(q)
        return Linearised(row, np.array([upper[self.v] + 0.5]), np.array([1e20]))

    def violation(self, q):
        return 0.0


def test_rows_that_cannot_be_met_are_dropped_for_the_box_and_counted(body_cache):
    from kctrack.solver.constraints import JointLimits

    body = load_body(body_cache, "human")
    solve = LimitedStep(body, 1e-6, [JointLimits(body), Unreachable(body)])
    H, g = np.eye(body.nv), np.zeros(body.nv)
    g[solve.constraints[1].v] = -1.0  # pulls the knee down: the row can only be met beyond the box
    q = body.neutral()
    delta = solve(H, g, q, np.zeros(body.nv, bool))
    lower, upper = body.limit_gaps(q)
    assert solve.relaxed == 1
    assert np.all(delta >= lower - 1e-12) and np.all(delta <= upper + 1e-12)
