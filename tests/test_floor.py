"""The floor constraint (kctrack.solver.constraints.floor): rows, the QP, the loop."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import load_body

from kctrack.exceptions import SettingsError
from kctrack.solver.constraints import JointLimits, build_constraints
from kctrack.solver.constraints.floor import REACH, FloorContact
from kctrack.solver.gauss_newton import LoopSettings, Objective, minimize
from kctrack.solver.manifold_gaussian import ManifoldGaussian
from kctrack.solver.qp import LimitedStep
from kctrack.solver.terms import GaussianTerm


def _heights(floor: FloorContact, q: np.ndarray) -> np.ndarray:
    world = floor.world_points(q)
    return np.concatenate([p[:, 2] for p in world])


@pytest.mark.parametrize("name", ["human", "human_fixed", "erd_human"])
def test_rows_are_the_contact_heights_derivative_on_the_manifold(body_cache, name):
    """C delta = d/de z(q (+) e delta) at e = 0, by central differences with pin.integrate."""
    body = load_body(body_cache, name)
    floor = FloorContact(body, height=-5.0)  # far below: none violated
    assert floor.size > 0
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = body.random_configuration(rng, 0.5)
        delta = rng.normal(size=body.nv)
        index, z, C = floor.contacts(q)
        assert len(z) == floor.size
        np.testing.assert_array_equal(z, _heights(floor, q)[index])
        # each foot's rows are its lowest vertices
        world = floor.world_points(q)
        start = np.cumsum([0] + [len(p) for p in world])
        for p, lo, hi in zip(world, start[:-1], start[1:], strict=True):
            mine = z[(index >= lo) & (index < hi)]
            assert mine.max() <= np.sort(p[:, 2])[len(mine) - 1]
        eps = 1e-6
        up = _heights(floor, pin.integrate(body.model, q, eps * delta))[index]
        down = _heights(floor, pin.integrate(body.model, q, -eps * delta))[index]
        np.testing.assert_allclose(C @ delta, (up - down) / (2 * eps), rtol=1e-6, atol=1e-8)
        lin = floor.linearise(q)
        gap = -5.0 - z  # out of reach: inactive
        np.testing.assert_array_equal(lin.lower, np.where(-gap > REACH, -1e20, gap))


def test_the_feet_are_the_lowest_leaf_parts(body_cache):
    body = load_body(body_cache, "human")
    floor = FloorContact(body, height=-5.0)
    assert sorted(body.parts[k].name for k in floor.parts) == [
        "subtalar_angle_l",
        "subtalar_angle_r",
    ]
    # the violation is the feet's mesh's own lowest point
    lowest = min(
        (p.mesh.vertices @ M.rotation.T + M.translation)[:, 2].min()
        for k, (p, M) in enumerate(
            zip(body.parts, body.part_placements(body.neutral()), strict=True)
        )
        if k in floor.parts
    )
    assert _heights(floor, body.neutral()).min() == pytest.approx(lowest, abs=1e-9)
    assert floor.violation(body.neutral()) == 0.0
    assert FloorContact(body, height=lowest + 0.05).violation(body.neutral()) == pytest.approx(0.05)


def _lowered(body, depth: float) -> tuple[np.ndarray, float]:
    """A pose whose feet reach ``depth`` below the floor, and the floor's height."""
    q = body.neutral()
    floor = FloorContact(body, height=-5.0)
    return q, float(_heights(floor, q).min()) + depth


def test_a_fit_pulled_through_the_floor_stands_on_it(body_cache):
    """A prior that pulls the feet 5 cm below the floor: the fit stops on the floor.

    It starts outside (the prior's own mean), so the loop restores feasibility first.
    """
    body = load_body(body_cache, "human")
    q_target, height = _lowered(body, 0.05)
    floor = FloorContact(body, height=height)
    information = np.eye(body.nv) * 1e4
    objective = Objective(body, [GaussianTerm(ManifoldGaussian(body.model, q_target, information))])
    solve = LimitedStep(body, 1e-6, [JointLimits(body), floor])
    settings = LoopSettings(max_iterations=30, scale_iterations=0)
    sol = minimize(objective, q_target, solve, settings, np.zeros(body.nv, bool))
    assert floor.violation(q_target) == pytest.approx(0.05)
    assert floor.violation(sol.x.q) < 1e-4  # on the floor, to the linearisation's error
    assert _heights(floor, sol.x.q).min() == pytest.approx(height, abs=1e-4)
    # free, the same fit stays on its target
    free = minimize(objective, q_target, LimitedStep(body, 1e-6), settings, np.zeros(body.nv, bool))
    np.testing.assert_allclose(free.x.q, q_target, atol=1e-9)


