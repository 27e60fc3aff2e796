"""Largest finite-difference mismatch of every Jacobian block, on seeded random configurations.

Central differences on the manifold (``pin.integrate`` along each tangent
direction, step 1e-6) against the analytic blocks, for every shipped and
example-robot-data body, free-flyer and fixed base, with and without lens
distortion. Prints the largest absolute mismatch and its size relative to
the block's largest entry. The tests assert tolerances; this prints figures.

    python benchmarks/fd_mismatch.py
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from kctrack import Body
from kctrack.camera.projection_jacobian import pixel_jacobian_wrt_point
from kctrack.data import body_urdf
from kctrack.motion.pixel_jacobian import (
    normal_equations,
    pixel_jacobian,
    project_and_differentiate,
    twist_to_pixel,
)
from kctrack.motion.point_velocity import placements_arrays, point_jacobian, w_block, world_points
from kctrack.simulate.rig import ring_rig

H = 1e-6
BODIES = [
    ("paper_chain", False),
    ("human", False),
    ("erd_human", False),
    ("panda", True),
    ("human", True),
]
DIST = np.array([-0.15, 0.02, 1e-3, -1e-3, 0.0])


def report(name, analytic, fd, worst):
    err = np.abs(analytic - fd).max()
    rel = err / max(np.abs(fd).max(), 1e-300)
    worst.setdefault(name, []).append((err, rel))


def main() -> None:
    worst: dict[str, list] = {}
    for name, fixed in BODIES:
        body = Body.from_urdf(body_urdf(name), fixed_base=fixed)
        for seed in range(3):
            rng = np.random.default_rng(seed)
            q = body.random_configuration(rng, scale=0.5)
            if fixed:
                body.set_base_placement(
                    pin.SE3(pin.exp3(rng.normal(0, 0.3, 3)), rng.normal(0, 0.1, 3))
                )
            else:
                q[:3] = rng.normal(0, 0.05, 3)
            part, local = body.sample_surface(6, seed)

            def positions(qq, part=part, local=local, body=body):
                return world_points(*placements_arrays(body.part_placements(qq)), part, local)

            X = positions(q)
            J = body.part_jacobians(body.kinematics(q))
            M = point_jacobian(X, part, J)
            for dist in (None, DIST):
                rig = ring_rig(3, distance=3.0, distortion=dist)
                cams = rng.integers(0, 3, len(part))
                _, C = project_and_differentiate(rig, cams, X)
                A = pixel_jacobian(twist_to_pixel(C, X), part, J)
                fd_M, fd_A = np.empty_like(M), np.empty_like(A)
                for k in range(body.nv):
                    e = np.zeros(body.nv)
                    e[k] = H
                    qp, qm = pin.integrate(body.model, q, e), pin.integrate(body.model, q, -e)
                    fd_M[:, :, k] = (positions(qp) - positions(qm)) / (2 * H)
                    pp = project_and_differentiate(rig, cams, positions(qp))[0]
                    pm = project_and_differentiate(rig, cams, positions(qm))[0]
                    fd_A[:, k] = ((pp - pm) / (2 * H)).ravel()
                label = "distorted" if dist is not None else "pinhole"
                report(f"A = C M, q -> {label} pixel [px/rad]", A, fd_A, worst)
                cam = rig.cameras[0]
                fd_C = np.empty((len(X), 2, 3))
                for k in range(3):
                    e = np.zeros(3)
                    e[k] = H
                    fd_C[:, :, k] = (cam.project(X + e) - cam.project(X - e)) / (2 * H)
                report(f"C (eq. 7), {label} [px/m]", pixel_jacobian_wrt_point(cam, X), fd_C, worst)
                res = rng.normal(size=(len(X), 2))
                ne = normal_equations(twist_to_pixel(C, X), part, J, res)
                report("H = sum J^T G J vs A^T A", ne.H, A.T @ A, worst)
            report("M = [W E] (eqs. 3-6) [m/rad]", M, fd_M, worst)
            if not fixed:
                q0 = q.copy()
                q0[:7] = [0, 0, 0, 0, 0, 0, 1]
                X0 = positions(q0)
                report(
                    "W(q) = [I | -[q]x] vs Pinocchio base columns",
                    point_jacobian(X0, part, body.part_jacobians(body.kinematics(q0)))[:, :, :6],
                    w_block(X0),
                    worst,
                )
            if fixed:
                body.set_base_placement(pin.SE3.Identity())
    print(f"{'block':<48} {'max abs mismatch':>18} {'relative':>10}")
    for name, values in worst.items():
        err = max(v[0] for v in values)
        rel = max(v[1] for v in values)
        print(f"{name:<48} {err:18.2e} {rel:10.1e}")


if __name__ == "__main__":
    main()
