"""Damage monitor of the tsunami cases: outflow sink, FEM checks of the caisson, QDEM hand-over.

The runner calls ``DamageMonitor.after_step(system)`` after every step (it may return a new
system: the hand-over replaces the caisson's solid particles by QDEM particles) and
``finish(out_dir, system)`` at the end, which does a last FEM check and writes ``damage.json``.
Probe columns (``DamageProbeSet``, prefixed by the structure's body, ``caisson`` or ``wall``):
``caisson_max_utilisation`` [-] of the last check and where (``caisson_util_x`` ... [m]),
``caisson_failed_volume_fraction`` [-], then ``fluid_count``. With a free
(DEM) body named ``caisson`` (breakwater-overturn) ``damage.json`` has its peak horizontal
displacement ``displacement_m`` [m] and peak |tilt| ``tilt_deg`` [deg] (the study columns).

With ``[tsunami] kind = "solitary"`` the wave comes from the body ``paddle`` (a Goring 1978
piston, ``pipelines.damage_config``); ``damage.json`` records its stroke, duration and the
celerity sqrt(g (h + H)).

Physics of each part:

- Sink: fluid particles with x > ``tsunami.sink_x_m`` are deleted after the step (the fluid
  arrays shrink; ``FluidSystem`` re-sizes its per-particle buffers and cell lists to the count).
- FEM check: the pressures of the caisson's wetted solid particles (Adami et al. 2012
  extrapolation, within dx of the seaward, landward and top faces), sampled after every step and
  averaged over the last ``fem.load_window_s`` (``MovingAverage``, default the caisson's first
  natural period ``caisson_first_period_s``; see "Load window" below), are interpolated onto the
  wetted facets of a gmsh caisson (``fem_stage.point_pressure.PointPressureLoad``); the FEM solves
  self-weight + that pressure with the base fixed on the mound and rollers (u_y = 0) on the two
  periodic side faces (a slice of a long breakwater) and returns the per-cell failure index
  (max of Rankine and Mohr-Coulomb with tension cut-off; utilisation = index).
- Hand-over: at the first check with failed cells the caisson becomes a QDEM body on an FCC
  lattice of the SPH spacing (``coupling.handover``: mass and momentum exact; the quadruples that
  overlap failed cells are removed, or keep ``fem.residual_strength_fraction`` of the strengths;
  ``damage.json`` ``handover`` reports the failed and removed volumes and any failed cell not
  transferred), resting on a fixed DEM clump of the mound's surface particles (one seat sphere
  under each base particle); its particles become
  the caisson's solid particles and the DEM drives them (``CoupledSystem`` body of motion "dem").
  The fixed ``[[body]]`` tables (a house behind a seawall) become fixed DEM clumps of that DEM,
  so the fragments strike them and an ``[impact]`` check records it (``pipelines.impacts``).

Load window (design note). One step's SPH pressure is not a load a structure feels: the wall
pressure carries acoustic noise of period ~ 2 h / c0 (a millisecond or less in these cases), and
a single step can read several times the flow's pressure. A structure responds to load content
below about its first natural frequency, so the FEM sees the causal moving average over the
first natural period T1: a load held for T1 or longer arrives in full, a pulse of duration
t_d < T1 at t_d / T1 of its height (a one-step spike of 10x the pressure over a 13-step window:
+0.7x). This stays a quasi-static check of an averaged load: the dynamic amplification of a
suddenly applied load (up to 2) and the impulse response of a short pulse (2 pi I / T1 for an
impulse I, against I / T1 here) are not modelled. T1 comes from a closed form of the FEM's
own support (base fixed, ``caisson_first_period_s``); a caisson rocking on its rubble mound has
a longer period, i.e. more averaging. ``fem.load_window_s`` sets the window directly.

References:
    MLIT (2011), Technical Standards and Commentaries for Port and Harbour Facilities in Japan.
    Nishiura, D., Sakaguchi, H., Aikawa, A. (2017), Materials 10(6), 615,
    doi:10.3390/ma10060615 (QDEM).
    Adami, S., Hu, X. Y., Adams, N. A. (2012), doi:10.1016/j.jcp.2012.05.005.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from pipelines.damage_config import structure_body_name
from pipelines.drift import DriftTracker
from pipelines.drift import summary_lines as drift_lines
from pipelines.errors import ScenarioError
from pipelines.impacts import ImpactMonitor
from pipelines.impacts import summary_lines as impact_lines
from pipelines.output import atomic_write_json
from pipelines.probes import MovingAverage
from sph_core.system import ParticleSet

_FIELDS = ("position", "velocity", "acceleration", "density", "mass", "volume", "pressure",
           "ids", "tag")


def needs_monitor(scn) -> bool:
    """True for scenarios with a ``[tsunami]``, ``[structure]`` or ``[impact]`` table."""
    return (scn.tsunami is not None or scn.structure is not None
            or getattr(scn, "impact", None) is not None)


def subset(ps: ParticleSet, keep: np.ndarray) -> ParticleSet:
    """The particles of ``ps`` where ``keep`` (bool (n,)) is True (host arrays)."""
    arrays = {}
    for name in _FIELDS:
        a = getattr(ps, name)
        arrays[name] = np.ascontiguousarray(a[:, keep] if a.ndim == 2 else a[keep])
    return ParticleSet(**arrays)


def caisson_first_period_s(height_m: float, length_m: float, youngs_modulus_pa: float,
                           poisson_ratio: float, density_kg_m3: float) -> float:
    """First natural period [s] of a block fixed at its base, swaying along its length.

    The block is a cantilever of height H with a cross-section of length L along the sway (x)
    (the periodic width does not enter). Its shear-beam and Euler-Bernoulli bending fundamental
    modes combine by Dunkerley's rule 1/w1^2 = 1/w_s^2 + 1/w_b^2, i.e. T1^2 = T_s^2 + T_b^2, with

        T_s = 4 H / sqrt(kappa G / rho),  G = E / (2 (1 + nu)),  kappa = 5/6 (rectangle),
        T_b = 2 pi H^2 / (1.8751^2 L) sqrt(12 rho / E)   (I / A = L^2 / 12).

    Dunkerley's rule gives the fundamental frequency from below (the period from above) of a beam
    that both shears and bends (Timoshenko). The breakwater-fracture caisson (H = 0.8 m, L = 2 m,
    E = 1 GPa, nu = 0.2, rho = 2300 kg/m^3): T_s = 8.2 ms, T_b = 3.0 ms, T1 = 8.8 ms.

    Args:
        height_m: H [m]. length_m: L [m]. youngs_modulus_pa: E [Pa]. poisson_ratio: nu [-].
        density_kg_m3: rho [kg/m^3].

    References:
        Blevins, R. D. (1979), Formulas for Natural Frequency and Mode Shape, Van Nostrand
        Reinhold (cantilever and shear-beam modes).
        Dunkerley, S. (1894), On the whirling and vibration of shafts, Phil. Trans. R. Soc. A
        185, 279-360, doi:10.1098/rsta.1894.0006.
    """
    shear_speed = math.sqrt(5.0 / 6.0 * youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio))
                            / density_kg_m3)
    t_shear = 4.0 * height_m / shear_speed
    t_bend = (2.0 * math.pi * height_m**2 / (1.875104**2 * length_m)
              * math.sqrt(12.0 * density_kg_m3 / youngs_modulus_pa))
    return math.hypot(t_shear, t_bend)


def fragment_labels(tetrahedra: np.ndarray, alive: np.ndarray, n: int) -> np.ndarray:
    """(n,) lowest particle index of each particle's connected component of intact quadruples.

    Args:
        tetrahedra: (m, 4) particle indices of the quadruples.
        alive: (m,) 1 = intact.
        n: number of particles.
    """
    label = np.arange(n)
    tets = tetrahedra[alive == 1]
    while tets.size:
        new = label.copy()
        np.minimum.at(new, tets.ravel(), np.repeat(label[tets].min(axis=1), 4))
        new = new[new]
        if np.array_equal(new, label):
            break
        label = new
    return label


def fragment_order(mass: np.ndarray, quadruples: np.ndarray) -> np.ndarray:
    """Indices of the bonded pieces (``quadruples`` > 0), heaviest first (ties by index).

    Args:
        mass: (k,) mass of each piece [kg]; quadruples: (k,) intact quadruples in it.
    """
    bonded = np.flatnonzero(quadruples > 0)
    return bonded[np.argsort(-mass[bonded], kind="stable")]


class DamageMonitor:
    """Sink, FEM checks and hand-over of one run (see the module docstring)."""

    def __init__(self, scn, system) -> None:
        """Set up from the scenario and the run's (coupled) system."""
        self.scn = scn
        self.dx = scn.sph.particle_spacing_m
        ts = scn.tsunami
        self.sink_x = None
        if ts is not None:
            self.sink_x = ts.sink_x_m or scn.tank.upper_m[0] - 1.0
        self.removed = 0
        self.fem = None
        self.checks: list[dict[str, Any]] = []
        self.last = {"max_utilisation": math.nan, "at_m": [math.nan] * 3,
                     "failed_volume_fraction": 0.0}
        self.handover: dict[str, Any] | None = None
        self.failed_volume_m3 = 0.0
        self.failed_volume_fraction = 0.0
        self._peak_speed = None
        self._dem_body = -1
        # a free caisson (breakwater-overturn): its displacement and tilt for damage.json
        bodies = getattr(system, "bodies", [])
        self.k_free = next((k for k, b in enumerate(bodies)
                            if b.name == "caisson" and b.motion == "dem"), None)
        self.motion = None
        # free hollow boxes (house-drift): lift-off, drift and impacts (pipelines.drift)
        self.drift = DriftTracker.for_system(scn, system)
        # struck structures: impacts and their FEM checks (pipelines.impacts)
        self.impact = ImpactMonitor.for_scenario(scn, system)
        if self.impact is not None:
            self.impact.parts = self._striker_parts
        if self.k_free is not None:
            self.x0 = system.body_centers()[self.k_free].copy()
            self.motion = {"displacement_m": 0.0, "tilt_deg": 0.0}
        st = scn.structure
        if st is not None:
            self.structure_name = structure_body_name(st.kind)
            # the last body (Scenario.validate -> validate_damage checks it before the build)
            self.k_caisson = len(system.bodies) - 1
            assert system.bodies[self.k_caisson].name == self.structure_name
            self.fem = _CaissonFem(scn)
            self.load_window_s = scn.fem.load_window_s or caisson_first_period_s(
                st.upper_m[2] - st.lower_m[2], st.upper_m[0] - st.lower_m[0],
                st.youngs_modulus_pa, st.poisson_ratio, st.density_kg_m3)
            self.load_average = MovingAverage(self.load_window_s)
            self._load_ids = np.zeros(0, dtype=np.int64)  # solid ids of the averaged pressures

    # ---- every step ----------------------------------------------------------------------------
    def after_step(self, system):
        """Sink, then (every N steps) the FEM check and a possible hand-over; returns the system."""
        if self.sink_x is not None and self._past_sink(system):
            keep = system.host("fluid", "position")[0] <= self.sink_x
            if not keep.all():
                self.removed += int(keep.size - keep.sum())
                k = system.kernels  # on a device: through host copies, rarely (fluid leaves)
                system.fluid = subset(system.fluid.on_host(k), keep).converted(k, system.dtype)
        if self.motion is not None:
            self._track(system)
        if self.drift is not None:
            self.drift.after_step(system)
        if self.impact is not None:
            self.impact.after_step(system)
        if self.fem is not None:
            fcfg = self.scn.fem
            if self.handover is None:  # sample the load every step, check every N steps
                if system.step_count % fcfg.check_interval_steps == 0:
                    system = self._check(system)
                else:
                    self._sample_load(system)
            if self.handover is not None and system.step_count % fcfg.fragment_interval_steps == 0:
                self._sample_fragments(system)
        return system

    def _past_sink(self, system) -> bool:
        """Whether a fluid particle is past ``sink_x`` (or not finite): a count on the system's
        backend, so a GPU returns one integer a step, not the fluid positions."""
        from coupling.system import load_backend

        position = system.fluid.position
        if position.dtype != np.float64:  # a float32 fluid: the host test (one kernel signature)
            return not bool(np.all(system.host("fluid", "position")[0] <= self.sink_x))
        return load_backend(system.backend).count_beyond(position, 0, float(self.sink_x)) > 0

    def _track(self, system) -> dict[str, Any]:
        """Peak horizontal displacement [m] and peak |tilt| [deg] of the free caisson so far."""
        from pipelines.coupled_case import tilt_deg

        k = self.k_free
        dim = self.scn.dimension
        d = system.body_centers()[k] - self.x0
        tilt = tilt_deg(system.body_rotations()[k], dim)
        horiz = float(np.linalg.norm(d[:dim - 1]))
        m = self.motion
        m["displacement_m"] = max(m["displacement_m"], horiz)
        m["tilt_deg"] = max(m["tilt_deg"], abs(tilt))
        m["final_displacement_m"] = d.tolist()
        m["final_tilt_deg"] = tilt
        return m

    def _wetted(self, system) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ids (n,), positions (n, 3) [m] and pressures (n,) [Pa] of the wetted caisson particles.

        In id order, so that the rows of successive samples are the same particles.
        """
        # the structure's own particles in id order (on a GPU only they come back every step)
        b = system.bodies[self.k_caisson]
        ids = np.arange(b.first_id, b.first_id + b.count, dtype=np.int64)
        x = system.body_particle_values(self.k_caisson, "position")
        pressure = system.body_particle_values(self.k_caisson, "pressure")
        lo, hi = self.scn.structure.lower_m, self.scn.structure.upper_m
        near = np.minimum(np.minimum(x[0] - lo[0], hi[0] - x[0]), hi[2] - x[2]) < self.dx
        return ids[near], np.ascontiguousarray(x[:, near].T), pressure[near]

    def _sample_load(self, system) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Add this step's wetted pressures to the load average: (points, raw, averaged load).

        Sampled again at the same time (the closing check), the sample is replaced, not added.
        """
        ids, pts, raw = self._wetted(system)
        if not np.array_equal(ids, self._load_ids):  # other particles: the history is not theirs
            self.load_average.clear()
            self._load_ids = ids
        return pts, raw, self.load_average.push(system.time, raw)

    def _check(self, system):
        pts, raw, prs = self._sample_load(system)
        res, sol = self.fem.check(pts, prs)
        res["time_s"] = system.time
        res["step"] = system.step_count
        res["peak_raw_pressure_pa"] = float(raw.max()) if raw.size else 0.0
        self.checks.append({k: res[k] for k in ("time_s", "step", "max_utilisation", "at_m",
                                                 "failed_volume_fraction", "failed_cells",
                                                 "peak_pressure_pa", "peak_raw_pressure_pa",
                                                 "solve_s")})
        self.last = res
        self.failed_volume_m3 = max(self.failed_volume_m3, res["failed_volume_m3"])
        self.failed_volume_fraction = max(self.failed_volume_fraction,
                                          res["failed_volume_fraction"])
        if (self.scn.structure.fracture and self.handover is None
                and res["failed_cells"] >= self.scn.fem.min_failed_cells):
            system = self._hand_over(system, sol, res)
        return system

    # ---- hand-over -----------------------------------------------------------------------------
    def _hand_over(self, system, sol, res):
        from coupling import handover as ho

        t0 = time.perf_counter()
        new_system, report = self._qdem_system(system, ho.structure_cells(sol),
                                               ho.failed_cells(res["raw"]))
        self.handover = {"time_s": system.time, "step": system.step_count,
                         "wall_s": time.perf_counter() - t0,
                         # the fluid's phase timers when the hand-over began, so that the time
                         # split after it can be told apart (bench/pipeline.py)
                         "phase_seconds_before": dict(system.sph.timer.seconds), **report}
        return new_system

    def _qdem_system(self, system, cells, failed: np.ndarray):
        """The coupled system after the hand-over of the FEM ``cells`` with ``failed`` cells.

        Deterministic in (the system's bodies and walls, cells, failed): a restart rebuilds the
        same system from the checkpointed failed-cell list and then loads the saved state.
        """
        from coupling import BodySpec, CoupledSystem
        from coupling import handover as ho
        from dem_stage import ContactModel, DemSystem
        from sph_core.system import FluidSystem, make_particles

        scn = self.scn
        dx = self.dx
        st = scn.structure
        # FEM frame -> flume frame. The lattice is inset by d/2: its outer particles take the
        # places of the caisson's solid particles, so the fluid meets the same wall (see
        # ``build_handover``), and the base layer rests on seats at the mound's top layer.
        cells = ho.StructureCells(cells.vertices + np.array(self.fem.offset), cells.cells,
                                  cells.original)
        material = replace(ho.HandoverMaterial.from_fem(self.fem.material),
                           fracture_energy=st.fracture_energy_j_m2)
        h = ho.build_handover(cells, failed, dx, material,
                              inset=0.5 * dx,
                              residual_strength_fraction=scn.fem.residual_strength_fraction)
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
        mound = self._mound_surface()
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
        obstacles = self._fixed_obstacles(dem, system, s)
        body = ho.add_handover_body(dem, h, damping_time=scn.fem.qdem_damping_time_s,
                                    name=self.structure_name)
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
        b = system.bodies[self.k_caisson]
        keep = s.ids < b.first_id
        old = subset(s, keep)
        v_lat = h.mass / h.density
        pos = dem.host("position")[spheres].T
        new = make_particles(pos, volume=np.full(n_new, v_lat / n_new),
                             density=np.full(n_new, scn.sph.rho0_kg_m3),
                             velocity=dem.host("velocity")[spheres].T, first_id=b.first_id,
                             tag=np.full(n_new, self.k_caisson))
        solids = ParticleSet(**{
            n: np.ascontiguousarray(np.concatenate([getattr(old, n), getattr(new, n)], axis=-1))
            for n in _FIELDS})
        fs = FluidSystem(fs_old.params, fs_old.fluid.on_host(fs_old.kernels), solids,
                         solids_move=True, track_solid_forces=True, backend=fs_old.backend,
                         precision=fs_old.precision)
        fs.time, fs.step_count, fs.timer = fs_old.time, fs_old.step_count, fs_old.timer
        spec = BodySpec(self.structure_name, b.first_id, n_new, motion="dem",
                        center=tuple(float(c) for c in h.center_of_mass), dem_body=body,
                        dem_first_sphere=int(spheres[0]))
        bodies = [replace(o, dem_body=obstacles[k]) if k in obstacles else o
                  for k, o in enumerate(system.bodies[:self.k_caisson])]
        bodies.append(spec)
        new_system = CoupledSystem(fs, bodies, dem)
        self._dem_body = body
        self._dem = dem
        self._peak_speed = np.zeros(n_new)
        # where each particle of the new body starts: fragment displacements are measured from
        # here (a restart rebuilds the same body, so this is not checkpointed)
        self._start_position = np.array(pos.T, copy=True)
        self._failed_cells = np.asarray(failed, dtype=np.int64).copy()
        return new_system, report

    def _fixed_obstacles(self, dem, system, solids: ParticleSet) -> dict[int, int]:
        """Fixed DEM clumps of the fixed bodies before the structure: {body index: DEM body}.

        The fragments of the structure strike what stands downstream of it (a house, a building:
        ``[[body]]`` tables of motion "fixed"): each becomes a fixed clump of one sphere of radius
        dx/2 per solid particle (``coupling.rigid_clump_from_particles``, contact elasticity
        ``coupling.youngs_modulus_pa``, as the fixed bodies of a DEM built at the start), so that
        an ``[impact]`` check of it sees the fragments' contact forces. Prescribed bodies (a
        paddle) and the tank walls stay out of the DEM (the tank's planes stand for the walls).
        """
        from coupling import rigid_clump_from_particles
        from pipelines.bodies import CouplingConfig

        cfg = self.scn.coupling or CouplingConfig()
        configs = {c.name: c for c in self.scn.body}
        out = {}
        for k, b in enumerate(system.bodies[:self.k_caisson]):
            if b.motion != "fixed" or b.name not in configs:
                continue
            mine = (solids.ids >= b.first_id) & (solids.ids < b.first_id + b.count)
            order = np.argsort(solids.ids[mine], kind="stable")
            pts = solids.position[:, mine][:, order]
            out[k] = rigid_clump_from_particles(
                dem, pts, self.dx, 3, configs[b.name].density_kg_m3, motion="fixed", name=b.name,
                youngs_modulus=cfg.youngs_modulus_pa)
        return out

    def _mound_surface(self) -> np.ndarray:
        """(k, 3) centres of the mound's solid particles within dx of its top and x faces [m]."""
        ob = next((o for o in self.scn.obstacle if o.name == "mound"), None)
        if ob is None:
            return np.zeros((0, 3))
        from pipelines.case import _obstacle_points

        p = _obstacle_points(ob, self.dx, 3)
        near = np.minimum(np.minimum(p[0] - ob.lower_m[0], ob.upper_m[0] - p[0]),
                          ob.upper_m[2] - p[2]) < self.dx
        return p[:, near].T.copy()

    def _fragments(self, system) -> tuple[np.ndarray, ...]:
        """Fragment of each particle (n,); per fragment mass, centre (k, 3), velocity (k, 3), quads
        and the centre of the same particles at the hand-over (k, 3) [m].

        Label propagation as in ``DemSystem.fragments``, vectorised over fragments (bincount).
        """
        dem = system.dem
        ids = np.flatnonzero(dem.host("body_id") == self._dem_body)
        elems = dem.host("element_body") == self._dem_body
        first = ids[0]
        tets = dem.host("tetrahedra")[elems] - first
        alive = dem.host("element_alive")[elems]
        label = fragment_labels(tets, alive, ids.size)
        _, inv = np.unique(label, return_inverse=True)
        m = dem.host("mass")[ids]
        position, velocity = dem.host("position")[ids], dem.host("velocity")[ids]
        mass = np.bincount(inv, weights=m)
        com = np.stack([np.bincount(inv, weights=m * position[:, a]) for a in range(3)], 1)
        mom = np.stack([np.bincount(inv, weights=m * velocity[:, a]) for a in range(3)], 1)
        quads = np.bincount(inv[tets[alive == 1][:, 0]], minlength=mass.size)
        start = np.stack([np.bincount(inv, weights=m * self._start_position[:, a])
                          for a in range(3)], 1)
        return inv, mass, com / mass[:, None], mom / mass[:, None], quads, start / mass[:, None]

    def solid_fragment_labels(self, system, solid_ids: np.ndarray) -> np.ndarray | None:
        """Fragment label of each solid particle for the snapshots (None before a hand-over).

        Args:
            system: the coupled system after the hand-over.
            solid_ids: (ns,) ids of the solid particles in snapshot order.

        Returns:
            (ns,) int64: -1 not part of the broken structure, 0 a loose particle (no intact
            quadruple), k >= 1 the k-th heaviest fragment now (the ranking of ``damage.json``).
        """
        if self.handover is None:
            return None
        inv, mass, _, _, quads, _ = self._fragments(system)
        order = fragment_order(mass, quads)
        rank = np.zeros(mass.size, np.int64)
        rank[order] = np.arange(1, order.size + 1)
        b = system.bodies[self.k_caisson]
        local = np.asarray(solid_ids, np.int64) - b.first_id
        mine = (local >= 0) & (local < b.count)
        out = np.full(local.size, -1, np.int64)
        out[mine] = rank[inv[local[mine]]]
        return out

    def _striker_parts(self, dem):
        """Impact parts of the broken structure: (per-sphere label (n_spheres,), descriptions).

        The label of a particle is the lowest particle index of its fragment (stable while the
        fragment holds that particle) or -1 off the structure; each (DEM body, label) is
        described by ``kind`` ("fragment" or "loose particle"), ``rank`` (1 = the heaviest
        fragment now, as in ``damage.json``; 0 loose), ``mass_kg`` and ``particles``.
        """
        n = dem.n_spheres
        labels = np.full(n, -1, np.int64)
        if self._dem_body < 0 or dem is not getattr(self, "_dem", None):
            return labels, {}
        key = (id(dem), len(dem.fracture_events))  # pieces change only when quadruples fail
        cached = getattr(self, "_parts_cache", None)
        if cached is not None and cached[0] == key:
            return cached[1], cached[2]
        ids = np.flatnonzero(dem.host("body_id") == self._dem_body)
        elems = dem.host("element_body") == self._dem_body
        tets = dem.host("tetrahedra")[elems] - ids[0]
        alive = dem.host("element_alive")[elems]
        root = fragment_labels(tets, alive, ids.size)
        labels[ids] = root
        roots, inv = np.unique(root, return_inverse=True)
        mass = np.bincount(inv, weights=dem.host("mass")[ids])
        count = np.bincount(inv)
        quads = np.bincount(inv[tets[alive == 1][:, 0]], minlength=roots.size)
        rank = np.zeros(roots.size, np.int64)
        order = fragment_order(mass, quads)
        rank[order] = np.arange(1, order.size + 1)
        parts = {(self._dem_body, int(r)): {
            "kind": "fragment" if quads[k] > 0 else "loose particle", "rank": int(rank[k]),
            "mass_kg": float(mass[k]), "particles": int(count[k])}
            for k, r in enumerate(roots.tolist())}
        self._parts_cache = (key, labels, parts)
        return labels, parts

    def _sample_fragments(self, system) -> None:
        inv, _, _, vel, _, _ = self._fragments(system)
        speed = np.linalg.norm(vel, axis=1)[inv]
        np.maximum(self._peak_speed, speed, out=self._peak_speed)

    # ---- checkpoints ---------------------------------------------------------------------------
    _META = ("removed", "checks", "handover", "failed_volume_m3", "failed_volume_fraction",
             "motion")

    def get_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """(arrays, JSON-able meta) of everything later steps and ``finish`` depend on.

        Meta: sink count, FEM check history, the last check's probe values, peak failed volume,
        hand-over report, free-caisson peaks. Arrays: ``x0`` (3,) start of the free caisson [m];
        the FEM load average: ``load_ids`` (n,) wetted particle ids, ``load_time`` (m,) [s] and
        ``load_value`` (m, n) [Pa], the samples still in the window;
        after a hand-over ``failed_cells`` (gmsh ids that rebuild the same QDEM body) and
        ``peak_speed`` (n,) fragment peak speed per particle [m/s]. The QDEM body's particles,
        quadruples and broken flags are the DEM state (``CoupledSystem.get_state``).
        """
        meta = {name: getattr(self, name) for name in self._META}
        meta["last"] = {k: self.last[k] for k in ("max_utilisation", "at_m",
                                                   "failed_volume_fraction")}
        meta["dem_body"] = self._dem_body
        if self.impact is not None:
            meta["impact"] = self.impact.get_state()
        arrays = {}
        if self.motion is not None:
            arrays["x0"] = np.array(self.x0, copy=True)
        if self.fem is not None:
            arrays["load_ids"] = self._load_ids.copy()
            arrays.update({f"load_{k}": a for k, a in self.load_average.get_state().items()})
        if self.handover is not None:
            arrays["failed_cells"] = self._failed_cells.copy()
            arrays["peak_speed"] = self._peak_speed.copy()
        if self.drift is not None:  # house tracks (pipelines.drift)
            arrays.update({f"drift.{k}": a for k, a in self.drift.get_state().items()})
        return arrays, meta

    def set_state(self, arrays: dict[str, np.ndarray], meta: dict[str, Any], system):
        """Restore ``get_state`` into a fresh monitor; returns the system to continue with.

        After a hand-over the post-hand-over coupled system is rebuilt from the FEM mesh and the
        failed cells (its particle, coupling and DEM state are loaded by the caller next).
        """
        for name in self._META:
            setattr(self, name, meta[name])
        self.last = dict(meta["last"])
        if "x0" in arrays:
            self.x0 = np.array(arrays["x0"], copy=True)
        if self.fem is not None and "load_ids" in arrays:
            self._load_ids = np.array(arrays["load_ids"], copy=True)
            self.load_average.set_state({"time": arrays["load_time"],
                                         "value": arrays["load_value"]})
        if self.drift is not None:
            self.drift.set_state({k[6:]: a for k, a in arrays.items() if k.startswith("drift.")})
        if self.impact is not None and "impact" in meta:
            self.impact.set_state(meta["impact"])
        if self.handover is not None:
            from coupling import handover as ho

            system, _ = self._qdem_system(system, ho.mesh_structure_cells(self.fem.smesh),
                                          arrays["failed_cells"])
            if int(meta["dem_body"]) != self._dem_body:
                raise ScenarioError("--restart: the hand-over rebuilt another QDEM body")
            self._peak_speed = np.array(arrays["peak_speed"], copy=True)
        return system

    # ---- the end -------------------------------------------------------------------------------
    def finish(self, out_dir: Path, system, status: str) -> dict[str, Any]:
        """Last FEM check (if intact), then ``damage.json``; returns its content."""
        if self.fem is not None and self.handover is None and (
                not self.checks or self.checks[-1]["step"] != system.step_count):
            system = self._check(system)
        data: dict[str, Any] = {"scenario": self.scn.name, "status": status,
                                "time_s": system.time, "fluid_removed_by_sink": self.removed}
        if self.scn.tsunami is not None:
            ts = self.scn.tsunami
            data["tsunami"] = {"kind": ts.kind, "height_m": ts.height_m,
                               "still_water_m": ts.still_water_m, "sink_x_m": self.sink_x}
            if ts.kind == "solitary":  # the Goring paddle's design values
                from coupling import coupling_math as cm

                g = self.scn.sph.gravity_m_s2
                h, height = ts.still_water_m, ts.height_m
                data["tsunami"].update({
                    "celerity_m_s": cm.solitary_wave_constants(height, h, g)[1],
                    "paddle_stroke_m": cm.goring_stroke(height, h),
                    "paddle_duration_s": cm.goring_duration(height, h, g)})
        if self.motion is not None:  # free caisson: peak displacement and |tilt| over the run
            data.update(self._track(system))
        if self.drift is not None:  # houses: lift-off, drift paths, impacts vs ASCE 7 / FEMA
            data.update(self.drift.summary(system))
        if self.impact is not None:  # struck structures: impacts and their FEM checks
            data.update(self.impact.summary())
        if self.fem is not None:
            st = self.scn.structure
            best = max(self.checks, key=lambda c: c["max_utilisation"])
            data.update({
                "structure": {"lower_m": list(st.lower_m), "upper_m": list(st.upper_m),
                              "tensile_strength_pa": st.tensile_strength_pa,
                              "compressive_strength_pa": st.compressive_strength_pa,
                              "fracture_energy_j_m2": st.fracture_energy_j_m2,
                              "volume_m3": self.fem.volume_m3, "fem_cells": self.fem.n_cells,
                              "load_window_s": self.load_window_s},
                "max_utilisation": best["max_utilisation"],
                "max_utilisation_at_m": best["at_m"],
                "max_utilisation_time_s": best["time_s"],
                "peak_pressure_pa": max(c["peak_pressure_pa"] for c in self.checks),
                "failed_volume_m3": self.failed_volume_m3,
                "failed_volume_fraction": self.failed_volume_fraction,
                "handover_done": self.handover is not None,
                # quadruples that took the FEM failure at the hand-over (0 before it)
                "quadruples_removed": int((self.handover or {}).get("quadruples_removed", 0)),
                "handover": self.handover,
                "fem_checks": self.checks,
                "fragment_count": 0,
                "fragments": [],
            })
            if self.handover is not None:
                self._sample_fragments(system)
                inv, mass, com, vel, quads, start = self._fragments(system)
                peak = np.zeros(mass.size)
                np.maximum.at(peak, inv, self._peak_speed)
                bonded = np.flatnonzero(quads > 0)
                order = fragment_order(mass, quads)
                data["fragment_count"] = int(bonded.size)
                data["loose_particles"] = int(mass.size - bonded.size)
                data["loose_mass_kg"] = float(mass[quads == 0].sum())
                loose = quads == 0
                if loose.any():  # particles of failed quadruples, as one debris cloud
                    data["loose_center_m"] = (
                        (mass[loose, None] * com[loose]).sum(axis=0) / mass[loose].sum()).tolist()
                    data["loose_peak_speed_m_s"] = float(peak[loose].max())
                moved = np.linalg.norm(com - start, axis=1)
                data["fragments"] = [
                    {"mass_kg": float(mass[i]),
                     # the FEM volume it stands for (the lattice's density is scaled to the mass)
                     "volume_m3": float(mass[i] / st.density_kg_m3),
                     "mass_fraction": float(mass[i] / mass.sum()),
                     "start_position_m": start[i].tolist(), "final_position_m": com[i].tolist(),
                     "displacement_m": float(moved[i]),
                     "final_velocity_m_s": vel[i].tolist(), "peak_speed_m_s": float(peak[i]),
                     "quadruples": int(quads[i])} for i in order]
                data["max_fragment_displacement_m"] = (float(moved[bonded].max()) if bonded.size
                                                       else 0.0)
        atomic_write_json(Path(out_dir) / "damage.json", data)
        return data


