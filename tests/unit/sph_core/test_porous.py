"""Porous zones (sph_core.porous): Ergun coefficients, the implicit drag kernel, the geometry."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from sph_core import fluid_math
from sph_core.backends import cpu
from sph_core.porous import UNBOUNDED, PorousZone, PorousZones

RHO, MU = 1000.0, 1.0e-3
NU = MU / RHO


def ergun_gradient(q: float, porosity: float, diameter: float) -> float:
    """-dp/dx [Pa/m] of Ergun (1952) at the superficial velocity q, written out as he does."""
    n, d = porosity, diameter
    return (150.0 * MU * (1 - n) ** 2 / (n**3 * d**2) * q
            + 1.75 * RHO * (1 - n) / (n**3 * d) * q * abs(q))


@pytest.mark.parametrize(("porosity", "diameter", "q"), [(0.4, 0.005, 5e-4), (0.35, 0.05, 0.2)])
def test_coefficients_give_ergun(porosity, diameter, q):
    a, b = fluid_math.porous_drag_coefficients(porosity, diameter, NU, 150.0, 1.75)
    assert RHO * (a * q + b * q * q) == pytest.approx(ergun_gradient(q, porosity, diameter),
                                                      rel=1e-13)


def _zones(dim: int = 3) -> PorousZones:
    """A box zone (a = 40, b = 500) and a mound-shaped zone with berms (a = 2, b = 80)."""
    box = PorousZone((0.0, 0.0, 0.0), (0.5, 1.0, 0.5), 40.0, 500.0, name="box")
    # seaward toe 1.0, berm 0.1 high from 1.2 to 1.4, crest 0.4 high from 1.8 to 2.2, no harbour
    # berm (repeated vertices), toe 2.8
    mound = PorousZone((1.0, 0.0, 0.0), (2.8, 1.0, 0.4), 2.0, 80.0, profile=(
        (1.0, 0.0), (1.2, 0.1), (1.4, 0.1), (1.8, 0.4), (2.2, 0.4), (2.8, 0.0), (2.8, 0.0),
        (2.8, 0.0)), name="mound")
    return PorousZones([box, mound], dim)


def _apply(zones: PorousZones, pos, vel, dt, tag=None):
    tag = np.zeros(pos.shape[1], dtype=np.int64) if tag is None else tag
    cpu.apply_porous_drag(pos, vel, tag, zones.box, zones.profile, zones.vertices, zones.coef,
                          zones.vertical, dt)


def test_drag_on_uniform_velocity_equals_formula():
    """In a uniform flow the velocity loss per step is (a + b |v|) v at the new velocity (to
    round-off), and to O(dt) the Darcy-Forchheimer acceleration at the old one."""
    zones = _zones()
    n = 50
    rng = np.random.default_rng(1)
    pos = np.vstack([rng.uniform(0.0, 0.5, n), rng.uniform(0.0, 1.0, n), rng.uniform(0, 0.5, n)])
    v0 = np.array([0.3, -0.1, 0.2])
    vel = np.repeat(v0[:, None], n, axis=1)
    dt = 1e-5  # a dt + b dt |v| = 2e-3
    _apply(zones, pos, vel, dt)
    a, b = 40.0, 500.0
    new = vel[:, 0]
    assert np.all(vel == new[:, None])  # uniform in, uniform out
    loss = (v0 - new) / dt
    assert loss == pytest.approx((a + b * np.linalg.norm(new)) * new, rel=1e-9)
    assert loss == pytest.approx((a + b * np.linalg.norm(v0)) * v0, rel=0.005)
    assert np.dot(new, v0) / (np.linalg.norm(new) * np.linalg.norm(v0)) == pytest.approx(1.0)


def test_implicit_update_stable_and_monotone_at_huge_coefficients():
    """a dt = b dt |v| = 1e6: an explicit step would reverse the velocity a million-fold; the
    implicit one keeps its direction, shrinks it, orders speeds as before and decays to 0."""
    zones = PorousZones([PorousZone((0, 0, -UNBOUNDED), (1, 1, UNBOUNDED), 1e6, 1e6)], 2)
    speeds = np.array([1e-6, 1e-3, 0.1, 1.0, 10.0, 100.0])
    n = speeds.size
    pos = np.vstack([np.full(n, 0.5), np.full(n, 0.5), np.zeros(n)])
    direction = np.array([0.6, -0.8, 0.0])
    vel = direction[:, None] * speeds[None, :]
    explicit = vel * (1.0 - (1e6 + 1e6 * speeds))
    assert np.all(np.sign(explicit[0]) == -1)  # what an explicit step would do
    history = [np.linalg.norm(vel, axis=0)]
    for _ in range(5):
        _apply(zones, pos, vel, 1.0)
        assert np.all(np.isfinite(vel))
        assert np.all(vel[0] >= 0) and np.all(vel[1] <= 0)  # never reversed
        speed = np.linalg.norm(vel, axis=0)
        assert np.all(speed < history[-1])  # shrinks every step
        assert np.all(np.diff(speed) > 0)  # faster in, faster out
        history.append(speed)
    assert history[-1].max() < 1e-20


def test_zero_outside_the_zones():
    """Particles outside both zones (beside the box, above the mound's slopes and berm, beyond
    its toes, a mirror ghost) keep their velocity bitwise; the ones inside lose some."""
    zones = _zones()
    inside = np.array([[0.25, 0.5, 0.25], [1.1, 0.5, 0.04], [1.3, 0.5, 0.09], [2.0, 0.5, 0.39],
                       [2.5, 0.5, 0.19]]).T
    outside = np.array([[0.25, 0.5, 0.55], [0.75, 0.5, 0.1], [1.1, 0.5, 0.06], [1.3, 0.5, 0.11],
                        [1.6, 0.5, 0.26], [2.0, 0.5, 0.41], [2.5, 0.5, 0.21], [2.9, 0.5, 0.01],
                        [0.9, 0.5, 0.01], [2.0, 1.1, 0.1]]).T
    assert np.all(zones.membership(inside) >= 0)
    assert np.all(zones.membership(outside) == -1)
    pos = np.hstack([inside, outside, inside[:, :1]])
    tag = np.zeros(pos.shape[1], dtype=np.int64)
    tag[-1] = 1  # a mirror ghost: its partner's velocity is copied onto it
    vel = np.ones_like(pos)
    _apply(zones, pos, vel, 1e-3, tag)
    k = inside.shape[1]
    assert np.all(vel[:, :k] < 1.0)
    assert np.all(vel[:, k:] == 1.0)


def test_membership_follows_the_profile():
    """Points just below / above the top surface, against the surface computed by numpy."""
    zones = _zones(dim=2)
    prof = zones.profile[1, :zones.vertices[1]]
    x = np.linspace(1.0, 2.8, 97)[1:-1]
    top = np.interp(x, prof[:, 0], prof[:, 1])
    below = np.vstack([x, top - 1e-9, np.zeros_like(x)])
    above = np.vstack([x, top + 1e-9, np.zeros_like(x)])
    assert np.all(zones.membership(below) == 1)
    assert np.all(zones.membership(above) == -1)


SCRIPT = r"""
import hashlib, numpy as np
from pipelines.coupled_case import build_coupled_case
from pipelines.scenario import load_scenario
scn = load_scenario("tests/validation/ergun_seepage/column.toml",
                    ["sph.particle_spacing_m=0.01", "coupling.body_force_m_s2=[4.9, 0.0]",
                     "sph.expected_max_speed_m_s=1.4", "porous_zone.gravel.shape='profile'",
                     "porous_zone.gravel.profile_x_m=[0.1, 0.15, 0.25, 0.3]",
                     "porous_zone.gravel.profile_height_m=[0.0, 0.08, 0.08, 0.0]"])
