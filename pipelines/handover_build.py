"""Builder of the coupled system after a hand-over: the failed structure becomes a QDEM body.

At the first FEM check with failed cells (``pipelines.damage.DamageMonitor``) the structure
becomes a QDEM body on an FCC lattice of the SPH spacing (``coupling.handover``: mass and momentum
exact; the quadruples that overlap failed cells are removed, or keep
``fem.residual_strength_fraction`` of the strengths; the report lists the failed and removed
volumes and any failed cell not transferred), resting on a fixed DEM clump of the mound's surface
particles (one seat sphere under each base particle); its particles become the structure's solid
particles and the DEM drives them (``CoupledSystem`` body of motion "dem"). The fixed ``[[body]]``
tables (a house behind a seawall) become fixed DEM clumps of that DEM, so the fragments strike
them and an ``[impact]`` check records it (``pipelines.impacts``). The DEM, the fluid and the
coupled system are built on the fluid's backend and precision (cpu or cuda, ``[run] backend`` /
``precision``).

References:
    Nishiura, D., Sakaguchi, H., Aikawa, A. (2017), Materials 10(6), 615,
    doi:10.3390/ma10060615 (QDEM).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from pipelines.damage_config import structure_body_name
from pipelines.sink import PARTICLE_FIELDS, subset
from sph_core.system import ParticleSet


@dataclass(frozen=True)
class HandoverBuild:
    """What ``build_handover_system`` built.

    Attributes:
        system: the new ``CoupledSystem`` (same fluid, time and step; the structure's body now of
            motion "dem"). report: ``coupling.handover.activate_handover``'s report.
        dem_body: the QDEM body's index in ``system.dem``.
        start_position: (n, 3) the QDEM particles' positions at the hand-over [m].
        failed_cells: (k,) int64 gmsh ids of the failed cells (they rebuild the same body).
    """

    system: Any
    report: dict[str, Any]
    dem_body: int
    start_position: np.ndarray
    failed_cells: np.ndarray


def build_handover_system(scn, system, fem, cells, failed: np.ndarray) -> HandoverBuild:
    """The coupled system after the hand-over of the FEM ``cells`` with ``failed`` cells.

    Deterministic in (the system's bodies and walls, cells, failed): a restart rebuilds the
    same system from the checkpointed failed-cell list and then loads the saved state.

    Args:
        scn: the run's scenario (``[structure]``, ``[fem]``, ``[coupling]``, ``[[body]]``, tank).
        system: the coupled system before the hand-over; the structure is its last body.
        fem: the structure's ``pipelines.caisson_fem.CaissonFem`` (its offset and material).
        cells: ``coupling.handover.StructureCells`` of the FEM mesh (FEM frame).
        failed: (k,) gmsh ids of the failed cells.
    """
    from coupling import BodySpec, CoupledSystem
    from coupling import handover as ho
    from dem_stage import ContactModel, DemSystem
    from sph_core.system import FluidSystem, make_particles

    dx = scn.sph.particle_spacing_m
    st = scn.structure
    name = structure_body_name(st.kind)
    k_structure = len(system.bodies) - 1  # the last body (validate_damage)
    # FEM frame -> flume frame. The lattice is inset by d/2: its outer particles take the
    # places of the caisson's solid particles, so the fluid meets the same wall (see
    # ``build_handover``), and the base layer rests on seats at the mound's top layer.
    cells = ho.StructureCells(cells.vertices + np.array(fem.offset), cells.cells,
                              cells.original)
    material = replace(ho.HandoverMaterial.from_fem(fem.material),
                       fracture_energy=st.fracture_energy_j_m2)
    joints = None
    if st.joints is not None:  # masonry: the joints keep the material's strength, units theirs
        j = st.joints
        g_f = st.fracture_energy_j_m2 if j.unit_fracture_energy_j_m2 is None \
            else j.unit_fracture_energy_j_m2
        joints = ho.Joints(tuple(j.spacing_m), tuple(j.offset_m), j.unit_tensile_strength_pa,
                           j.unit_compressive_strength_pa, g_f)
    h = ho.build_handover(cells, failed, dx, material,
                          inset=0.5 * dx,
                          residual_strength_fraction=scn.fem.residual_strength_fraction,
                          joints=joints)
    cfg = scn.coupling
    contact = ContactModel(law="hertz", restitution=cfg.restitution if cfg else 0.5,
                           friction=cfg.friction if cfg else 0.6,
                           reference_speed=cfg.reference_speed_m_s if cfg else 2.0)
    gravity = np.zeros(3)
    gravity[2] = -scn.sph.gravity_m_s2
    dem = DemSystem(contact, gravity=gravity, backend=system.backend,
                    qdem_mass_scale=scn.fem.qdem_mass_scale)
    # The mound's surface spheres off the footprint, and one seat sphere under every base
    # particle of the lattice: point contacts between two unrelated lattices would load the
    # base unevenly and break a weak body under its own weight (FEM utilisation 0.03).
    mound = mound_surface(scn)
    lo, hi = st.lower_m, st.upper_m
    mound = mound[(mound[:, 0] < lo[0]) | (mound[:, 0] > hi[0])]
    lat = h.lattice.positions
    seats = lat[lat[:, 2] < lat[:, 2].min() + 1e-9 * dx] - np.array([0.0, 0.0, dx])
    mound = np.vstack([mound, seats])
    if mound.shape[0]:
        dem.add_clump(mound, np.full(mound.shape[0], 0.5 * dx), density=st.density_kg_m3,
                      motion="fixed", name="mound")
    fs_old = system.sph
    s = fs_old.solids.on_host(fs_old.kernels)
    obstacles = fixed_obstacles(scn, dem, system.bodies[:k_structure], s)
    body = ho.add_handover_body(dem, h, damping_time=scn.fem.qdem_damping_time_s, name=name)
    tl = np.zeros(3)
    tl[:3] = [scn.tank.lower_m[0], 0.0, scn.tank.lower_m[2]]
    dem.add_plane(tl, (0.0, 0.0, 1.0), name="floor")
    dem.add_plane(tl, (1.0, 0.0, 0.0), name="tank x min")
    th = np.array([scn.tank.upper_m[0], 0.0, 0.0])
    dem.add_plane(th, (-1.0, 0.0, 0.0), name="tank x max")
    dem.finalize()
    report = ho.activate_handover(dem, body, h)
    spheres = np.flatnonzero(dem.host("body_id") == body)
    n_new = spheres.size
    b = system.bodies[k_structure]
    keep = s.ids < b.first_id
    old = subset(s, keep)
    v_lat = h.mass / h.density
    pos = dem.host("position")[spheres].T
    new = make_particles(pos, volume=np.full(n_new, v_lat / n_new),
                         density=np.full(n_new, scn.sph.rho0_kg_m3),
                         velocity=dem.host("velocity")[spheres].T, first_id=b.first_id,
                         tag=np.full(n_new, k_structure))
    solids = ParticleSet(**{
        n: np.ascontiguousarray(np.concatenate([getattr(old, n), getattr(new, n)], axis=-1))
        for n in PARTICLE_FIELDS})
    fs = FluidSystem(fs_old.params, fs_old.fluid.on_host(fs_old.kernels), solids,
                     solids_move=True, track_solid_forces=True, backend=fs_old.backend,
                     precision=fs_old.precision)
    fs.time, fs.step_count, fs.timer = fs_old.time, fs_old.step_count, fs_old.timer
    spec = BodySpec(name, b.first_id, n_new, motion="dem",
                    center=tuple(float(c) for c in h.center_of_mass), dem_body=body,
                    dem_first_sphere=int(spheres[0]))
    bodies = [replace(o, dem_body=obstacles[k]) if k in obstacles else o
              for k, o in enumerate(system.bodies[:k_structure])]
    bodies.append(spec)
    return HandoverBuild(CoupledSystem(fs, bodies, dem), report, body,
                         np.array(pos.T, copy=True), np.asarray(failed, dtype=np.int64).copy())


def fixed_obstacles(scn, dem, bodies, solids: ParticleSet) -> dict[int, int]:
    """Fixed DEM clumps of the fixed ``bodies`` (those before the structure): {index: DEM body}.

    The fragments of the structure strike what stands downstream of it (a house, a building:
    ``[[body]]`` tables of motion "fixed"): each becomes a fixed clump of one sphere of radius
    dx/2 per solid particle of its outer layer (``coupling.bodies.exposed_particles``: the
    inner ones can never be touched; seawall-collapse's house keeps 448 of 1,800 spheres)
    (``coupling.rigid_clump_from_particles``, contact elasticity
    ``coupling.youngs_modulus_pa``, as the fixed bodies of a DEM built at the start), so that
    an ``[impact]`` check of it sees the fragments' contact forces. Prescribed bodies (a
    paddle) and the tank walls stay out of the DEM (the tank's planes stand for the walls).
    """
    from coupling.bodies import exposed_particles, rigid_clump_from_particles
    from pipelines.bodies import CouplingConfig

    cfg = scn.coupling or CouplingConfig()
    configs = {c.name: c for c in scn.body}
    out = {}
    for k, b in enumerate(bodies):
        if b.motion != "fixed" or b.name not in configs:
            continue
        mine = (solids.ids >= b.first_id) & (solids.ids < b.first_id + b.count)
        order = np.argsort(solids.ids[mine], kind="stable")
        pts = solids.position[:, mine][:, order]
        dx = scn.sph.particle_spacing_m
        periods = [hi - lo if p else 0.0 for lo, hi, p in zip(
            scn.tank.lower_m, scn.tank.upper_m, scn.tank.periodic, strict=True)]
        out[k] = rigid_clump_from_particles(
            dem, pts, dx, 3, configs[b.name].density_kg_m3, motion="fixed", name=b.name,
            youngs_modulus=cfg.youngs_modulus_pa, spheres=exposed_particles(pts, dx, 3, periods))
    return out


def mound_surface(scn) -> np.ndarray:
    """(k, 3) centres of the mound's solid particles within dx of its top and x faces [m]."""
    ob = next((o for o in scn.obstacle if o.name == "mound"), None)
    if ob is None:
        return np.zeros((0, 3))
    from pipelines.case import _obstacle_points

    dx = scn.sph.particle_spacing_m
    p = _obstacle_points(ob, dx, 3)
    near = np.minimum(np.minimum(p[0] - ob.lower_m[0], ob.upper_m[0] - p[0]),
                      ob.upper_m[2] - p[2]) < dx
    return p[:, near].T.copy()
