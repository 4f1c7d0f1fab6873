"""CPU/CUDA parity of the SPH kernels and steps (float64 to 1e-12), under the simulator or a GPU."""

from __future__ import annotations

import numpy as np
import pytest
from sph_cases import both_backends, by_id, periodic_box_3d, relative_difference, walled_box_2d

pytestmark = pytest.mark.cuda

TOL = 1e-12


def _prepare(system):
    system.sort()
    system.compute_pressures()


def test_sorted_order_and_cell_starts_match():
    """The device counting sort gives the CPU's stable order and cell offsets exactly."""
    cpu, gpu = both_backends(walled_box_2d())
    cpu.sort()
    gpu.sort()
    np.testing.assert_array_equal(cpu.host("fluid", "ids"), gpu.host("fluid", "ids"))
    np.testing.assert_array_equal(cpu.host("solids", "ids"), gpu.host("solids", "ids"))
    np.testing.assert_array_equal(cpu.fluid_cells.cell_start,
                                  gpu.kernels.to_host(gpu.fluid_cells.cell_start))


def test_solid_pressure_acceleration_density_rate_2d():
    """Wall pressure, momentum rate and continuity rate agree on a walled 2-D column."""
    cpu, gpu = both_backends(walled_box_2d(moving_solids=True))
    for s in (cpu, gpu):
        _prepare(s)
        s.compute_acceleration()
        s.compute_density_rate()
    checks = {
        "solid pressure": (cpu.solids.pressure, gpu.host("solids", "pressure")),
        "solid density": (cpu.solids.density, gpu.host("solids", "density")),
        "acceleration": (cpu.fluid.acceleration, gpu.host("fluid", "acceleration")),
        "density rate": (cpu.drho_dt, gpu.kernels.to_host(gpu.drho_dt)),
    }
    for name, (a, b) in checks.items():
        assert np.abs(a).max() > 0, name
        assert relative_difference(a, b) <= TOL, (name, relative_difference(a, b))


def test_reduction_shepard_interpolation_3d_periodic():
    """Max speed/accel, Shepard density and interpolation agree in a periodic 3-D box."""
    cpu, gpu = both_backends(periodic_box_3d())
    for s in (cpu, gpu):
        _prepare(s)
        s.compute_acceleration()
    assert relative_difference(cpu.fluid.acceleration, gpu.host("fluid", "acceleration")) <= TOL
    vc, ac = cpu.kernels.max_speed_and_accel(cpu.fluid.velocity, cpu.fluid.acceleration)
    vg, ag = gpu.kernels.max_speed_and_accel(gpu.fluid.velocity, gpu.fluid.acceleration)
    assert vc == vg and abs(ac - ag) <= TOL * ac
    points = np.array([[0.011, 0.02, 0.031], [0.025, 0.025, 0.025], [0.049, 0.001, 0.04]]).T
    (pc, fc), (pg, fg) = cpu.interpolate(points), gpu.interpolate(points)
    assert relative_difference(pc, pg) <= TOL and relative_difference(fc, fg) <= TOL
    cpu.shepard_filter()
    gpu.shepard_filter()
    assert relative_difference(cpu.fluid.density, gpu.host("fluid", "density")) <= TOL


def test_full_steps_2d_with_solid_forces():
    """Three full steps (Shepard every 2) with moving solids and tracked solid forces agree."""
    cpu, gpu = both_backends(walled_box_2d(moving_solids=True), solids_move=True,
                             track_solid_forces=True)
    for _ in range(3):
        dt_c, dt_g = cpu.step(), gpu.step()
        assert abs(dt_c - dt_g) <= TOL * dt_c
    for name in ("position", "velocity", "density", "acceleration"):
        d = relative_difference(by_id(cpu, "fluid", name), by_id(gpu, "fluid", name))
        assert d <= TOL, (name, d)
    force_c = cpu.solid_force[:, np.argsort(cpu.solids.ids)]
    force_g = gpu.kernels.to_host(gpu.solid_force)[:, np.argsort(gpu.host("solids", "ids"))]
    assert np.abs(force_c).max() > 0
    assert relative_difference(force_c, force_g) <= TOL


def test_full_steps_3d_periodic():
    """Three full steps in the periodic 3-D box agree (positions wrap identically)."""
    cpu, gpu = both_backends(periodic_box_3d())
    for _ in range(3):
        cpu.step()
        gpu.step()
    for name in ("position", "velocity", "density"):
        d = relative_difference(by_id(cpu, "fluid", name), by_id(gpu, "fluid", name))
        assert d <= TOL, (name, d)


def test_float32_runs_and_stays_close():
    """A float32 GPU system keeps float32 arrays and stays within float32 round-off of float64."""
    cpu, gpu = both_backends(walled_box_2d(), precision="float64")
    from sph_core.system import FluidSystem

    params, fluid, solids = walled_box_2d()
    single = FluidSystem(params, fluid, solids, False, backend="cuda", precision="float32")
    assert single.host("fluid", "position").dtype == np.float32
    for _ in range(2):
        cpu.step()
        single.step()
    d = relative_difference(by_id(cpu, "fluid", "velocity"), by_id(single, "fluid", "velocity"))
    assert d < 1e-4, d


def test_total_momentum_reduced_on_the_device():
    """The device momentum sum (block partials) matches the CPU's and repeats bitwise."""
    cpu, gpu = both_backends(walled_box_2d())
    rng = np.random.default_rng(3)
    v = rng.normal(0.0, 1.0, cpu.fluid.velocity.shape)
    cpu.fluid.velocity[...] = v
    gpu.fluid.velocity.copy_to_device(v)
    p_cpu, p_gpu = cpu.total_momentum(), gpu.total_momentum()
    assert relative_difference(p_cpu, p_gpu) <= TOL
    assert np.array_equal(p_gpu, gpu.total_momentum())