def test_a_step_within_the_floor_is_the_qps_minimiser(body_cache):
    """The constrained step against scipy's SLSQP on the same QP."""
    from scipy.optimize import minimize as scipy_minimize

    body = load_body(body_cache, "human")
    q, height = _lowered(body, -0.01)  # 1 cm above the floor
    floor = FloorContact(body, height=height)
    solve = LimitedStep(body, 1e-6, [JointLimits(body), floor])
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3 * body.nv, body.nv))
    H = A.T @ A
    g = H @ np.concatenate([[0.0, 0.0, -0.05], np.zeros(body.nv - 3)])  # 5 cm straight down
    pinned = np.zeros(body.nv, bool)
    delta = solve(H, g, q, pinned)
    lin = floor.linearise(q)
    assert np.all(lin.C @ delta >= lin.lower - 1e-7)
    problem_P = H + 1e-6 * np.diag(np.diag(H))
    lower, upper = body.limit_gaps(q)
    ref = scipy_minimize(
        lambda x: 0.5 * x @ problem_P @ x - g @ x,
        np.zeros(body.nv),
        jac=lambda x: problem_P @ x - g,
        bounds=[
            (lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None)
            for lo, hi in zip(lower, upper, strict=True)
        ],
        constraints=[
            {"type": "ineq", "fun": lambda x: lin.C @ x - lin.lower, "jac": lambda x: lin.C}
        ],
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 500},
    )
    cost = 0.5 * delta @ problem_P @ delta - g @ delta
    assert cost <= ref.fun + 1e-7 * abs(ref.fun)
    np.testing.assert_allclose(delta, ref.x, atol=1e-5)


def test_named_constraints_and_their_errors(body_cache):
    body = load_body(body_cache, "human")
    limits, floor = build_constraints(body, ["floor=-0.95"])
    assert isinstance(limits, JointLimits) and floor.height == -0.95
    standing = body.neutral()
    standing[2] = 1.0  # the feet on z = 0
    assert build_constraints(body, ["floor"], standing)[1].height == 0.0
    with pytest.raises(SettingsError, match="unknown constraint 'wall'.*known: floor"):
        build_constraints(body, ["wall"])
    with pytest.raises(SettingsError, match="height in metres"):
        build_constraints(body, ["floor=low"])
    # a floor far above the feet at the start is not this trial's floor: refused, with the height
    with pytest.raises(SettingsError, match=r"lies 0\.99 m above the feet.*floor=-0\.99"):
        build_constraints(body, ["floor"], body.neutral())  # the human's pelvis at z = 0
    # an arm stands on its base, which ends no chain: it has no foot to hold
    with pytest.raises(SettingsError, match="found no foot"):
        build_constraints(load_body(body_cache, "panda"), ["floor"])


def test_a_fused_track_keeps_its_feet_out_of_the_floor(body_cache):
    """Keypoints and displacements of a body whose feet go 2 cm through a floor.

    Floors at the truth's lowest foot point over the sequence (the truth
    touches it) and 2 cm above that (the evidence goes through). With the
    constraint every smoothed pose stays within the loop's tolerance of the
    floor, and on the first as accurate as without; without it the second
    goes through.
    """
    from conftest import fused_sequence

    from kctrack import PoseTable
    from kctrack.evaluation import pose_errors
    from kctrack.solver.gauss_newton import FEASIBLE
    from kctrack.tracking.options import TrackerOptions
    from kctrack.tracking.sequence import track_sequence

    body = load_body(body_cache, "human")
    sim, kp, folders = fused_sequence(body, 20)
    feet = FloorContact(body, sim.qs[0], height=-50.0)  # below everything: the feet alone
    lowest = float(
        min(np.concatenate([p[:, 2] for p in feet.world_points(q)]).min() for q in sim.qs)
    )
    start = PoseTable.from_configurations(body, [0], [sim.qs[0]])
    truth = PoseTable.from_configurations(body, range(len(sim.qs)), list(sim.qs))

    def track(height: float, constrained: bool) -> tuple[float, float]:
        options = TrackerOptions(constraints=(f"floor={height}",) if constrained else ())
        seq = track_sequence(
            body,
            sim.rig,
            sim.observations,
            start,
            options,
            keypoints=folders,
            keypoint_map=kp,
            smooth=5,
        )
        floor = FloorContact(body, sim.qs[0], height)
        depth = max(floor.violation(seq.table.configuration(body, r)) for r in range(len(sim.qs)))
        return depth, pose_errors(truth, seq.table).joint_rms

    free, held = track(lowest, False), track(lowest, True)
    assert held[0] <= FEASIBLE and held[1] <= 1.05 * free[1]
    free, held = track(lowest + 0.02, False), track(lowest + 0.02, True)
    assert free[0] > 0.015 and held[0] <= FEASIBLE
