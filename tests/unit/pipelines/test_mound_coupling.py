"""Stones of the mound in a run and the caisson's stability outputs (issue 19 items 3-4).

Cheap checks of the pieces: the fluid removed around stones, the stones' solid particles and
their volume, the MLIT safety factors and the heel moments against hand calculations, the
pre-run estimate against a direct integration of the pressure, the run summary's onset logic,
and the scenario errors. The coupled runs themselves are ``tests/validation/breakwater_mound``
(``slow``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipelines.caisson_stability import (
    MOTION_SLIDE_M,
    heel_moments,
    hydrostatic_estimate,
    safety_factors,
    summarize,
)
from pipelines.errors import ScenarioError
from pipelines.mound_coupling import RunStones, is_stone, stone_bodies


def _two_stones() -> RunStones:
    centers = np.array([[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]], [[1.0, 0.0, 0.0], [1.0, 0.1, 0.0]]])
    radii = np.full((2, 2), 0.08)
    return RunStones(centers, radii, np.array([0.2, 0.25]), np.array([11.0, 21.5]), 1e8, 0.25,
                     "k", {})


def test_fluid_is_removed_within_the_pad_of_every_sphere():
    """``outside`` agrees point by point with a brute-force distance test."""
    st = _two_stones()
    rng = np.random.default_rng(3)
    pts = np.vstack([rng.uniform(-0.3, 1.3, 4000), rng.uniform(-0.3, 0.4, 4000),
                     rng.uniform(-0.3, 0.3, 4000)])
    pad = 0.05
    keep = st.outside(pts, pad)
    c = st.sphere_center.reshape(-1, 3)
    d = np.linalg.norm(pts.T[:, None, :] - c[None], axis=2)
    brute = ~np.any(d < 0.08 + pad, axis=1)
    assert np.array_equal(keep, brute)
    assert 0 < (~keep).sum() < len(keep)  # the test has points on both sides


def test_stone_particles_carry_the_stone_volume():
    """One solid particle per sphere, at its centre, the stone's volume shared among them; one
    free body per stone with consecutive ids."""
    st = _two_stones()
    pos, vol = st.particles()
    assert np.array_equal(pos.T, st.sphere_center.reshape(-1, 3))
    assert vol.sum() == pytest.approx(float(np.sum(math.pi / 6.0 * st.diameter**3)), rel=1e-14)
    assert vol[0] == vol[1] and vol[2] == vol[3]
    bodies, positions, tags, volumes = [], [], [], []
    nxt = stone_bodies(st, bodies, positions, tags, volumes, 100)
    assert nxt == 104 and [b.first_id for b in bodies] == [100, 102]
    assert all(b.motion == "dem" and is_stone(b.name) for b in bodies)
    assert [list(t) for t in tags] == [[0, 0], [1, 1]]


def test_safety_factors_and_heel_moments_by_hand():
    """Two loaded particles: a horizontal 100 N at 0.5 m above the heel and an uplift of 50 N
    2 m seaward of it. M_P = 50 N m, M_U = 100 N m; with W = 1000 N, a = 1 m, mu = 0.6:
    sliding 0.6 (1000 - 50) / 100 = 5.7, overturning (1000 - 100) / 50 = 18."""
    heel = np.array([3.0, 0.0, 1.0])
    pos = np.array([[2.0, 1.0], [0.0, 0.0], [1.5, 1.0]])
    force = np.array([[100.0, 0.0], [0.0, 0.0], [0.0, 50.0]])
    m_p, m_u = heel_moments(pos, force, heel)
    assert (m_p, m_u) == pytest.approx((50.0, 100.0), rel=1e-14)
    slide, over = safety_factors(1000.0, 1.0, 0.6, 100.0, 50.0, m_p, m_u)
    assert (slide, over) == pytest.approx((5.7, 18.0), rel=1e-14)
    # no horizontal load (or one pushing seaward): no factor
    assert all(math.isnan(x) for x in safety_factors(1000.0, 1.0, 0.6, -5.0, 0.0, -1.0, 0.0))


@pytest.mark.parametrize("height", [1.5, 2.5, 4.0])
def test_estimate_integrates_the_hydrostatic_pressure(height):
    """P and M_P of the estimate equal a fine trapezoidal integral of rho g (eta - z)+ over the
    face (partly and fully submerged), the uplift the MLIT triangle."""
    zc, zt, length, width = 0.7, 1.5, 2.0, 1.6
    r = hydrostatic_estimate(height, zc, zt, length, width, 2000.0, 0.6, uplift=True)
    z = np.linspace(zc, zt, 200_001)
    p = 1000.0 * 9.81 * np.clip(r["eta_m"] - z, 0.0, None)
    assert r["P_n"] == pytest.approx(width * np.trapezoid(p, z), rel=1e-8)
    assert r["MP_nm"] == pytest.approx(width * np.trapezoid(p * (z - zc), z), rel=1e-8)
    assert r["U_n"] == pytest.approx(0.5 * 1000 * 9.81 * (r["eta_m"] - zc) * length * width)
    assert r["W_n"] == pytest.approx(2000.0 * 9.81 * length * width * (zt - zc))


def test_summary_finds_the_onset_and_the_factors_before_it():
    """A caisson at rest, loaded from t = 0.9 s, sliding from t = 1.0 s: motion starts at the
    first row past 1 mm; the factors there and their minimum in the 0.1 s before it."""
    t = np.round(np.arange(0.0, 2.0, 0.01), 10)
    slide = np.where(t > 1.0, 0.01 * (t - 1.0) + 1.5 * MOTION_SLIDE_M, 0.0)
    sf = np.where(t >= 0.9, 2.0 - 1.5 * (t - 0.9) / 0.1, np.nan)
    rows = {"time_s": t, "caisson_slide_m": slide, "caisson_tilt_deg": np.zeros_like(t),
            "caisson_settle_m": np.zeros_like(t), "caisson_P_n": np.ones_like(t),
            "caisson_U_n": np.zeros_like(t), "sf_sliding": sf, "sf_overturning": sf}
    out = summarize(rows)
    i = int(np.flatnonzero(t > 1.0)[0])
    assert out["motion_start_s"] == pytest.approx(t[i])
    assert out["sf_sliding_at_motion_start"] == pytest.approx(sf[i])
    assert out["sf_sliding_min_before_motion"] == pytest.approx(sf[i])  # decreasing: the last
    assert out["sf_sliding_min"] == pytest.approx(np.nanmin(sf))
    rest = summarize({**rows, "caisson_slide_m": np.zeros_like(t)})
    assert rest["motion_start_s"] is None


def test_structure_motion_is_checked():
    """``structure.motion`` is fixed or free; the stones need a free caisson (seated on them)."""
    from pipelines.mound_coupling import stones_for_case
    from pipelines.scenario import load_scenario

    with pytest.raises(ScenarioError, match="key 'structure.motion': expected one of fixed, free"):
        load_scenario("breakwater-mound-safe", ['structure.motion="sliding"'])
    scn = load_scenario("breakwater-mound-safe", ['structure.motion="fixed"'])
    with pytest.raises(ScenarioError, match="structure.motion: a caisson on the"):
        stones_for_case(scn, [], 0.2, scn.coupling)
    free = load_scenario("breakwater-mound-safe")
    body = next(b for b in free.body if b.name == "caisson")
    assert body.motion == "free" and body.density_kg_m3 == 2000.0
    assert not any(o.name == "mound" for o in free.obstacle)  # the stones replace the block


def test_heel_of_a_tilted_box():
    """The heel of a 10 x 8 x 4 lattice box turned 2.4 deg about y is the turned corner point."""
    from pipelines.caisson_stability import heel_point

    dx = 0.2
    g = np.stack(np.meshgrid((np.arange(10) + 0.5) * dx, (np.arange(8) + 0.5) * dx,
                             (np.arange(4) + 0.5) * dx, indexing="ij")).reshape(3, -1)
    a = math.radians(2.4)
    rot = np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                    [-math.sin(a), 0.0, math.cos(a)]])
    center = np.array([1.0, 0.8, 0.4])
    pts = rot @ (g - center[:, None]) + np.array([8.0, 0.8, 1.1])[:, None]
    heel, face = heel_point(pts, dx)
    expect = rot @ (np.array([2.0, 0.8, 0.0]) - center) + np.array([8.0, 0.8, 1.1])
    assert np.allclose(heel, expect, atol=1e-12)
    assert face == pytest.approx((rot @ np.array([1.0, 0.0, 0.0]))[0] + 8.0, abs=1e-12)


def test_pore_water_stays_in_the_zone_stones_outside_still_remove_it():
    """With a pore zone (``pore_flow = 'unresolved'``) fluid is kept around the stones whose
    centre is in the zone (it fills their pores) and removed around the others as before."""
    from sph_core.porous import PorousZone, PorousZones

    st = _two_stones()
    st.pores = PorousZones([PorousZone((-0.5, -1.0, -1.0), (0.5, 1.0, 1.0), 1.0, 1.0)], 3)
    pts = np.array([[0.05, 1.0, 0.3], [0.0, 0.05, 0.0], [0.0, 0.0, 0.0]])  # (3, 3): near each
    assert list(st.outside(pts, 0.05)) == [True, False, True]


def test_drag_pair_exchanges_momentum_exactly():
    """The drag between the pore water and the stones inside (``apply_drag_with_stones``): fluid
    momentum change + stone impulse = 0 to 1e-12 of the exchanged momentum; water moving with
    the stones feels none (Galilean invariance); water with no stone in reach feels none."""
    from sph_core.kernel_math import wendland_c2_norm
    from sph_core.porous import PorousZone, PorousZones, apply_drag_with_stones, bin_stones

    rng = np.random.default_rng(7)
    n, m, h, dt, width = 600, 40, 0.15, 2.0e-3, 1.0
    zones = PorousZones([PorousZone((0.0, -1e30, 0.0), (2.0, 1e30, 1.0), 0.0, 0.0, profile=(
        (0.0, 0.0), (0.8, 0.8), (1.2, 0.8), (2.0, 0.0)))], 3)
    stones = np.column_stack([rng.uniform(0.2, 1.4, m), rng.uniform(0.0, width, m),
                              rng.uniform(0.0, 0.5, m)])
    volume = rng.uniform(0.002, 0.004, m)

    def run(f_vel, s_vel, f_pos):
        force = np.zeros((m, 3))
        start, order, lo, size, nb = bin_stones(stones, 2 * h, (0.0, 2.0), (0.0, width), True)
        impulse = apply_drag_with_stones(
            f_pos, f_vel, np.full(n, 3.0), np.zeros(n, dtype=np.int64), zones.box,
            zones.profile, zones.vertices, 2, stones, s_vel, volume, start, order, lo, size, nb,
            width, h, wendland_c2_norm(3, h), 0.2, 1e-6, 1000.0, 1.1, 0.25, 0.95, dt, force)
        return impulse, force

    pos = np.vstack([rng.uniform(0.0, 2.0, n), rng.uniform(0.0, width, n), rng.uniform(0, 1, n)])
    vel = rng.normal(0.0, 1.0, (3, n))
    s_vel = rng.normal(0.0, 0.1, (m, 3))
    v0 = vel.copy()
    impulse, force = run(vel, s_vel, pos)
    dp = ((vel - v0) * 3.0).sum(axis=1)
    scale = float(np.abs(impulse).max())
    assert scale > 1.0 and np.count_nonzero(np.any(force != 0, axis=1)) > m // 2
    np.testing.assert_allclose(dp, impulse, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(dp + force.sum(axis=0) * dt, 0.0, rtol=0, atol=1e-12 * scale)
    u = np.array([0.7, -0.2, 0.1])  # everything moving together: no drag
    vel = np.repeat(u[:, None], n, axis=1)
    impulse, force = run(vel, np.repeat(u[None], m, axis=0), pos)
    assert np.abs(vel - u[:, None]).max() < 1e-14 and np.abs(force).max() < 1e-9
    far = pos.copy()
    far[0] = 1.9  # in the zone's toe, more than 2h from every stone
    vel = v0.copy()
    inside = zones.membership(far) >= 0
    _, force = run(vel, s_vel, far)
    assert inside.any() and np.array_equal(vel, v0) and not force.any()