class _CaissonFem:
    """The gmsh/dolfinx caisson of the scenario's ``[structure]`` (FEM frame: base corner at 0)."""

    def __init__(self, scn) -> None:
        import dolfinx_solver  # noqa: F401  (orders MPI ahead of the dolfinx bindings)
        from mpi4py import MPI

        from fem_stage import geometry, materials, mesh

        st = scn.structure
        lo, hi = np.array(st.lower_m, float), np.array(st.upper_m, float)
        self.offset = tuple(lo)
        self.radius = scn.fem.support_radius_factor * scn.sph.particle_spacing_m
        self.material = materials.Material(
            youngs_modulus_pa=st.youngs_modulus_pa, poisson_ratio=st.poisson_ratio,
            density_kg_m3=st.density_kg_m3, compressive_strength_pa=st.compressive_strength_pa,
            tensile_strength_pa=st.tensile_strength_pa)
        size = hi - lo
        self.smesh = mesh.from_builder(
            geometry.build_caisson, MPI.COMM_SELF, length_x_m=float(size[0]),
            width_y_m=float(size[1]), height_z_m=float(size[2]), mesh_size_m=scn.fem.mesh_size_m)
        self.volume_m3 = float(np.prod(size))
        self.n_cells = int(self.smesh.structure_cells().size)

    def check(self, points: np.ndarray, pressure: np.ndarray) -> tuple[dict, Any]:
        """Failure map under the SPH pressure at (n, 3) flume points [m], (n,) [Pa]."""
        from fem_stage import results, solver
        from fem_stage.point_pressure import PointPressureLoad

        t0 = time.perf_counter()
        load = PointPressureLoad(points - np.array(self.offset), pressure, self.radius,
                                 name="sph")
        sol = solver.solve(self.smesh, loads=[load], material=self.material,
                           support=solver.Support(group="base"), rollers=[("side", 1)])
        res = results.cell_results(sol)
        i = int(np.argmax(res["index"]))
        failed = res["failed"]
        vol = float(res["volume"].sum())
        out = {
            "max_utilisation": float(res["index"][i]),
            "at_m": (res["centroid"][i] + np.array(self.offset)).tolist(),
            "failed_cells": int(failed.sum()),
            "failed_volume_m3": float(res["volume"][failed].sum()),
            "failed_volume_fraction": float(res["volume"][failed].sum()) / vol,
            "peak_pressure_pa": float(pressure.max()) if pressure.size else 0.0,  # of the load
            "solve_s": time.perf_counter() - t0,
            "raw": res,
        }
        return out, sol


