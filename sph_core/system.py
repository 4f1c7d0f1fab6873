"""The fluid system: particle state, parameters, and the WCSPH time step in named, timed phases.

``FluidSystem`` owns two particle families in structure-of-arrays form: fluid particles and solid
particles (walls now; moving bodies once the coupling drives their kinematics). One step:

1. sort both families by cell (counting sort; fixed solids only once);
2. every ``shepard_interval`` steps re-initialise the fluid density (Shepard filter);
3. fluid pressure from the Tait EOS; solid pressure extrapolated from the fluid (Adami 2012);
4. momentum rate (fluid-fluid and fluid-solid pairs) and the adaptive dt (CFL, viscous, force);
5. predictor v' = v + a dt, then the velocity-correction interaction with the solids;
6. continuity rate from the corrected velocities, then density and position update
   (symplectic Euler for the velocity-density pair), periodic wrap.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from sph_core import kernel_math
from sph_core.backends import cpu as backend
from sph_core.errors import InputError


@dataclass(frozen=True)
class SphParameters:
    """Physical and numerical parameters of a WCSPH run (SI units).

    Attributes:
        dim: 2 or 3 (2-D runs use x and y, gravity along -y).
        spacing: initial particle spacing dx [m].
        smoothing_ratio: h / dx [-]; support is 2h.
        rho0: reference density [kg/m^3].
        sound_speed: numerical speed of sound c0 [m/s].
        viscosity: dynamic viscosity mu [Pa s].
        gravity: (3,) gravitational acceleration [m/s^2].
        cfl: CFL number on h / (c0 + |v|max).
        viscous_dt_factor: factor on h^2 / nu.
        force_dt_factor: factor on sqrt(h / |a|max).
        shepard_interval: steps between Shepard density re-initialisations (0 = off).
        delta_sph: delta-SPH diffusion coefficient delta (0 = off; 0.1 is usual).
        artificial_viscosity: Monaghan alpha (0 = off, the default of the source method).
        domain_lower, domain_upper: (3,) bounds of the cell grid [m]; periodic axes repeat exactly.
        periodic: (3,) periodic flag per axis.
        max_dt: upper bound on the time step [s].
    """

    dim: int
    spacing: float
    smoothing_ratio: float = 1.5
    rho0: float = 1000.0
    sound_speed: float = 20.0
    viscosity: float = 1.0e-3
    gravity: tuple[float, float, float] = (0.0, -9.81, 0.0)
    cfl: float = 0.2
    viscous_dt_factor: float = 0.125
    force_dt_factor: float = 0.25
    shepard_interval: int = 20
    delta_sph: float = 0.0
    artificial_viscosity: float = 0.0
    domain_lower: tuple[float, float, float] = (0.0, 0.0, 0.0)
    domain_upper: tuple[float, float, float] = (1.0, 1.0, 0.0)
    periodic: tuple[bool, bool, bool] = (False, False, False)
    max_dt: float = 1.0

    @property
    def h(self) -> float:
        """Smoothing length [m]."""
        return self.smoothing_ratio * self.spacing

    @property
    def b_tait(self) -> float:
        """Tait stiffness B = c0^2 rho0 / 7 [Pa]."""
        return self.sound_speed**2 * self.rho0 / 7.0

    def validate(self) -> None:
        """Raise InputError on values that cannot give a meaningful run."""
        checks = [
            (self.dim in (2, 3), f"sph.dim: expected 2 or 3, got {self.dim}"),
            (self.spacing > 0, f"sph.particle_spacing_m: expected > 0, got {self.spacing}"),
            (self.smoothing_ratio > 0, "sph.smoothing_ratio: expected > 0"),
            (self.rho0 > 0, f"sph.rho0_kg_m3: expected > 0, got {self.rho0}"),
            (self.sound_speed > 0, f"sph.sound_speed: expected > 0, got {self.sound_speed}"),
            (self.viscosity >= 0, f"sph.viscosity_pa_s: expected >= 0, got {self.viscosity}"),
            (0 < self.cfl <= 1, f"sph.cfl: expected in (0, 1], got {self.cfl}"),
            (self.shepard_interval >= 0, "sph.shepard_interval: expected >= 0"),
            (self.delta_sph >= 0, "sph.delta_sph: expected >= 0"),
        ]
        for ok, msg in checks:
            if not ok:
                raise InputError(msg)
        for k in range(3 if self.dim == 3 else 2):
            if self.domain_upper[k] <= self.domain_lower[k]:
                raise InputError(f"domain: upper bound {k} must exceed lower bound")


@dataclass
class ParticleSet:
    """Structure-of-arrays state of one particle family.

    Attributes:
        position: (3, n) [m].
        velocity: (3, n) [m/s].
        density: (n,) [kg/m^3].
        mass: (n,) [kg] (fluid) or unused (solids use volume and extrapolated density).
        volume: (n,) [m^3] (solids).
        ids: (n,) int64 persistent particle ids (arrays are reordered by cell every step).
        acceleration: (3, n) [m/s^2] (fluid rates; prescribed acceleration of solids).
        pressure: (n,) [Pa].
        tag: (n,) int64 owner tag (solids: body index, -1 = fixed wall; fluid: 0).
    """

    position: np.ndarray
    velocity: np.ndarray
    density: np.ndarray
    mass: np.ndarray
    volume: np.ndarray
    ids: np.ndarray
    acceleration: np.ndarray = field(default=None)  # type: ignore[assignment]
    pressure: np.ndarray = field(default=None)  # type: ignore[assignment]
    tag: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        n = self.position.shape[1]
        if self.acceleration is None:
            self.acceleration = np.zeros((3, n))
        if self.pressure is None:
            self.pressure = np.zeros(n)
        if self.tag is None:
            self.tag = np.zeros(n, dtype=np.int64)

    @property
    def count(self) -> int:
        """Number of particles."""
        return self.position.shape[1]

    # Arrays reordered together when the family is sorted by cell.
    _ROWS = ("position", "velocity", "acceleration")
    _VALUES = ("density", "mass", "volume", "pressure")
    _INTS = ("ids", "tag")

    def permute(self, order: np.ndarray) -> None:
        """Reorder every array by ``order`` (new slot -> old index)."""
        for name in self._ROWS:
            src = getattr(self, name)
            dst = np.empty_like(src)
            backend.gather_rows(src, order, dst)
            setattr(self, name, dst)
        for name in self._VALUES:
            src = getattr(self, name)
            dst = np.empty_like(src)
            backend.gather_values(src, order, dst)
            setattr(self, name, dst)
        for name in self._INTS:
            src = getattr(self, name)
            dst = np.empty_like(src)
            backend.gather_ids(src, order, dst)
            setattr(self, name, dst)

    def copy(self) -> ParticleSet:
        """Deep copy (for checkpoints and tests)."""
        return ParticleSet(**{k: getattr(self, k).copy() for k in (*self._ROWS, *self._VALUES,
                                                                   *self._INTS)})


def empty_particles() -> ParticleSet:
    """A family with no particles."""
    return make_particles(np.zeros((3, 0)), volume=np.zeros(0), density=np.zeros(0))


def make_particles(
    position: np.ndarray,
    *,
    volume: np.ndarray,
    density: np.ndarray,
    velocity: np.ndarray | None = None,
    first_id: int = 0,
    tag: np.ndarray | None = None,
) -> ParticleSet:
    """Build a family from (3, n) positions [m], volumes [m^3] and densities [kg/m^3]."""
    position = np.ascontiguousarray(position, dtype=np.float64)
    n = position.shape[1]
    vel = np.zeros((3, n)) if velocity is None else np.ascontiguousarray(velocity, dtype=np.float64)
    density = np.ascontiguousarray(density, dtype=np.float64)
    volume = np.ascontiguousarray(volume, dtype=np.float64)
    return ParticleSet(
        position=position,
        velocity=vel,
        density=density.copy(),
        mass=density * volume,
        volume=volume.copy(),
        ids=np.arange(first_id, first_id + n, dtype=np.int64),
        tag=None if tag is None else np.ascontiguousarray(tag, dtype=np.int64),
    )


class CellGrid:
    """Uniform cell grid with cell size >= 2h over the domain; periodic axes span one period."""

    def __init__(self, params: SphParameters) -> None:
        support = 2.0 * params.h
        lo = np.array(params.domain_lower, dtype=np.float64)
        hi = np.array(params.domain_upper, dtype=np.float64)
        periodic = np.array(params.periodic, dtype=np.int64)
        n = np.ones(3, dtype=np.int64)
        inv = np.ones(3)
        length = hi - lo
        axes = 3 if params.dim == 3 else 2
        for k in range(axes):
            n[k] = max(1, int(math.floor(length[k] / support)))
            if periodic[k] and n[k] < 3:
                raise InputError(
                    f"domain: periodic axis {'xyz'[k]} spans {length[k]:.4g} m, expected at least "
                    f"3 kernel supports (3 x {support:.4g} m)"
                )
            inv[k] = n[k] / length[k]
        if params.dim == 2:
            periodic[2] = 0
            length[2] = 1.0
            lo[2] = -0.5
            inv[2] = 1.0
        self.lower = lo
        self.inv_cell = inv
        self.n = n
        self.periodic = periodic
        self.box_len = length
        self.n_cells = int(np.prod(n))

    def args(self) -> tuple:
        """Grid arguments in the order every kernel takes them."""
        return (self.lower, self.inv_cell, self.n, self.periodic, self.box_len)


class CellList:
    """Counting-sort cell list for one particle family (reorders the family in place)."""

    def __init__(self, grid: CellGrid, count: int) -> None:
        self.grid = grid
        self.cell_start = np.zeros(grid.n_cells + 1, dtype=np.int64)
        self._cell_id = np.empty(count, dtype=np.int64)
        self._order = np.empty(count, dtype=np.int64)

    def sort(self, particles: ParticleSet) -> None:
        """Sort ``particles`` by cell and refresh ``cell_start``."""
        n = particles.count
        if self._cell_id.shape[0] != n:
            self._cell_id = np.empty(n, dtype=np.int64)
            self._order = np.empty(n, dtype=np.int64)
        g = self.grid
        backend.compute_cell_ids(particles.position, g.lower, g.inv_cell, g.n, self._cell_id)
        backend.counting_sort(self._cell_id, g.n_cells, self._order, self.cell_start)
        particles.permute(self._order)


class PhaseTimer:
    """Accumulates wall time per named phase of the step."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._t0 = 0.0
        self._name = ""

    def start(self, name: str) -> None:
        """Begin timing ``name`` (ends the previous phase)."""
        now = time.perf_counter()
        if self._name:
            self.seconds[self._name] = self.seconds.get(self._name, 0.0) + now - self._t0
        self._name = name
        self._t0 = now

    def stop(self) -> None:
        """End the current phase."""
        self.start("")


