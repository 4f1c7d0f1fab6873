"""The hand-over DEM holds the fixed bodies downstream, and ``[impact]`` records on them.

seawall-collapse (no stepping): the wall is handed over with its base cells failed, the house
(a fixed ``[[body]]``) becomes a fixed DEM clump of the new DEM, the impact monitor (built when
there was no DEM yet) starts recording on it, and a contact of the wall's QDEM particles with the
house becomes an impact with the house's FEM check. The links the full run takes through the
flow (tests/validation/seawall_collapse) are here without the flow.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from coupling import handover as ho
from pipelines.coupled_case import build_coupled_case
from pipelines.damage import DamageMonitor
from pipelines.handover_build import build_handover_system
from pipelines.scenario import load_scenario


@pytest.fixture(scope="module")
def handed_over():
    """(scenario, monitor, system before, system after) of a hand-over of the failed base."""
    scn = load_scenario("seawall-collapse")
    case = build_coupled_case(scn)
    system = case.system()
    monitor = DamageMonitor(scn, system)
    cells = ho.mesh_structure_cells(monitor.fem.model.smesh)
    centroid_z = cells.vertices[cells.cells].mean(axis=1)[:, 2]
    failed = cells.original[centroid_z < 0.2]  # the base layer of a 0.2 m mesh
    built = build_handover_system(scn, system, monitor.fem.model, cells, failed)
    monitor.adopt_handover(built)  # as DamageMonitor._hand_over does (its report aside)
    return scn, monitor, system, built.system, built.report


def test_fixed_house_is_a_dem_obstacle(handed_over):
    scn, monitor, before, after, report = handed_over
    assert before.dem is None  # no free body: no DEM until the hand-over
    assert monitor.impact is not None and monitor.impact.recorder is None
    dem = after.dem
    names = list(dem.body_names)
    assert {"house", "wall"} <= set(names)
    house = next(b for b in after.bodies if b.name == "house")
    assert house.motion == "fixed" and names[house.dem_body] == "house"
    ptr = dem.host("body_sphere_ptr")
    # the house's spheres sit on the solid particles of its outer layer, every one of them: the
    # particles of the lattice box less its inner ones (y is periodic, the house spans it)
    spheres = dem.host("body_sphere")[ptr[house.dem_body]:ptr[house.dem_body + 1]]
    s = before.sph.solids
    mine = (s.ids >= house.first_id) & (s.ids < house.first_id + house.count)
    pts = s.position[:, mine][:, np.argsort(s.ids[mine])]
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    on_face = (np.isclose(pts[0], lo[0]) | np.isclose(pts[0], hi[0]) | np.isclose(pts[2], lo[2])
               | np.isclose(pts[2], hi[2]))
    assert 0 < on_face.sum() < house.count
    np.testing.assert_allclose(dem.host("position")[spheres], pts[:, on_face].T, rtol=0.0,
                               atol=1e-12)
    # mass and inertia of the filled house, not of its spheres
    density = next(b for b in scn.body if b.name == "house").density_kg_m3
    m_cell = density * scn.sph.particle_spacing_m ** 3
    assert dem.host("body_mass")[house.dem_body] == pytest.approx(house.count * m_cell, rel=1e-12)
    assert report["quadruples_removed"] >= 1 and report["mass_error"] < 1e-12


def test_wall_on_house_contact_is_an_impact_with_fem_check(handed_over):
    scn, monitor, _, after, _ = handed_over
    impact = monitor.impact
    dem = after.dem
    impact.after_step(after)  # the DEM now holds the house: recording starts
    # one FEM check per structure, then only impacts above it (the loose particles' small
    # contacts are listed, not checked: the test's cost)
    impact.cfg = replace(impact.cfg, max_checks=1)
    assert impact.recorder is not None and impact.recorder.impacts == []
    wall = list(dem.body_names).index("wall")
    ids = np.flatnonzero(dem.host("body_id") == wall)
    pos0 = np.array(dem.host("position"), copy=True)
    house_x = next(b for b in scn.body if b.name == "house").lower_m[0]
    dx = scn.sph.particle_spacing_m
    # the wall's landward spheres 0.05 dx into the house's seaward ones (radius dx/2 each)
    shift = house_x - 0.45 * dx - pos0[ids, 0].max()
    pos = pos0.copy()
    pos[ids, 0] += shift
    dem.set_host("position", pos)
    dem.advance(dem.stable_dt())  # one sub-step: the DEM reduces the contact force per body
    after.time += 1e-3
    impact.after_step(after)  # in contact: an episode opens
    dem.set_host("position", pos0)
    dem.advance(dem.stable_dt())
    after.time += 1e-3
    impact.after_step(after)  # apart: it closes and the house gets its FEM check
    hits = impact.recorder.impacts
    assert hits and all(h.striker == "wall" and h.struck == "house" for h in hits)
    # one impact per piece of the broken wall that touched: the bonded wall and the loose
    # particles of its failed base layer, each named by its part (FragmentTracker.striker_parts)
    parts = [h.striker_part for h in hits]
    n_wall = int((dem.host("body_id") == wall).sum())
    main = next(h for h in hits if h.striker_part["rank"] == 1)
    assert main.striker_part["kind"] == "fragment" and sum(p["rank"] == 1 for p in parts) == 1
    assert 1 < main.striker_part["particles"] <= n_wall
    assert main.striker_part["mass_kg"] <= dem.host("mass")[ids].sum()
    loose = [h for h in hits if h.striker_part["kind"] == "loose particle"]
    assert all(h.striker_part["particles"] == 1 and h.striker_part["rank"] == 0 for h in loose)
    assert main.peak_force_magnitude_n == max(h.peak_force_magnitude_n for h in hits)
    assert main.peak_force_magnitude_n >= scn.impact.min_peak_force_n
    assert main.peak_force_n[0] > 0.0  # the house is pushed downstream (+x)
    check = main.check
    assert check is not None and check["max_utilisation"] > 0.0
    assert check["fem_file"] == "seawall_house.toml"
    summary = impact.summary()
    assert [i["striker_part"] for i in summary["impacts"]] == parts
    house = next(s for s in summary["struck_structures"] if s["body"] == "house")
    checked = [h.check["max_utilisation"] for h in hits if h.check is not None]
    assert house["checked_impacts"] == len(checked) and house["max_utilisation"] == max(checked)


def test_snapshot_fragment_labels(handed_over, tmp_path):
    """Per-solid fragment labels of particles.h5: -1 off the wall, 0 loose, k the k-th heaviest
    fragment, the same pieces as damage.json's ranking; written to the snapshot and its XDMF."""
    import h5py

    from pipelines.output import SnapshotWriter

    scn, monitor, before, after, _ = handed_over
    assert monitor.solid_fragment_labels(after, after.sph.solids.ids) is None  # not handed over
    monitor.handover = {"time_s": after.time}  # as _hand_over records it (the fixture skips it)
    fluid, solids = after.to_host()
    labels = monitor.solid_fragment_labels(after, solids.ids)
    wall = next(b for b in after.bodies if b.name == "wall")
    mine = (solids.ids >= wall.first_id) & (solids.ids < wall.first_id + wall.count)
    assert np.all(labels[~mine] == -1) and np.all(labels[mine] >= 0)
    _, mass, _, _, quads, _ = monitor.fragments.pieces(after)
    assert labels.max() == int((quads > 0).sum()) and (labels == 0).sum() == int((quads == 0).sum())
    # fragment k's particles weigh the k-th largest bonded mass
    order = np.sort(mass[quads > 0])[::-1]
    m = after.dem.host("mass")[np.flatnonzero(after.dem.host("body_id") == monitor.fragments.dem_body)]
    local = solids.ids[mine] - wall.first_id
    for k in (1, int(labels.max())):
        assert m[local[labels[mine] == k]].sum() == pytest.approx(order[k - 1], rel=1e-12)
    snaps = SnapshotWriter(tmp_path, 3)
    snaps.write(after.time, fluid, solids, True, solid_extra={"fragment": labels})
    with h5py.File(tmp_path / "particles.h5") as f:
        np.testing.assert_array_equal(f["solid_moving/000000/fragment"][:], labels)
    assert 'Attribute Name="fragment"' in (tmp_path / "particles.xdmf").read_text()