class DamageProbeSet:
    """The run's probes followed by the FEM check columns and the fluid particle count."""

    COLUMNS = ("max_utilisation", "util_x", "util_y", "util_z", "failed_volume_fraction")

    def __init__(self, probes, monitor: DamageMonitor) -> None:
        """Wrap the run's probe set (FEM columns ``<structure body>_<column>``)."""
        self.inner = probes
        self.monitor = monitor
        extra = ([f"{monitor.structure_name}_{c}" for c in self.COLUMNS]
                 if monitor.fem is not None else [])
        self.names = [*probes.names, *extra, "fluid_count"]

    def sample(self, system) -> list[float]:
        """Inner probes, then the last FEM check and the fluid count."""
        values = self.inner.sample(system)
        if self.monitor.fem is not None:
            last = self.monitor.last
            values += [float(last["max_utilisation"]), *map(float, last["at_m"]),
                       float(last["failed_volume_fraction"])]
        return [*values, float(system.fluid.count)]


def summary_lines(data: dict[str, Any]) -> list[str]:
    """Human summary of ``damage.json`` for the CLI."""
    out = []
    if "max_utilisation" in data:
        at = ", ".join(f"{x:.2f}" for x in data["max_utilisation_at_m"])
        out.append(f"  FEM     : max utilisation {data['max_utilisation']:.3g} at ({at}) m, "
                   f"t = {data['max_utilisation_time_s']:.3g} s; failed volume "
                   f"{data['failed_volume_m3']:.3g} m^3 ({100 * data['failed_volume_fraction']:.1f}"
                   " %)")
        if data.get("handover_done"):
            frags = data["fragments"]
            big = frags[0] if frags else None
            out.append(f"  QDEM    : hand-over at t = {data['handover']['time_s']:.3g} s, "
                       f"{data.get('quadruples_removed', 0)} quadruples removed, "
                       f"{data['fragment_count']} fragments, {data.get('loose_particles', 0)} "
                       "loose particles" + (f"; largest {big['mass_kg']:.3g} kg, peak speed "
                                            f"{big['peak_speed_m_s']:.3g} m/s, moved "
                                            f"{big['displacement_m']:.3g} m" if big else ""))
    if "displacement_m" in data and "max_utilisation" not in data:
        out.append(f"  caisson : peak displacement {data['displacement_m']:.3g} m, peak tilt "
                   f"{data['tilt_deg']:.3g} deg")
    out += drift_lines(data)
    out += impact_lines(data)
    if data.get("fluid_removed_by_sink"):
        out.append(f"  sink    : {data['fluid_removed_by_sink']} fluid particles removed")
    return out