system = build_coupled_case(scn).system()
for _ in range(60):
    system.step()
f = system.fluid
order = np.argsort(f.ids)
h = hashlib.sha256()
for arr in (f.position[:, order], f.velocity[:, order], f.density[order]):
    h.update(np.ascontiguousarray(arr).tobytes())
print(h.hexdigest(), system.time, float(np.abs(f.velocity[0]).max()))
"""


def test_one_and_two_threads_identical():
    """60 steps of a driven channel over a trapezoidal zone: SHA-256 of positions, velocities and
    densities is the same with 1 and 2 numba threads."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    out = []
    for n in (1, 2):
        env = dict(os.environ, NUMBA_NUM_THREADS=str(n))
        run = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                             env=env, check=True, timeout=600, cwd=root)
        out.append(run.stdout.strip())
    assert float(out[0].split()[-1]) > 0.0  # the flow moved
    assert out[0] == out[1]


def test_fine_sand_zone_in_a_dam_break_stays_stable():
    """A zone of fine sand (D = 0.5 mm: a dt = 0.4, b |v| dt up to ~4 at the surge, where an
    explicit drag step would reverse and amplify the velocity) in the path of a dam-break surge:
    the run stays healthy, and the water in the zone seeps at Darcy-Forchheimer speeds, below the
    terminal speed at a hydraulic gradient of 10 (0.024 m/s), while the surge runs at ~1 m/s."""
    from pipelines.case import build_case
    from pipelines.scenario import load_scenario

    zone = ("porous_zone=[{lower_m=[0.17, 0.0], upper_m=[0.5, 0.05], porosity=0.4, "
            "stone_diameter_m=0.0005}]")
    scn = load_scenario("dam-break-2d", ["sph.particle_spacing_m=0.0073", zone])
    system = build_case(scn).system()
    while system.time < 0.25:
        system.step()
    assert system.check_health() is None
    f = system.fluid
    a, b = system.porous_zones.coef[0]
    terminal = 2 * 98.1 / (a + np.sqrt(a * a + 4 * b * 98.1))
    speed = np.linalg.norm(f.velocity, axis=0)
    inside = system.porous_zones.membership(f.position) >= 0
    assert inside.sum() >= 10
    assert np.median(speed[inside]) < terminal
    assert speed[~inside].max() > 0.5