def test_qdem_mass_scale_key_reaches_the_handover_dem(handed_over):
    """``fem.qdem_mass_scale = 16``: the QDEM particles' inertia is 16 m, their weight m g.

    The same hand-over as the fixture with only the key changed: the kick mass of every QDEM
    particle is 16 times its mass (the reports keep the physical mass), the weight is unchanged
    (gravity on the scaled inertia is g / 16), and the quadruple-limited sub-step grows by a
    factor between sqrt(16) and 16: every frequency falls by sqrt(s), and the critical step
    2 / omega (sqrt(1 + zeta^2) - zeta) of a Kelvin-Voigt mode (zeta = omega tau / 2, the
    damping time tau unscaled) grows by sqrt(s) undamped and by s where the damping dominates.
    """
    import copy

    scn, monitor, before, after, _ = handed_over
    cells = ho.mesh_structure_cells(monitor.fem.model.smesh)
    centroid_z = cells.vertices[cells.cells].mean(axis=1)[:, 2]
    failed = cells.original[centroid_z < 0.2]
    scaled = replace(scn, fem=replace(scn.fem, qdem_mass_scale=16.0))
    new = build_handover_system(scaled, before, monitor.fem.model, cells, failed).system
    dem, dem1 = new.dem, after.dem
    q = dem.qdem_particles
    assert dem.qdem_mass_scale == 16.0 and dem1.qdem_mass_scale == 1.0
    np.testing.assert_array_equal(dem.host("mass"), dem1.host("mass"))
    np.testing.assert_allclose(dem._kick_mass[q], 16.0 * dem1._kick_mass[q], rtol=1e-15)
    np.testing.assert_allclose(dem._kick_mass[q] * dem._qdem_gravity[2],
                               dem1._kick_mass[q] * dem1._qdem_gravity[2], rtol=1e-15)
    dem.stable_dt(), dem1.stable_dt()
    ratio = dem.dt_limits["quadruples"] / dem1.dt_limits["quadruples"]
    assert 4.0 * (1 - 1e-12) <= ratio <= 16.0 * (1 + 1e-12)
