"""CPU/CUDA parity of the fringe kernel ``relax_velocity_fringe`` (``coupling.backends``).

Nordstrom, Nordin & Henningson (1999), SIAM J. Sci. Comput. 20(4), 1365-1393,
doi:10.1137/S1064827596310251.
"""

from __future__ import annotations

import numpy as np
import pytest
from sph_cases import relative_difference

from coupling.backends import cpu as coupling_cpu

pytestmark = pytest.mark.cuda

TOL = 1e-12


def test_fringe_parity():
    """A band straddling the periodic seam; particles inside and outside it."""
    from numba import cuda

    from coupling.backends import cuda as coupling_cuda

    rng = np.random.default_rng(8)
    n = 300
    position = rng.uniform(0.0, 1.0, (3, n))
    velocity = rng.normal(0.0, 1.0, (3, n))
    target = np.array([0.4, -0.1, 0.0])
    args = (0, 0.8, 0.35, 0.0875, 25.0, 1.0, 1, 0.02)
    cpu_velocity = velocity.copy()
    coupling_cpu.relax_velocity_fringe(position, cpu_velocity, target, *args)
    dev_velocity = cuda.to_device(velocity)
    coupling_cuda.relax_velocity_fringe(cuda.to_device(position), dev_velocity,
                                        cuda.to_device(target), *args)
    gpu_velocity = dev_velocity.copy_to_host()
    assert np.abs(cpu_velocity - velocity).max() > 0.01
    assert relative_difference(cpu_velocity, gpu_velocity) <= TOL


def test_coupled_step_with_fringe_parity():
    """Two coupled steps of a small cylinder-drag-2d cell with its band: cpu and cuda agree."""
    from pipelines.coupled_case import build_coupled_case
    from pipelines.scenario import load_scenario

    scn = load_scenario("cylinder-drag-2d", [
        "tank.periodic=[true,true]", "tank.symmetry=[]",  # the whole cell: no mirror on cuda
        "sph.particle_spacing_m=5e-3", "tank.upper_m=[0.1,0.06]",
        "fluid.water.upper_m=[0.1,0.06]", "body.cylinder.center_m=[0.03,0.03]",
        "body.cylinder.radius_m=0.0075", "coupling.fringe_start_m=0.06",
        "coupling.fringe_length_m=0.03", "coupling.reynolds_number=20"])
    case = build_coupled_case(scn)
    cpu, gpu = case.system(backend="cpu"), case.system(backend="cuda")
    v = cpu.host("fluid", "velocity")  # the array itself on the cpu
    v[1] = 0.002  # a lateral disturbance for the band to remove
    gpu.fluid.velocity.copy_to_device(v)
    for _ in range(2):
        assert cpu.step() == pytest.approx(gpu.step(), rel=1e-12)
    order_cpu = np.argsort(cpu.host("fluid", "ids"))
    order_gpu = np.argsort(gpu.host("fluid", "ids"))
    v_cpu = cpu.host("fluid", "velocity")[:, order_cpu]
    v_gpu = gpu.host("fluid", "velocity")[:, order_gpu]
    assert relative_difference(v_cpu, v_gpu) <= 1e-10
    assert relative_difference(cpu.body_force, gpu.body_force) <= 1e-10
