"""The fluid system: particle state, parameters, and the WCSPH time step in named, timed phases.

``FluidSystem`` owns two particle families in structure-of-arrays form: fluid particles and solid
particles (walls now; moving bodies once the coupling drives their kinematics). One step:

1. sort both families by cell (counting sort; fixed solids only once);
2. every ``shepard_interval`` steps re-initialise the fluid density (Shepard filter);
3. fluid pressure from the Tait EOS; solid pressure extrapolated from the fluid (Adami 2012);
4. momentum rate (fluid-fluid and fluid-solid pairs) and the adaptive dt (CFL, viscous, force);
5. predictor v' = v + a dt, then the velocity-correction interaction with the solids;
6. continuity rate from the corrected velocities (with the density diffusion, when on), then
   density and position update (symplectic Euler for the velocity-density pair), periodic wrap;
7. with ``particle_shifting``, the shift computed from the positions of the step's cell list is
   added after the drift.

DESIGN note (density regularisation, issue 16): three tools, each a scenario key of ``[sph]``.
``shepard_interval`` (Shepard filter every N steps, Colagrossi & Landrini 2003) is the default
(20) of every built-in scenario; ``density_diffusion`` + ``delta_sph`` adds a diffusive term to
the continuity equation, "molteni" (Molteni & Colagrossi 2009) or "fourtakas" (the
hydrostatic-consistent form after Fourtakas et al. 2019: only the density difference beyond the
hydrostatic one is diffused, so a resting column stays at rest and the floor does not lift the
water). Fourtakas rather than the renormalised-gradient form of Antuono et al. (2010, 2012): it
costs one Tait inversion per pair inside the continuity pass and no extra pass, where Antuono's
needs one more neighbour pass (the renormalised density gradient and its matrix) and is
hydrostatic-consistent only to the accuracy of that gradient. ``particle_shifting`` moves the
particles by the delta-plus-SPH law (Sun et al. 2017) with the free-surface band shifted
tangentially (Lind et al. 2012). Defaults keep every scenario's physics as it was: Shepard every
20 steps, diffusion off, no shifting. ``solitary-wave-2d`` (a long wave over many depths) uses
the hydrostatic-consistent diffusion (delta 0.4) without the Shepard filter, h = 2 dx and no
Monaghan term (the diffusion alone keeps the 5 s run quiet; alpha 0.001 already costs 0.8 % of H
over 10 depths at h/dx = 20, alpha 0.01 on a floor's pairs 6 %): its crest loses 1.2 % of H over
10 depths at h/dx = 10 and 0.06 % at 20 (tests/validation/solitary_wave/README.md).
Shifting made the crest loss larger on that case, also with ``shifting_correction`` (the
shifted particle's density and velocity re-interpolated onto its new position, the first-order
ALE terms), and it lifts the water's centre of mass; so it is off everywhere.

DESIGN note (h = 1.5 dx and still water): with h = 1.5 dx (the default) the bottom rows of a
still water column 10 spacings deep develop a particle-scale velocity noise that grows from the
corners along the floor (0.07 to 7.5 mm/s in 1.6 s at dx = 0.025 m); at 2 dx it stays at
0.2 mm/s. Scenarios whose water must rest for seconds before the event (a long wave, a run-up)
set ``smoothing_ratio = 2``; the others keep 1.5, whose validations were made with it, at 56 %
of the neighbour work.

With symmetry planes (``SphParameters.mirror_planes``) both families get their mirror ghosts
before the sort and lose them after the drift (``sph_core.mirror``); between the phases the
ghosts copy their partners' fields.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from sph_core import fluid_math, kernel_math
from sph_core.kernel_math import SUPPORT_CELLS
from sph_core.backends import cpu as backend
from sph_core.errors import InputError
from sph_core.mirror import MirrorLink, MirrorPlanes

#: backend names accepted by ``FluidSystem`` (``--backend``) and working precisions.
BACKENDS = ("cpu", "cuda")
PRECISIONS = ("float32", "float64")
#: forms of the density diffusion (``SphParameters.density_diffusion``).
DENSITY_DIFFUSION = ("none", "molteni", "fourtakas")


def load_backend(name: str):
    """The kernel module of backend ``name``; ``numba.cuda`` is imported only for "cuda"."""
    if name == "cpu":
        return backend
    if name == "cuda":
        from sph_core.backends import cuda

        return cuda
    raise InputError(f"backend: expected one of {BACKENDS}, got {name!r}")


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
        delta_sph: density-diffusion coefficient delta (0 = off; 0.1 is usual).
        density_diffusion: form of the density diffusion: "molteni" (Molteni & Colagrossi 2009,
            the whole density difference), "fourtakas" (hydrostatic-consistent, after Fourtakas
            et al. 2019: the difference minus its hydrostatic part) or "none".
        particle_shifting: if True, particles are shifted every step by the delta-plus-SPH law of
            Sun et al. (2017) with the free-surface band shifted tangentially only
            (``fluid_math.shift_displacement``).
        shifting_coefficient: A of the shift coefficient A h U_max dt [-] (4 = Sun et al.).
        shifting_correction: if True (with ``particle_shifting``), a shifted particle's density
            and velocity are re-interpolated onto its new position to first order,
            f += shift . grad f (``fluid_math.shift_taylor_weight``); if False it keeps them.
        artificial_viscosity: Monaghan alpha (0 = off, the default of the source method).
        solid_artificial_viscosity: if True (the default), Monaghan's term acts on fluid-solid
            pairs too; if False only between fluid particles. A fluid particle gliding over a
            fixed floor "approaches" the floor particles ahead of it, so on those pairs the term
            is a tangential friction of kinematic viscosity about alpha h c0 / 8 (2e-4 m^2/s in
            solitary-wave-2d, 200 times water's) that no physics asks for: the wall's shear stress
            is the laminar term's with the no-slip wall velocity (Adami et al. 2012), and the
            term's purpose, damping the fluid's own acoustic noise, needs only fluid pairs.
        wall_no_slip: if True, the viscous term sees each solid particle moving at 2 v_s - v~_s,
            v~_s the fluid velocity smoothed onto it (Adami et al. 2012, eq. 22-23), so the wall
            is no-slip at its surface; if False, at v_s (the wall slips over about h).
        wall_correction: what the velocity correction with the solids adopts of v_s - v'_f:
            "full" (the source method, the default), "normal" (the normal part: a free-slip
            correction) or "approach" (the normal part of an approach only), see
            ``fluid_math.correction_pair_velocity``. "full" also takes the tangential velocity
            from fluid within one spacing of a wall, which holds a thin tongue back on a dry floor
            (tests/validation/dam_break_2d).
        domain_lower, domain_upper: (3,) bounds of the cell grid [m]; periodic axes repeat exactly.
        periodic: (3,) periodic flag per axis.
        mirror_planes: symmetry planes ((axis, side, position [m]), ...), side -1 bounding the
            particles from below, +1 from above (``sph_core.mirror``; CPU backend). The cell grid
            must reach a kernel support beyond each plane (the ghosts live there).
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
    density_diffusion: str = "molteni"
    particle_shifting: bool = False
    shifting_coefficient: float = 4.0
    shifting_correction: bool = False
    artificial_viscosity: float = 0.0
    solid_artificial_viscosity: bool = True
    wall_no_slip: bool = True
    wall_correction: str = "full"
    domain_lower: tuple[float, float, float] = (0.0, 0.0, 0.0)
    domain_upper: tuple[float, float, float] = (1.0, 1.0, 0.0)
    periodic: tuple[bool, bool, bool] = (False, False, False)
    mirror_planes: tuple[tuple[int, int, float], ...] = ()
    max_dt: float = 1.0

    @property
    def h(self) -> float:
        """Smoothing length [m]."""
        return self.smoothing_ratio * self.spacing

    @property
    def solid_alpha(self) -> float:
        """Monaghan's alpha on fluid-solid pairs (0 with ``solid_artificial_viscosity`` off)."""
        return self.artificial_viscosity if self.solid_artificial_viscosity else 0.0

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
            (self.density_diffusion in DENSITY_DIFFUSION,
             f"sph.density_diffusion: expected one of {', '.join(DENSITY_DIFFUSION)}, "
             f"got {self.density_diffusion!r}"),
            (self.shifting_coefficient > 0, "sph.shifting_coefficient: expected > 0"),
            (self.particle_shifting or not self.shifting_correction,
             "sph.shifting_correction: needs sph.particle_shifting = true"),
            (self.wall_correction in fluid_math.WALL_CORRECTION,
             f"sph.wall_correction: expected one of {', '.join(fluid_math.WALL_CORRECTION)}, "
             f"got {self.wall_correction!r}"),
        ]
        for ok, msg in checks:
            if not ok:
                raise InputError(msg)
        for k in range(3 if self.dim == 3 else 2):
            if self.domain_upper[k] <= self.domain_lower[k]:
                raise InputError(f"domain: upper bound {k} must exceed lower bound")
        support = 2.0 * self.h
        for axis, side, position in self.mirror_planes:
            if axis >= self.dim or self.periodic[axis]:
                raise InputError(f"mirror plane on axis {'xyz'[axis]}: expected a non-periodic "
                                 f"axis of the {self.dim}-D domain")
            if (position - self.domain_lower[axis] < support - 1e-12
                    or self.domain_upper[axis] - position < support - 1e-12):
                raise InputError(f"mirror plane {'xyz'[axis]} = {position:g} m: expected the "
                                 f"domain to reach a kernel support ({support:.4g} m) beyond it")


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

    def permute(self, order: np.ndarray, kernels=backend, spare_rows=None, spare_ints=None):
        """Reorder every array by ``order`` (new slot -> old index) with the backend ``kernels``.

        Without spares every array is replaced by a new one. With spares - a (3, n) array of this
        family's float type and an (n,) int64 array, both overwritten - nothing is allocated (an
        allocation per array and step churns the heap: about 30 B per particle of resident memory
        at 1e6 particles): rows and ints are gathered into the spare and swapped with it, values
        are gathered into a row of the spare and copied back. Returns the two spares (old buffers).
        """
        if spare_rows is None:
            spare_rows = kernels.empty_like(self.position)
            spare_ints = kernels.empty_like(self.ids)
        for name in self._ROWS:
            src = getattr(self, name)
            kernels.gather_rows(src, order, spare_rows)
            setattr(self, name, spare_rows)
            spare_rows = src
        scratch = spare_rows[0]
        for name in self._VALUES:
            values = getattr(self, name)
            kernels.gather_values(values, order, scratch)
            kernels.copy_into(scratch, values)
        for name in self._INTS:
            src = getattr(self, name)
            kernels.gather_ids(src, order, spare_ints)
            setattr(self, name, spare_ints)
            spare_ints = src
        return spare_rows, spare_ints

    def converted(self, kernels, dtype) -> ParticleSet:
        """This family on backend ``kernels`` with floats of ``dtype`` (itself if nothing changes)."""
        arrays = {}
        for name in (*self._ROWS, *self._VALUES):
            arrays[name] = kernels.to_device(getattr(self, name), dtype)
        for name in self._INTS:
            arrays[name] = kernels.to_device(getattr(self, name), np.int64)
        if all(arrays[k] is getattr(self, k) for k in arrays):
            return self
        return ParticleSet(**arrays)

    def on_host(self, kernels) -> ParticleSet:
        """Host (numpy) copy of a family held by backend ``kernels`` (itself on the CPU)."""
        names = (*self._ROWS, *self._VALUES, *self._INTS)
        arrays = {k: kernels.to_host(getattr(self, k)) for k in names}
        if all(arrays[k] is getattr(self, k) for k in names):
            return self
        return ParticleSet(**arrays)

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
    """Uniform grid of cells >= 2h / SUPPORT_CELLS over the domain; periodic axes span one period."""

    def __init__(self, params: SphParameters) -> None:
        support = 2.0 * params.h
        cell = support / SUPPORT_CELLS
        lo = np.array(params.domain_lower, dtype=np.float64)
        hi = np.array(params.domain_upper, dtype=np.float64)
        periodic = np.array(params.periodic, dtype=np.int64)
        n = np.ones(3, dtype=np.int64)
        inv = np.ones(3)
        length = hi - lo
        axes = 3 if params.dim == 3 else 2
        for k in range(axes):
            n[k] = max(1, int(math.floor(length[k] / cell * (1 + 1e-12))))
            if periodic[k] and n[k] < 2 * SUPPORT_CELLS + 1:
                # fewer cells would make a neighbour cell appear twice across the seam
                raise InputError(
                    f"domain: periodic axis {'xyz'[k]} spans {length[k]:.4g} m, expected at least "
                    f"{(2 * SUPPORT_CELLS + 1) * cell:.4g} m (2.5 kernel supports)"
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
    """Counting-sort cell list for one particle family (reorders the family in place).

    Args:
        grid: the cell grid.
        count: number of particles.
        kernels: backend module holding the arrays (default CPU).
        grid_args: ``grid.args()`` as backend arrays (default: the host arrays, for the CPU).
        reuse_unchanged: CPU only: keep the order when every slot is in the cell its slot had
            after the last sort, i.e. the family is still sorted (a stable sort of a sorted family
            is the identity, so the result is the same; solid bodies move a fraction of a cell
            per step and mostly keep their cells).
        keep_buffers: keep the sort's buffers (cell ids, order, the spare rows of the gather)
            between sorts; False for a family sorted once, such as fixed walls (a later sort,
            after a restart, allocates them again).
    """

    def __init__(self, grid: CellGrid, count: int, kernels=backend, grid_args=None,
                 reuse_unchanged: bool = False, keep_buffers: bool = True) -> None:
        self.grid = grid
        self.kernels = kernels
        self.grid_args = grid.args() if grid_args is None else grid_args
        self.cell_start = kernels.zeros(grid.n_cells + 1, dtype=kernels.CELL_START_DTYPE)
        self._cell_id = kernels.empty(count, dtype=np.int64)
        self._order = kernels.empty(count, dtype=np.int64)
        self.reuse_unchanged = reuse_unchanged
        self._sorted_cell_id = None  # cell of every slot after the last sort (reuse_unchanged)
        self._spare_rows = None  # (3, n) buffer the sort gathers into (ParticleSet.permute)
        # False for a family sorted once (fixed walls): the sort's buffers are freed after it
        self.keep_buffers = keep_buffers

    def sort(self, particles: ParticleSet) -> None:
        """Sort ``particles`` by cell and refresh ``cell_start``."""
        n = particles.count
        k = self.kernels
        if self._cell_id is None or self._cell_id.shape[0] != n:
            self._cell_id = k.empty(n, dtype=np.int64)
            self._order = k.empty(n, dtype=np.int64)
            self._sorted_cell_id = None
        lower, inv_cell, n_axis = self.grid_args[:3]
        k.compute_cell_ids(particles.position, lower, inv_cell, n_axis, self._cell_id)
        if (self.reuse_unchanged and self._sorted_cell_id is not None
                and k.same_ints(self._cell_id, self._sorted_cell_id)):
            return  # the slots' cells are a sorted sequence, and cell_start is its offsets
        k.counting_sort(self._cell_id, self.grid.n_cells, self._order, self.cell_start)
        if self.reuse_unchanged:
            if self._sorted_cell_id is None:
                self._sorted_cell_id = k.empty(n, dtype=np.int64)
            k.gather_ids(self._cell_id, self._order, self._sorted_cell_id)
        if self._spare_rows is None or self._spare_rows.shape != particles.position.shape:
            self._spare_rows = k.empty_like(particles.position)
        # the cell ids are spent: their buffer is the spare of the int arrays
        self._spare_rows, self._cell_id = particles.permute(
            self._order, k, self._spare_rows, self._cell_id)
        if not self.keep_buffers:
            self._spare_rows = self._cell_id = self._order = None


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
            The attribute ``track_wall_forces`` (default True) selects whether fixed wall
            particles (tag -1) get theirs too; False leaves their rows 0 and skips their
            neighbour walks (a body's motion needs only its own particles' forces).
        backend: "cpu" (numba threads) or "cuda" (numba-cuda; particle arrays stay on the device
            between steps, read them with ``to_host``/``host``).
        precision: "float64" or "float32" working precision of the particle arrays.
    """

    #: interaction passes per step (solid pressure, momentum, velocity correction, continuity)
    PASSES_PER_STEP = 4
    #: porous zones (``sph_core.porous.PorousZones``) whose implicit Darcy-Forchheimer drag
    #: follows the kick; None = none. Set by the case builder.
    porous_zones = None

    def __init__(
        self, params: SphParameters, fluid: ParticleSet, solids: ParticleSet, solids_move: bool,
        track_solid_forces: bool = False, backend: str = "cpu", precision: str = "float64",
    ) -> None:
        params.validate()
        if fluid.count == 0:
            raise InputError("fluid: the scenario creates no fluid particles")
        if precision not in PRECISIONS:
            raise InputError(f"precision: expected one of {PRECISIONS}, got {precision!r}")
        self.kernels = load_backend(backend)
        self.backend = backend
        self.precision = precision
        self.dtype = np.dtype(precision)
        k, dt = self.kernels, self.dtype
        self.params = params
        self.fluid = fluid.converted(k, dt)
        self.solids = solids.converted(k, dt)
        self.solids_move = solids_move
        self.grid = CellGrid(params)
        g = self.grid
        self.grid_args = (k.to_device(g.lower, dt), k.to_device(g.inv_cell, dt),
                          k.to_device(g.n, np.int64), k.to_device(g.periodic, np.int64),
                          k.to_device(g.box_len, dt))
        self.fluid_cells = CellList(self.grid, fluid.count, k, self.grid_args)
        self.solid_cells = CellList(self.grid, solids.count, k, self.grid_args,
                                    reuse_unchanged=backend == "cpu" and solids_move,
                                    keep_buffers=solids_move)
        self.norm = kernel_math.wendland_c2_norm(params.dim, params.h)
        self.gravity = k.to_device(np.array(params.gravity, dtype=np.float64), dt)
        self.time = 0.0
        self.step_count = 0
        self.last_dt = 0.0
        self.timer = PhaseTimer()
        self.drho_dt = k.zeros(fluid.count, dt)
        # particle shifting [m] and its density [kg/m^3] and velocity [m/s] corrections, sized
        # when first used (compute_shifting, compute_shift_correction)
        self.shift = k.zeros((3, 0), dt)
        self.shift_rho = k.zeros(0, dt)
        self.shift_vel = k.zeros((3, 0), dt)
        self._vmax = 0.0  # largest fluid speed at the start of the step [m/s] (stable_dt)
        self.correction_share = k.to_device(np.ones(fluid.count), dt)
        self._solids_sorted = False
        self.track_solid_forces = track_solid_forces
        self.track_wall_forces = True
        self.solid_force = k.zeros((3, solids.count), dt)
        self.solid_visc_velocity = k.zeros((3, solids.count), dt)  # 2 v_s - v~_s for viscosity
        self.mirror = None
        self._links: tuple[MirrorLink, MirrorLink] | None = None  # (fluid, solids) during a step
        if params.mirror_planes:
            if backend != "cpu":
                raise InputError("mirror (symmetry) planes: expected the cpu backend, got "
                                 f"{backend!r}")
            self.mirror = MirrorPlanes(params.mirror_planes, 2.0 * params.h)
            self.mirror.check_inside(self.fluid.position, "fluid")
            self.mirror.check_inside(self.solids.position, "solids")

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
        self.kernels.compute_pressure(f.density, p.rho0, p.b_tait, f.pressure)
        if self.solid_visc_velocity.shape[1] != s.count:
            self.solid_visc_velocity = self.kernels.zeros((3, s.count), self.dtype)
        self.kernels.compute_solid_pressure(
            s.position, s.velocity, s.acceleration, f.position, f.velocity, f.density, f.pressure,
            self.fluid_cells.cell_start, *self.grid_args, p.h, self.norm, self.gravity,
            p.rho0, p.b_tait, int(p.wall_no_slip), s.pressure, s.density, self.solid_visc_velocity,
        )
        if self._links is not None:  # a ghost solid's own support reaches past the ghost layer
            solid_link = self._links[1]
            solid_link.copy_values(s.pressure)
            solid_link.copy_values(s.density)
            solid_link.copy_rows(self.solid_visc_velocity)

    def _ensure_buffers(self) -> None:
        if self.drho_dt.shape[0] != self.fluid.count:
            self.drho_dt = self.kernels.zeros(self.fluid.count, self.dtype)
            self.correction_share = self.kernels.to_device(np.ones(self.fluid.count), self.dtype)

    def compute_acceleration(self) -> None:
        """Acceleration of every fluid particle (pressure, viscosity, gravity)."""
        p = self.params
        f, s = self.fluid, self.solids
        self.kernels.compute_acceleration(
            f.position, f.velocity, f.density, f.pressure, f.mass, f.tag,
            self.fluid_cells.cell_start,
            s.position, s.velocity, self.solid_visc_velocity, s.density, s.pressure, s.volume,
            self.solid_cells.cell_start, *self.grid_args, p.h, self.norm, p.viscosity,
            p.artificial_viscosity, p.solid_alpha, p.sound_speed, self.gravity, f.acceleration,
        )
        if self._links is not None:
            self._links[0].copy_rows(f.acceleration)

    def compute_density_rate(self) -> None:
        """Continuity rate of every fluid particle from the current (corrected) velocities."""
        p = self.params
        f, s = self.fluid, self.solids
        self._ensure_buffers()
        delta = 0.0 if p.density_diffusion == "none" else p.delta_sph
        self.kernels.compute_density_rate(
            f.position, f.velocity, f.density, f.pressure, f.mass, f.tag,
            self.fluid_cells.cell_start,
            s.position, s.velocity, s.density, s.volume, self.solid_cells.cell_start,
            *self.grid_args, p.h, self.norm, delta * p.h * p.sound_speed,
            int(p.density_diffusion == "fourtakas"), p.rho0, p.b_tait, self.gravity, self.drho_dt,
        )

    def compute_shifting(self, dt: float) -> None:
        """Particle-shifting displacement of every fluid particle into ``self.shift`` (3, nf) [m].

        Coefficient A h U dt with U the largest fluid speed at the start of the step (Sun et al.
        2017 write it CFL Ma (2h)^2 = 4 h U dt); positions at the start of the step (the cell
        list is that of the step), applied after the drift.
        """
        p = self.params
        f, s = self.fluid, self.solids
        if self.shift.shape[1] != f.count:
            self.shift = self.kernels.zeros((3, f.count), self.dtype)
        w_dx = kernel_math.wendland_c2(p.spacing, p.h, self.norm)
        self.kernels.compute_shifting(
            f.position, f.density, f.mass, f.tag, self.fluid_cells.cell_start,
            s.position, s.volume, self.solid_cells.cell_start, *self.grid_args, p.h, self.norm,
            w_dx, float(p.dim), p.shifting_coefficient * p.h * self._vmax * dt,
            fluid_math.SHIFT_MAX_PER_STEP_H * p.h, self.shift,
        )

    def compute_shift_correction(self) -> None:
        """First-order re-interpolation of density and velocity onto ``self.shift`` into
        ``self.shift_rho`` (nf,) and ``self.shift_vel`` (3, nf), from the positions, densities and
        (corrected) velocities before the drift."""
        p = self.params
        f = self.fluid
        if self.shift_rho.shape[0] != f.count:
            self.shift_rho = self.kernels.zeros(f.count, self.dtype)
            self.shift_vel = self.kernels.zeros((3, f.count), self.dtype)
        self.kernels.compute_shift_correction(
            f.position, f.velocity, f.density, f.mass, f.tag, self.fluid_cells.cell_start,
            *self.grid_args, p.h, self.norm, self.shift, self.shift_rho, self.shift_vel,
        )

    def shepard_filter(self) -> None:
        """Shepard re-initialisation of the fluid density (needs current pressures of solids)."""
        p = self.params
        f, s = self.fluid, self.solids
        out = self.kernels.empty_like(f.density)
        self.kernels.shepard_density(
            f.position, f.density, f.mass, f.tag, self.fluid_cells.cell_start,
            s.position, s.density, s.volume, self.solid_cells.cell_start,
            *self.grid_args, p.h, self.norm, out,
        )
        f.density = out
        if self._links is not None:
            self._links[0].copy_values(f.density)

    def stable_dt(self) -> float:
        """Adaptive step: min of CFL, viscous and force limits (DESIGN.md section 2)."""
        p = self.params
        vmax, amax = self.kernels.max_speed_and_accel(self.fluid.velocity, self.fluid.acceleration)
        self._vmax = vmax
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
        self.kernels.apply_velocity_correction(
            f.position, f.velocity, f.tag, s.position, s.velocity, s.volume,
            self.solid_cells.cell_start, *self.grid_args, p.h, self.norm, p.spacing,
            self.correction_share, fluid_math.WALL_CORRECTION[p.wall_correction],
        )
        if self._links is not None:
            self._links[0].copy_rows(f.velocity)
            self._links[0].copy_values(self.correction_share)

    def _compute_solid_forces(self) -> None:
        p = self.params
        f, s = self.fluid, self.solids
        if self.solid_force.shape[1] != s.count:
            self.solid_force = self.kernels.zeros((3, s.count), self.dtype)
        self.kernels.compute_solid_forces(
            s.position, s.velocity, self.solid_visc_velocity, s.density, s.pressure, s.volume,
            s.tag, self._min_force_tag, f.position, f.velocity, f.density, f.pressure, f.mass,
            self.fluid_cells.cell_start,
            *self.grid_args, p.h, self.norm, p.viscosity, p.solid_alpha, p.sound_speed,
            self.solid_force,
        )

    @property
    def _min_force_tag(self) -> int:
        # solids with a smaller tag get no force: -1 = every solid, 0 = bodies only
        return -1 if self.track_wall_forces else 0

    def _add_correction_forces(self, v_pred: np.ndarray, dt: float) -> None:
        p = self.params
        f, s = self.fluid, self.solids
        self.kernels.add_solid_correction_forces(
            s.position, s.velocity, s.volume, s.tag, self._min_force_tag, f.position, v_pred,
            f.mass, self.correction_share,
            self.fluid_cells.cell_start, *self.grid_args, p.h, self.norm, p.spacing, dt,
            self.solid_force, fluid_math.WALL_CORRECTION[p.wall_correction],
        )

    def step(self, dt_max: float | None = None) -> float:
        """Advance one time step; returns the dt used [s]."""
        t = self.timer
        t.start("neighbour_search")
        self._begin_mirror()
        self.sort()
        self._link_mirror()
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
        self.kernels.kick_velocity(f.velocity, f.acceleration, dt)
        if self.porous_zones is not None:
            self.porous_zones.apply(self, dt)
        if self._links is not None:
            self._links[0].copy_rows(f.velocity)
        t.start("interactions")
        self._ensure_buffers()
        v_pred = self.kernels.copy(f.velocity) if self.track_solid_forces else None
        self.correct_velocities()
        if v_pred is not None:
            self._add_correction_forces(v_pred, dt)
        self.compute_density_rate()
        if p.particle_shifting:
            t.start("shifting")
            self.compute_shifting(dt)
            if p.shifting_correction:
                self.compute_shift_correction()
        t.start("integration")
        lower, _, _, periodic, box_len = self.grid_args
        self.kernels.drift(f.position, f.velocity, f.density, self.drho_dt, dt, lower, box_len,
                           periodic)
        if p.particle_shifting:
            self.kernels.apply_shift(f.position, self.shift, lower, box_len, periodic)
            if p.shifting_correction:
                self.kernels.apply_shift_correction(f.density, f.velocity, self.shift_rho,
                                                    self.shift_vel)
        self._end_mirror()
        t.stop()
        self.time += dt
        self.step_count += 1
        self.last_dt = dt
        return dt

    # ---- symmetry planes (sph_core.mirror) ---------------------------------------------------
    def _begin_mirror(self) -> None:
        """Append the mirror ghosts of both families (before the sort); no-op without planes."""
        if self.mirror is None:
            return
        self.fluid = self.mirror.add_ghosts(self.fluid, solid=False)
        self.solids = self.mirror.add_ghosts(self.solids, solid=True)
        self._solids_sorted = False  # the solid family changed: sort it with its ghosts

    def _link_mirror(self) -> None:
        if self.mirror is not None:
            self._links = (self.mirror.link(self.fluid, solid=False),
                           self.mirror.link(self.solids, solid=True))

    def _end_mirror(self) -> np.ndarray | None:
        """Strip the ghosts (and their columns of the per-solid arrays); reflect real fluid
        particles that crossed a plane. Returns the kept-solid mask (None without planes)."""
        if self.mirror is None:
            return None
        self.fluid, _ = MirrorPlanes.strip(self.fluid, solid=False)
        self.mirror.reflect_back(self.fluid)
        self.solids, keep = MirrorPlanes.strip(self.solids, solid=True)
        if not keep.all():
            for name in ("solid_force", "solid_visc_velocity"):
                a = getattr(self, name)
                if a.shape[1] == keep.size:  # sized for the ghosts by this step
                    setattr(self, name, np.ascontiguousarray(a[:, keep]))
        self._links = None
        return keep

    # ---- diagnostics -------------------------------------------------------------------------
    def check_health(self, density_band: tuple[float, float] = (0.5, 2.0)) -> str | None:
        """A diagnostic string if the state is unphysical (NaN, density out of band), else None."""
        position, velocity = self.host("fluid", "position"), self.host("fluid", "velocity")
        if not np.all(np.isfinite(position)) or not np.all(np.isfinite(velocity)):
            return "non-finite fluid position or velocity"
        ratio = self.host("fluid", "density") / self.params.rho0
        lo, hi = float(ratio.min()), float(ratio.max())
        if lo < density_band[0] or hi > density_band[1]:
            return f"fluid density ratio left the band {density_band}: min {lo:.3f}, max {hi:.3f}"
        return None

    def interpolate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Kernel-interpolated (pressure [Pa], fluid volume fraction [-]) at (3, m) points.

        Sorting here does not change the run: the next step's sort gives the same order.
        """
        self._begin_mirror()
        self.sort()  # the step's cell list is stale after the drift; re-sorting is idempotent
        self._link_mirror()
        k = self.kernels
        pts = k.to_device(points, self.dtype)
        m = pts.shape[1]
        pressure = k.zeros(m, self.dtype)
        fraction = k.zeros(m, self.dtype)
        p = self.params
        f = self.fluid
        k.compute_pressure(f.density, p.rho0, p.b_tait, f.pressure)
        k.interpolate_fields(
            pts, f.position, f.density, f.pressure, f.mass, self.fluid_cells.cell_start,
            *self.grid_args, p.h, self.norm, pressure, fraction,
        )
        self._end_mirror()
        return k.to_host(pressure), k.to_host(fraction)

    def solid_pressure_forces(self) -> np.ndarray:
        """Diagnostic: the pressure part of the fluid's force on every solid particle (3, ns) [N].

        The pressure term of ``compute_solid_forces`` alone (viscosity and artificial viscosity
        off) at the current state, on the host; the rest of ``solid_force`` is viscous (and,
        in a coupled run, the velocity correction). Re-sorting and the solids' pressures are
        recomputed by the next step anyway, so calling this does not change the run.
        """
        self._begin_mirror()
        self.sort()
        self._link_mirror()
        self.compute_pressures()
        p = self.params
        f, s = self.fluid, self.solids
        out = self.kernels.zeros((3, s.count), self.dtype)
        self.kernels.compute_solid_forces(
            s.position, s.velocity, self.solid_visc_velocity, s.density, s.pressure, s.volume,
            s.tag, -1, f.position, f.velocity, f.density, f.pressure, f.mass,
            self.fluid_cells.cell_start, *self.grid_args, p.h, self.norm, 0.0, 0.0,
            p.sound_speed, out,
        )
        keep = self._end_mirror()
        if keep is not None:
            out = out[:, keep]
        return self.kernels.to_host(out)

    def total_momentum(self) -> np.ndarray:
        """Total fluid momentum (3,) [kg m/s] (on the GPU reduced on the device)."""
        return self.kernels.momentum_sum(self.fluid.velocity, self.fluid.mass)

    # ---- host access (outputs, probes, checkpoints) ------------------------------------------
    def host(self, family: str, name: str) -> np.ndarray:
        """One array of ``family`` ("fluid" or "solids") on the host, e.g. host("fluid", "position").

        On the CPU backend this is the array itself; on the GPU a fresh copy.
        """
        return self.kernels.to_host(getattr(getattr(self, family), name))

    def to_host(self) -> tuple[ParticleSet, ParticleSet]:
        """(fluid, solids) as host families in their current (cell-sorted) order.

        On the CPU backend these are the families themselves; on the GPU, copies.
        """
        return self.fluid.on_host(self.kernels), self.solids.on_host(self.kernels)

    def load_state(self, fluid: ParticleSet, solids: ParticleSet) -> None:
        """Replace both families by host families (a restart); moved to the self.kernels."""
        self.fluid = fluid.converted(self.kernels, self.dtype)
        self.solids = solids.converted(self.kernels, self.dtype)
        self._solids_sorted = False
        self._ensure_buffers()
