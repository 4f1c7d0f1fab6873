"""Rigid-body kinematics of solid particles, prescribed motion, lattice inertia, leak detection."""

import math

import numpy as np
import pytest

from coupling import coupling_math
from coupling.bodies import lattice_body_properties
from pipelines.coupled_case import build_coupled_case
from pipelines.scenario import load_scenario


def test_rigid_point_velocity_is_v_plus_omega_cross_r():
    rng = np.random.default_rng(1)
    for _ in range(5):
        v, w, r = rng.normal(size=(3, 3))
        got = coupling_math.rigid_point_velocity(*v, *w, *r)
        assert np.allclose(got, v + np.cross(w, r), rtol=0, atol=1e-14)


def test_prescribed_displacement_integrates_velocity():
    mean, amp, period = 0.2, 0.5, 0.8
    t = np.linspace(0.0, 2.0, 20001)
    v = np.array([coupling_math.prescribed_velocity(mean, amp, period, s) for s in t])
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    d = np.array([coupling_math.prescribed_displacement(mean, amp, period, s) for s in t])
    assert np.abs(integral - d).max() < 1e-7
    a = coupling_math.prescribed_acceleration(amp, period, 0.3)
    eps = 1e-6
    fd = (coupling_math.prescribed_velocity(mean, amp, period, 0.3 + eps)
          - coupling_math.prescribed_velocity(mean, amp, period, 0.3 - eps)) / (2 * eps)
    assert a == pytest.approx(fd, rel=1e-6)


def test_lattice_inertia_of_a_cube_and_a_square_is_exact():
    dx, n, rho = 0.1, 4, 800.0
    ax = (np.arange(n) + 0.5) * dx
    x, y, z = np.meshgrid(ax, ax, ax, indexing="ij")
    pts = np.vstack([x.ravel(), y.ravel(), z.ravel()])
    m, c, inertia = lattice_body_properties(pts, dx, 3, rho)
    side = n * dx
    assert m == pytest.approx(rho * side**3)
    assert np.allclose(c, 0.5 * side)
    assert np.allclose(inertia, np.eye(3) * m * side**2 / 6.0, rtol=1e-12, atol=1e-12 * m * side**2)
    x2, y2 = np.meshgrid(ax, ax, indexing="ij")
    pts2 = np.vstack([x2.ravel(), y2.ravel(), np.zeros(n * n)])
    m2, _, i2 = lattice_body_properties(pts2, dx, 2, rho)
    assert i2[2, 2] == pytest.approx(m2 * 2 * side**2 / 12.0, rel=1e-12)


def test_solid_particles_follow_a_spinning_body():
    """After a step, every particle of the free box moves with v_g + omega x r of its DEM body."""
    scn = load_scenario("floating-box-2d", ["sph.particle_spacing_m=0.02"])
    system = build_coupled_case(scn).system()
    dem = system.dem
    dem.body_omega[0] = [0.0, 0.0, 2.0]
    # refresh momenta from omega through a zero-length hand-off: advance needs consistent state,
    # so restart the body kinematics from the DEM spheres it already carries
    for _ in range(3):
        system.step()
    s = system.solids
    k = [b.name for b in system.bodies].index("box")
    mine = s.tag == k
    v_g = dem.body_velocity[0]
    w = dem.body_omega[0]
    r = s.position[:, mine].T - dem.body_position[0]
    expected = v_g + np.cross(w, r)
    assert np.allclose(s.velocity[:, mine].T, expected, rtol=0, atol=1e-12)
    assert not np.any(s.velocity[:, s.tag < 0])  # walls stay at rest


def test_leak_check_flags_fluid_inside_a_body():
    scn = load_scenario("floating-box-2d", ["sph.particle_spacing_m=0.02"])
    system = build_coupled_case(scn).system()
    assert system.leaks().sum() == 0
    assert system.check_health() is None
    k = [b.name for b in system.bodies].index("box")
    c = system.body_centers()[k]
    system.fluid.position[:, 0] = c  # push one fluid particle into the box
    assert system.leaks()[k] == 1
    assert "inside body 'box'" in system.check_health()


def test_body_columns_named_in_probes(tmp_path):
    from pipelines.runner import Runner

    scn = load_scenario("floating-box-2d", ["sph.particle_spacing_m=0.02"])
    runner = Runner(scn, tmp_path, quiet=True, snapshots=False, max_steps=5)
    runner.run()
    header = (tmp_path / "probes.csv").read_text().splitlines()[0].split(",")
    for col in ("box_fx", "box_fy", "box_tz", "box_x", "box_y"):
        assert col in header
    assert not math.isnan(runner.system.body_force[0, 1])