class FluidSystem:
    """WCSPH fluid with solid particles (walls, later bodies) coupled by velocity correction.

    Args:
        params: run parameters.
        fluid: fluid particle family (mass = rho0 dx^dim, density possibly hydrostatic).
        solids: solid particle family (volume dx^dim, velocity v_s, acceleration a_s).
        solids_move: if False, solids are sorted once and never moved by this system.
        track_solid_forces: if True, every step stores in ``solid_force`` (3, ns) [N] the force of
            the fluid on each solid particle (pressure, viscosity and the velocity-correction
            reaction), in the current (cell-sorted) order of ``solids``; map it to bodies through
            ``solids.tag``/``solids.ids``. The SPH-DEM coupling drives solid kinematics from it.
    """

    #: interaction passes per step (solid pressure, momentum, velocity correction, continuity)
    PASSES_PER_STEP = 4

    def __init__(
        self, params: SphParameters, fluid: ParticleSet, solids: ParticleSet, solids_move: bool,
        track_solid_forces: bool = False,
    ) -> None:
        params.validate()
        if fluid.count == 0:
            raise InputError("fluid: the scenario creates no fluid particles")
        self.params = params
        self.fluid = fluid
        self.solids = solids
        self.solids_move = solids_move
        self.grid = CellGrid(params)
        self.fluid_cells = CellList(self.grid, fluid.count)
        self.solid_cells = CellList(self.grid, solids.count)
        self.norm = kernel_math.wendland_c2_norm(params.dim, params.h)
        self.gravity = np.array(params.gravity, dtype=np.float64)
        self.time = 0.0
        self.step_count = 0
        self.last_dt = 0.0
        self.timer = PhaseTimer()
        self.drho_dt = np.zeros(fluid.count)
        self.correction_share = np.ones(fluid.count)
        self._solids_sorted = False
        self.track_solid_forces = track_solid_forces
        self.solid_force = np.zeros((3, solids.count))

    def sort(self) -> None:
        """Cell-sort the fluid, and the solids when they move (or were never sorted)."""
        self.fluid_cells.sort(self.fluid)
        if self.solids_move or not self._solids_sorted:
            self.solid_cells.sort(self.solids)
            self._solids_sorted = True

    def compute_pressures(self) -> None:
        """Fluid pressure from the EOS; solid pressure extrapolated from the fluid."""
        p = self.params
        f, s = self.fluid, self.solids
        backend.compute_pressure(f.density, p.rho0, p.b_tait, f.pressure)
        backend.compute_solid_pressure(
            s.position, s.acceleration, f.position, f.density, f.pressure,
            self.fluid_cells.cell_start, *self.grid.args(), p.h, self.norm, self.gravity,
            p.rho0, p.b_tait, s.pressure, s.density,
        )

    def _ensure_buffers(self) -> None:
        if self.drho_dt.shape[0] != self.fluid.count:
            self.drho_dt = np.zeros(self.fluid.count)
            self.correction_share = np.ones(self.fluid.count)

    def compute_acceleration(self) -> None:
        """Acceleration of every fluid particle (pressure, viscosity, gravity)."""
        p = self.params
        f, s = self.fluid, self.solids
        backend.compute_acceleration(
            f.position, f.velocity, f.density, f.pressure, f.mass, self.fluid_cells.cell_start,
            s.position, s.velocity, s.density, s.pressure, s.volume, self.solid_cells.cell_start,
            *self.grid.args(), p.h, self.norm, p.viscosity, p.artificial_viscosity,
            p.sound_speed, self.gravity, f.acceleration,
        )

    def compute_density_rate(self) -> None:
        """Continuity rate of every fluid particle from the current (corrected) velocities."""
        p = self.params
        f, s = self.fluid, self.solids
        self._ensure_buffers()
        backend.compute_density_rate(
            f.position, f.velocity, f.density, f.mass, self.fluid_cells.cell_start,
            s.position, s.velocity, s.density, s.volume, self.solid_cells.cell_start,
            *self.grid.args(), p.h, self.norm, p.delta_sph * p.h * p.sound_speed, self.drho_dt,
        )

    def shepard_filter(self) -> None:
        """Shepard re-initialisation of the fluid density (needs current pressures of solids)."""
        p = self.params
        f, s = self.fluid, self.solids
        out = np.empty_like(f.density)
        backend.shepard_density(
            f.position, f.density, f.mass, self.fluid_cells.cell_start,
            s.position, s.density, s.volume, self.solid_cells.cell_start,
            *self.grid.args(), p.h, self.norm, out,
        )
        f.density = out

    def stable_dt(self) -> float:
        """Adaptive step: min of CFL, viscous and force limits (DESIGN.md section 2)."""
        p = self.params
        vmax, amax = backend.max_speed_and_accel(self.fluid.velocity, self.fluid.acceleration)
        h = p.h
        dt = p.cfl * h / (p.sound_speed + vmax)
        nu = p.viscosity / p.rho0
        if nu > 0:
            dt = min(dt, p.viscous_dt_factor * h * h / nu)
        if amax > 0:
            dt = min(dt, p.force_dt_factor * math.sqrt(h / amax))
        return min(dt, p.max_dt)

    def correct_velocities(self) -> None:
        """Velocity-correction interaction of the predicted fluid velocity with the solids."""
        p = self.params
        f, s = self.fluid, self.solids
        backend.apply_velocity_correction(
            f.position, f.velocity, s.position, s.velocity, s.volume,
            self.solid_cells.cell_start, *self.grid.args(), p.h, self.norm, p.spacing,
            self.correction_share,
        )

    def _compute_solid_forces(self) -> None:
        p = self.params
        f, s = self.fluid, self.solids
        if self.solid_force.shape[1] != s.count:
            self.solid_force = np.zeros((3, s.count))
        backend.compute_solid_forces(
            s.position, s.velocity, s.density, s.pressure, s.volume, f.position, f.velocity,
            f.density, f.pressure, f.mass, self.fluid_cells.cell_start, *self.grid.args(), p.h,
            self.norm, p.viscosity, p.artificial_viscosity, p.sound_speed, self.solid_force,
        )

    def _add_correction_forces(self, v_pred: np.ndarray, dt: float) -> None:
        p = self.params
        f, s = self.fluid, self.solids
        backend.add_solid_correction_forces(
            s.position, s.velocity, s.volume, f.position, v_pred, f.mass, self.correction_share,
            self.fluid_cells.cell_start, *self.grid.args(), p.h, self.norm, p.spacing, dt,
            self.solid_force,
        )

    def step(self, dt_max: float | None = None) -> float:
        """Advance one time step; returns the dt used [s]."""
        t = self.timer
        t.start("neighbour_search")
        self.sort()
        t.start("interactions")
        p = self.params
        if p.shepard_interval and self.step_count % p.shepard_interval == 0 and self.step_count:
            self.compute_pressures()
            self.shepard_filter()
        self.compute_pressures()
        self.compute_acceleration()
        if self.track_solid_forces:
            self._compute_solid_forces()
        t.start("integration")
        dt = self.stable_dt()
        if dt_max is not None:
            dt = min(dt, dt_max)
        f = self.fluid
        backend.kick_velocity(f.velocity, f.acceleration, dt)
        t.start("interactions")
        self._ensure_buffers()
        v_pred = f.velocity.copy() if self.track_solid_forces else None
        self.correct_velocities()
        if v_pred is not None:
            self._add_correction_forces(v_pred, dt)
        self.compute_density_rate()
        t.start("integration")
        backend.drift(f.position, f.velocity, f.density, self.drho_dt, dt, self.grid.lower,
                      self.grid.box_len, self.grid.periodic)
        t.stop()
        self.time += dt
        self.step_count += 1
        self.last_dt = dt
        return dt

    # ---- diagnostics -------------------------------------------------------------------------
    def check_health(self, density_band: tuple[float, float] = (0.5, 2.0)) -> str | None:
        """A diagnostic string if the state is unphysical (NaN, density out of band), else None."""
        f = self.fluid
        if not np.all(np.isfinite(f.position)) or not np.all(np.isfinite(f.velocity)):
            return "non-finite fluid position or velocity"
        ratio = f.density / self.params.rho0
        lo, hi = float(ratio.min()), float(ratio.max())
        if lo < density_band[0] or hi > density_band[1]:
            return f"fluid density ratio left the band {density_band}: min {lo:.3f}, max {hi:.3f}"
        return None

    def interpolate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Kernel-interpolated (pressure [Pa], fluid volume fraction [-]) at (3, m) points.

        Sorting here does not change the run: the next step's sort gives the same order.
        """
        self.sort()  # the step's cell list is stale after the drift; re-sorting is idempotent
        pts = np.ascontiguousarray(points, dtype=np.float64)
        m = pts.shape[1]
        pressure = np.zeros(m)
        fraction = np.zeros(m)
        p = self.params
        f = self.fluid
        backend.compute_pressure(f.density, p.rho0, p.b_tait, f.pressure)
        backend.interpolate_fields(
            pts, f.position, f.density, f.pressure, f.mass, self.fluid_cells.cell_start,
            *self.grid.args(), p.h, self.norm, pressure, fraction,
        )
        return pressure, fraction

    def total_momentum(self) -> np.ndarray:
        """Total fluid momentum (3,) [kg m/s]."""
        return (self.fluid.velocity * self.fluid.mass).sum(axis=1)
