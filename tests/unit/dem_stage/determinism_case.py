"""Small mixed DEM case run in a subprocess by test_determinism.py; prints a final-state hash.

Frictional Hertz contact of a pile of spheres and clumps falling onto a plane and onto a breakable
QDEM block, so that contacts, history, body reductions, quadruple forces and fracture all run.
"""

import hashlib
import sys

import numpy as np

from dem_stage import ContactModel, DemSystem, FailureCriterion, box_lattice


def main() -> None:
    rng = np.random.default_rng(7)
    system = DemSystem(ContactModel(law="hertz", restitution=0.5, friction=0.4,
        reference_speed=3.0))
    system.parallel_min_spheres = 0  # the parallel kernels even for this small case
    system.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    block = box_lattice([0.0, 0.0, 0.036], [0.4, 0.4, 0.236], 0.05 * np.sqrt(2.0))
    system.add_qdem_body(
        block, density=2000.0, youngs_modulus=5.0e6, poisson_ratio=0.25, damping_time=1e-4,
        failure=FailureCriterion("mohr_coulomb", 1.5e4, 1.5e5), name="block",
    )
    for k in range(64):
        ix, iy, iz = k % 4, (k // 4) % 4, k // 16
        c = np.array([0.06 + 0.09 * ix, 0.06 + 0.09 * iy, 0.32 + 0.09 * iz]) + 0.01 * rng.random(3)
        if k % 3 == 0:
            system.add_clump(
                [c, c + [0.02, 0.0, 0.0]], [0.02, 0.015], density=2500.0, youngs_modulus=1e7,
                velocity=(0.0, 0.0, -2.0),
            )
        else:
            system.add_sphere(c, 0.02 + 0.01 * rng.random(), density=2500.0, youngs_modulus=1e7)
    system.advance(0.15)
    state = np.concatenate(
        [system.position.ravel(), system.velocity.ravel(), system.body_quaternion.ravel(),
         system.element_alive.astype(np.float64)]
    )
    print(hashlib.sha256(state.tobytes()).hexdigest(), int(system.element_alive.sum()),
        system.steps)


if __name__ == "__main__":
    sys.exit(main())
