"""CUDA backend: numba-cuda loop shells over cell-sorted particles, gather form.

The same kernel names and signatures as ``sph_core.backends.cpu``: each public function is a thin
launch wrapper around a ``@cuda.jit`` kernel in which thread ``a`` runs
``kernel_rows.<kernel>_row(a, ...)``, the function the CPU loop runs in its iteration a, compiled
here with ``cuda.jit(device=True)`` and this backend's neighbour walk ``neighbour_sum`` (below):
thread ``a`` updates particle ``a`` only and sums its neighbours cell by cell over the 5^dim cells
around it (unpruned; the minimum image per pair), so float64 results agree with the CPU backend to
round-off (the CPU walk takes the cells of a row across a periodic seam in another order). The
physics is not re-written.

Arrays are device arrays (``numba.cuda`` DeviceNDArray) resident between steps; positions are
(3, n), row k = coordinate k, so a warp reads consecutive addresses. Scalar constants are cast to
the dtype of the particle arrays before launch, so a float32 run passes float32 arguments (the
literals inside the math functions still promote some intermediate terms to float64).

The cell sort is a device counting sort: a histogram with atomics, an inclusive scan, an atomic
scatter and a per-cell insertion sort by original index, which restores exactly the stable order of
the CPU counting sort (deterministic, independent of the atomic order). The interaction kernels
use no atomics. The max-speed/max-acceleration reduction runs on the device (block reductions),
and only the two maxima come back to the host.

Importing this module imports ``numba.cuda``; the CPU path never imports it.

Grid arguments shared by all kernels (device arrays, see ``to_device``):
    grid_lo (3,) [m]: lower corner of the cell grid.
    grid_inv_cell (3,) [1/m]: inverse cell size (cell size >= kernel support 2h).
    grid_n (3,) int64: number of cells per axis (1 in z for 2-D).
    periodic (3,) int64: 1 where the axis is periodic (then grid spans exactly the period).
    box_len (3,) [m]: period length per axis (used for the minimum image).
"""

from __future__ import annotations

import math

import numpy as np
from numba import cuda, float64

from particles import cuda as particle_grid
from sph_core.backends import kernel_rows
from sph_core.kernel_math import SUPPORT_CELLS

#: under the simulator, threads per block of the particle kernels, and of the scan and reduction
#: kernels (a compile-time shared-array size): the particle grid's (``particles.cuda``)
SIMULATOR = particle_grid.SIMULATOR
THREADS_PER_BLOCK = particle_grid.THREADS_PER_BLOCK
SCAN_THREADS = particle_grid.SCAN_THREADS
#: blocks of the first reduction pass (grid-stride loop over the particles).
REDUCE_BLOCKS = 4 if SIMULATOR else 256

_device = particle_grid.device_function
cell_coordinate = particle_grid.cell_coordinate


@particle_grid.device_function
def cell_sum(acc, x, y, z, skip, c, cell_start, pos, pair, args, per_x, per_y, per_z, len_x,
             len_y, len_z, support2):
    """``acc`` folded with ``pair`` over the particles of cell c within the support but ``skip``."""
    for b in range(cell_start[c], cell_start[c + 1]):
        rx = min_image(x - pos[0, b], len_x, per_x)
        ry = min_image(y - pos[1, b], len_y, per_y)
        rz = min_image(z - pos[2, b], len_z, per_z)
        r2 = rx * rx + ry * ry + rz * rz
        if r2 >= support2 or b == skip:
            continue
        acc = pair(acc, b, rx, ry, rz, r2, args)
    return acc


@particle_grid.device_function
def block_sum(acc, x, y, z, skip, grid, sx, sy, sz, cell_start, pos, pair, args, cell_start2, pos2,
              pair2, args2):
    """``acc`` folded with ``pair`` over the particles of the cells within sx, sy, sz cells of
    (x, y, z), cell by cell, each cell's particles of the second family (``pair2``, unless None)
    after those of the first."""
    (nx, ny, nz, per_x, per_y, per_z, len_x, len_y, len_z, lo_x, lo_y, lo_z, inv_x, inv_y, inv_z,
     _, _, _, support2) = grid
    cx = cell_coordinate(x, lo_x, inv_x, nx)
    cy = cell_coordinate(y, lo_y, inv_y, ny)
    cz = cell_coordinate(z, lo_z, inv_z, nz)
    for dz in range(-sz, sz + 1):
        kz = neighbour_cell(cz, dz, nz, per_z)
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-sy, sy + 1):
            ky = neighbour_cell(cy, dy, ny, per_y)
            if ky < 0:
                continue
            for dx in range(-sx, sx + 1):
                kx = neighbour_cell(cx, dx, nx, per_x)
                if kx < 0:
                    continue
                c = (kz * ny + ky) * nx + kx
                acc = cell_sum(acc, x, y, z, skip, c, cell_start, pos, pair, args, per_x, per_y,
                               per_z, len_x, len_y, len_z, support2)
                if pair2 is not None:
                    acc = cell_sum(acc, x, y, z, -1, c, cell_start2, pos2, pair2, args2, per_x,
                                   per_y, per_z, len_x, len_y, len_z, support2)
    return acc


@particle_grid.device_function
def neighbour_sum(acc, x, y, z, skip, grid, cell_start, pos, pair, args, cell_start2, pos2, pair2,
                  args2):
    """The cell walk over the (2 S + 1)^dim block (the contract in ``kernel_rows``)."""
    return block_sum(acc, x, y, z, skip, grid, SUPPORT_CELLS, SUPPORT_CELLS, SUPPORT_CELLS,
                     cell_start, pos, pair, args, cell_start2, pos2, pair2, args2)


reach_cells = particle_grid.device_function(kernel_rows.reach_cells)


@particle_grid.device_function
def neighbour_sum_within(acc, x, y, z, skip, grid, reach, cell_start, pos, pair, args,
                         cell_start2, pos2, pair2, args2):
    """The cell walk over the cells within ``reach`` [m] (the contract in ``kernel_rows``)."""
    return block_sum(acc, x, y, z, skip, grid, reach_cells(reach, grid[12]),
                     reach_cells(reach, grid[13]), reach_cells(reach, grid[14]),
                     cell_start, pos, pair, args, cell_start2, pos2, pair2, args2)


_rows = kernel_rows.compile_rows(_device, neighbour_sum, neighbour_sum, neighbour_sum_within)
(neighbour_cell, min_image, walk_grid, pressure_row, solid_pressure_row, acceleration_row,
 density_rate_row, kick_row, velocity_correction_row, drift_row, shifting_row, shift_row,
 shepard_row, interpolation_row, solid_force_row, correction_force_row, porous_drag_row,
 shift_correction_row, shift_correction_apply_row, count_neighbours_row) = (
    _rows[name] for name in kernel_rows.BACKEND_NAMES)


# ---- array management (the CPU backend has the same names) -------------------------------------

to_device = particle_grid.to_device
to_host = particle_grid.to_host
zeros = particle_grid.zeros


def empty(shape, dtype=np.float64):
    """An uninitialised device array."""
    return cuda.device_array(shape, dtype=dtype)


def empty_like(array):
    """An uninitialised device array of the shape and dtype of ``array``."""
    return cuda.device_array(array.shape, dtype=array.dtype)


copy = particle_grid.copy


def synchronize() -> None:
    """Wait for every launched kernel (for timers)."""
    cuda.synchronize()


def set_threads(n: int) -> None:
    """CPU thread count: no effect on the GPU backend."""


def _blocks(n: int, tpb: int = THREADS_PER_BLOCK) -> int:
    return (n + tpb - 1) // tpb


def _real(like):
    """The scalar type of the particle arrays (np.float32 or np.float64)."""
    return like.dtype.type


# ---- cell sort (the particle-grid primitives of ``particles.cuda``, shared with the DEM stage) --

compute_cell_ids = particle_grid.compute_cell_ids
gather_rows = particle_grid.gather_rows
gather_values = particle_grid.gather_values
gather_ids = particle_grid.gather_ids
copy_into = particle_grid.copy_into


#: integer type of ``CellList.cell_start`` (the shared device counting sort is int64)
CELL_START_DTYPE = np.int64


def counting_sort(cell_id, n_cells, order, cell_start) -> None:
    """Stable counting sort by cell: ``order`` lists particles cell by cell.

    Args:
        cell_id: (n,) int64 cell of each particle.
        n_cells: number of cells.
        order: (n,) int64 output permutation (new position -> old index).
        cell_start: (n_cells + 1,) int64 output; cell c holds sorted slots
            cell_start[c] .. cell_start[c+1]-1.
    """
    particle_grid.counting_sort(cell_id, cell_start[: n_cells + 1],
                                particle_grid.scratch("fill", n_cells), order)


# ---- fluid state and interactions ----------------------------------------------------------------

@cuda.jit
def _pressure_kernel(rho, rho0, b_tait, p):
    i = cuda.grid(1)
    if i < rho.shape[0]:
        pressure_row(i, rho, rho0, b_tait, p)


def compute_pressure(rho, rho0, b_tait, p) -> None:
    """Tait pressure of every fluid particle: rho (n,) [kg/m^3] -> p (n,) [Pa]."""
    n = rho.shape[0]
    if n:
        r = _real(rho)
        _pressure_kernel[_blocks(n), THREADS_PER_BLOCK](rho, r(rho0), r(b_tait), p)


@cuda.jit
def _solid_pressure_kernel(
    s_pos, s_vel, s_acc, f_pos, f_vel, f_rho, f_p, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, gravity, rho0, b_tait, no_slip, s_p, s_rho, s_vel_visc,
):
    s = cuda.grid(1)
    if s < s_pos.shape[1]:
        grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
        solid_pressure_row(
            s, grid, s_pos, s_vel, s_acc, f_pos, f_vel, f_rho, f_p, f_cell_start, h, norm, gravity,
            rho0, b_tait, no_slip, s_p, s_rho, s_vel_visc)


def compute_solid_pressure(
    s_pos, s_vel, s_acc, f_pos, f_vel, f_rho, f_p, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, gravity, rho0, b_tait, no_slip, s_p, s_rho, s_vel_visc,
) -> None:
    """Pressure and density of solid particles extrapolated from the fluid (Adami et al. 2012).

    p_s = [sum_f p_f W_sf + (g - a_s) . sum_f rho_f r_sf W_sf] / sum_f W_sf, clipped at 0;
    rho_s from the inverse Tait EOS. Arguments as in ``sph_core.backends.cpu``.

    Args:
        s_pos, s_acc: (3, ns) solid positions [m] and accelerations [m/s^2].
        f_pos, f_rho, f_p: fluid positions (3, nf) [m], densities [kg/m^3], pressures [Pa].
        f_cell_start: (n_cells + 1,) fluid cell offsets.
        gravity: (3,) [m/s^2] device array.
        s_p, s_rho: (ns,) outputs [Pa], [kg/m^3].
    """
    n = s_pos.shape[1]
    if n == 0:
        return
    r = _real(f_pos)
    _solid_pressure_kernel[_blocks(n), THREADS_PER_BLOCK](
        s_pos, s_vel, s_acc, f_pos, f_vel, f_rho, f_p, f_cell_start, grid_lo, grid_inv_cell,
        grid_n, periodic, box_len, r(h), r(norm), gravity, r(rho0), r(b_tait), int(no_slip), s_p,
        s_rho, s_vel_visc,
    )


@cuda.jit
def _acceleration_kernel(
    f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
    s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, mu, alpha_av, alpha_solid, c0, gravity, acc,
):
    a = cuda.grid(1)
    if a < f_pos.shape[1]:
        grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
        acceleration_row(
            a, grid, f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start, s_pos, s_vel,
            s_vel_visc, s_rho, s_p, s_volume, s_cell_start, h, norm, mu, alpha_av, alpha_solid, c0,
            gravity, acc)


def compute_acceleration(
    f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
    s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, mu, alpha_av, alpha_solid, c0, gravity, acc,
) -> None:
    """Momentum rate of every fluid particle (WCSPH, DESIGN.md section 2).

    dv_a/dt = g - sum_b m_b (p_a/rho_a^2 + p_b/rho_b^2) grad_a W_ab
              + sum_b m_b (mu_a + mu_b) (r_ab . grad_a W_ab) v_ab / (rho_a rho_b (r^2 + 0.01 h^2))
    over fluid and solid neighbours.

    Args:
        f_pos, f_vel: (3, nf) fluid positions [m], velocities [m/s].
        f_rho, f_p, f_mass: (nf,) density [kg/m^3], pressure [Pa], mass [kg].
        f_cell_start, s_cell_start: (n_cells + 1,) cell offsets of fluid and solid particles.
        s_pos, s_vel: (3, ns) solid positions [m] and velocities [m/s].
        s_rho, s_p, s_volume: (ns,) solid density, pressure, volume [m^3].
        h: smoothing length [m]; norm: kernel normalisation; mu: dynamic viscosity [Pa s].
        alpha_av: Monaghan artificial-viscosity coefficient (0 = off); c0: sound speed [m/s].
        alpha_solid: the coefficient on fluid-solid pairs (CPU ``compute_acceleration``).
        gravity: (3,) [m/s^2] device array.
        acc: (3, nf) output [m/s^2].

    References:
        Monaghan (1994), doi:10.1006/jcph.1994.1034; Morris et al. (1997),
        doi:10.1006/jcph.1997.5776.
    """
    n = f_pos.shape[1]
    if n == 0:
        return
    r = _real(f_pos)
    _acceleration_kernel[_blocks(n), THREADS_PER_BLOCK](
        f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
        s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_cell_start,
        grid_lo, grid_inv_cell, grid_n, periodic, box_len,
        r(h), r(norm), r(mu), r(alpha_av), r(alpha_solid), r(c0), gravity, acc,
    )


@cuda.jit
def _density_rate_kernel(
    f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
    s_pos, s_vel, s_rho, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, delta_coeff, hydrostatic, rho0, b_tait, gravity, drho_dt,
):
    a = cuda.grid(1)
    if a < f_pos.shape[1]:
        grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
        density_rate_row(
            a, grid, f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start, s_pos, s_vel, s_rho,
            s_volume, s_cell_start, h, norm, delta_coeff, hydrostatic, rho0, b_tait, gravity,
            drho_dt)


def compute_density_rate(
    f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
    s_pos, s_vel, s_rho, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, delta_coeff, hydrostatic, rho0, b_tait, gravity, drho_dt,
) -> None:
    """Continuity rate of every fluid particle, from the corrected velocities v^(n+1).

    drho_a/dt = sum_b m_b v_ab . grad_a W_ab
                + delta h c0 sum_b V_b psi_ab r_ab . grad_a W_ab / (r^2 + 0.01 h^2)
    with psi_ab the Molteni-Colagrossi or (``hydrostatic`` = 1) the hydrostatic-consistent
    factor (the CPU kernel's docstring).

    Args:
        f_pos, f_vel: (3, nf) fluid positions [m], velocities [m/s].
        f_rho, f_p, f_mass: (nf,) density [kg/m^3], pressure [Pa], mass [kg].
        s_pos, s_vel, s_rho, s_volume: solid positions, velocities, densities, volumes.
        delta_coeff: delta * h * c0 [m^2/s], 0 disables density diffusion.
        hydrostatic: 1 for the hydrostatic-consistent form, 0 for Molteni-Colagrossi.
        rho0, b_tait: reference density [kg/m^3], Tait stiffness [Pa]; gravity: (3,) [m/s^2].
        drho_dt: (nf,) output [kg/(m^3 s)].

    References:
        Molteni & Colagrossi (2009), doi:10.1016/j.cpc.2008.12.004; Fourtakas et al. (2019),
        doi:10.1016/j.compfluid.2019.06.009.
    """
    n = f_pos.shape[1]
    if n == 0:
        return
    r = _real(f_pos)
    _density_rate_kernel[_blocks(n), THREADS_PER_BLOCK](
        f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
        s_pos, s_vel, s_rho, s_volume, s_cell_start,
        grid_lo, grid_inv_cell, grid_n, periodic, box_len,
        r(h), r(norm), r(delta_coeff), int(hydrostatic), r(rho0), r(b_tait), gravity, drho_dt,
    )


@cuda.jit
def _shifting_kernel(
    f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, w_dx, dim, coeff, max_shift,
    shift,
):
    a = cuda.grid(1)
    if a < f_pos.shape[1]:
        grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
        shifting_row(
            a, grid, f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_volume, s_cell_start, h,
            norm, w_dx, dim, coeff, max_shift, shift)


def compute_shifting(
    f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, w_dx, dim, coeff, max_shift,
    shift,
) -> None:
    """Particle-shifting displacement of every fluid particle (the CPU kernel's docstring).

    Args:
        f_pos, f_rho, f_mass, f_tag: fluid positions (3, nf) [m], densities, masses, tags.
        s_pos, s_volume: solid positions (3, ns) [m], volumes [m^3].
        w_dx: W at the spacing; dim: 2 or 3; coeff: A h U dt [m^2]; max_shift: cap [m].
        shift: (3, nf) output [m].

    References:
        Sun et al. (2017), doi:10.1016/j.cma.2016.12.024; Lind et al. (2012),
        doi:10.1016/j.jcp.2011.10.027.
    """
    n = f_pos.shape[1]
    if n == 0:
        return
    r = _real(f_pos)
    _shifting_kernel[_blocks(n), THREADS_PER_BLOCK](
        f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_volume, s_cell_start,
        grid_lo, grid_inv_cell, grid_n, periodic, box_len, r(h), r(norm), r(w_dx), r(dim),
        r(coeff), r(max_shift), shift,
    )


@cuda.jit
def _apply_shift_kernel(pos, shift, grid_lo, box_len, periodic):
    i = cuda.grid(1)
    if i < pos.shape[1]:
        shift_row(i, pos, shift, grid_lo, box_len, periodic)


def apply_shift(pos, shift, grid_lo, box_len, periodic) -> None:
    """x += shift for (3, n) arrays, then wrap periodic axes into [lo, lo + L)."""
    n = pos.shape[1]
    if n:
        _apply_shift_kernel[_blocks(n), THREADS_PER_BLOCK](pos, shift, grid_lo, box_len, periodic)


@cuda.jit
def _shift_correction_kernel(
    f_pos, f_vel, f_rho, f_mass, f_tag, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, shift, d_rho, d_vel,
):
    a = cuda.grid(1)
    if a < f_pos.shape[1]:
        grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
        shift_correction_row(a, grid, f_pos, f_vel, f_rho, f_mass, f_tag, f_cell_start, h, norm,
                             shift, d_rho, d_vel)


def compute_shift_correction(
    f_pos, f_vel, f_rho, f_mass, f_tag, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, shift, d_rho, d_vel,
) -> None:
    """Density and velocity of every shifted fluid particle re-interpolated onto its shift (the
    CPU kernel's docstring).

    Args:
        f_pos, f_vel, f_rho, f_mass, f_tag: fluid positions (3, nf) [m], velocities, densities,
            masses, tags; shift: (3, nf) [m]; d_rho: (nf,) output; d_vel: (3, nf) output.
    """
    n = f_pos.shape[1]
    if n == 0:
        return
    r = _real(f_pos)
    _shift_correction_kernel[_blocks(n), THREADS_PER_BLOCK](
        f_pos, f_vel, f_rho, f_mass, f_tag, f_cell_start,
        grid_lo, grid_inv_cell, grid_n, periodic, box_len, r(h), r(norm), shift, d_rho, d_vel,
    )


@cuda.jit
def _apply_shift_correction_kernel(rho, vel, d_rho, d_vel):
    i = cuda.grid(1)
    if i < rho.shape[0]:
        shift_correction_apply_row(i, rho, vel, d_rho, d_vel)


def apply_shift_correction(rho, vel, d_rho, d_vel) -> None:
    """rho += d_rho (n,), v += d_vel (3, n)."""
    n = rho.shape[0]
    if n:
        _apply_shift_correction_kernel[_blocks(n), THREADS_PER_BLOCK](rho, vel, d_rho, d_vel)


@cuda.jit
def _kick_kernel(vel, acc, dt):
    i = cuda.grid(1)
    if i < vel.shape[1]:
        kick_row(i, vel, acc, dt)


def kick_velocity(vel, acc, dt) -> None:
    """Predictor v' = v + a dt for (3, n) arrays."""
    n = vel.shape[1]
    if n:
        _kick_kernel[_blocks(n), THREADS_PER_BLOCK](vel, acc, _real(vel)(dt))


@cuda.jit
def _velocity_correction_kernel(
    f_pos, f_vel, f_tag, s_pos, s_vel, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, spacing, share, mode,
):
    a = cuda.grid(1)
    if a < f_pos.shape[1]:
        grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
        velocity_correction_row(
            a, grid, f_pos, f_vel, f_tag, s_pos, s_vel, s_volume, s_cell_start, h, norm, spacing,
            share, mode)


def apply_velocity_correction(
    f_pos, f_vel, f_tag, s_pos, s_vel, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, spacing, share, mode,
) -> None:
    """Velocity-correction interaction of fluid with solid particles (Sakaguchi & Nishiura).

    v_f <- v'_f + scale_f sum_s alpha(r_fs) V_s W_fs (v_s - v'_f), with the summed weight capped
    at 1 and made 1 within dx/2 of a solid particle (``backends.cpu``); ``share[f]`` = scale_f.

    Args:
        f_pos, f_vel: (3, nf) fluid positions [m], predicted velocities [m/s] (updated in place).
        s_pos, s_vel, s_volume: solid positions (3, ns) [m], velocities (3, ns) [m/s], volumes [m^3].
        spacing: particle spacing [m] (scale of alpha).
        share: (nf,) output, the factor applied to every pair weight of fluid particle f.
        mode: which part of v_s - v'_f is adopted (``fluid_math.correction_pair_velocity``).
    """
    n = f_pos.shape[1]
    if n == 0:
        return
    r = _real(f_pos)
    _velocity_correction_kernel[_blocks(n), THREADS_PER_BLOCK](
        f_pos, f_vel, f_tag, s_pos, s_vel, s_volume, s_cell_start,
        grid_lo, grid_inv_cell, grid_n, periodic, box_len, r(h), r(norm), r(spacing), share,
        int(mode),
    )


@cuda.jit
def _drift_kernel(pos, vel, rho, drho_dt, dt, grid_lo, box_len, periodic):
    i = cuda.grid(1)
    if i < pos.shape[1]:
        drift_row(i, pos, vel, rho, drho_dt, dt, grid_lo, box_len, periodic)


def drift(pos, vel, rho, drho_dt, dt, grid_lo, box_len, periodic) -> None:
    """rho += drho/dt dt, x += v dt, then wrap periodic axes into [lo, lo + L)."""
    n = pos.shape[1]
    if n:
        _drift_kernel[_blocks(n), THREADS_PER_BLOCK](pos, vel, rho, drho_dt, _real(pos)(dt),
                                                     grid_lo, box_len, periodic)


@cuda.jit
def _shepard_kernel(
    f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_rho, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, rho_out,
):
    a = cuda.grid(1)
    if a < f_pos.shape[1]:
        grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
        shepard_row(
            a, grid, f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_rho, s_volume,
            s_cell_start, h, norm, rho_out)


def shepard_density(
    f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_rho, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, rho_out,
) -> None:
    """Shepard re-initialisation rho_a = sum_b m_b W_ab / sum_b (m_b/rho_b) W_ab (fluid + solid).

    References:
        Colagrossi & Landrini (2003), J. Comput. Phys. 191, 448-475,
        doi:10.1016/S0021-9991(03)00324-3.
    """
    n = f_pos.shape[1]
    if n == 0:
        return
    r = _real(f_pos)
    _shepard_kernel[_blocks(n), THREADS_PER_BLOCK](
        f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_rho, s_volume, s_cell_start,
        grid_lo, grid_inv_cell, grid_n, periodic, box_len, r(h), r(norm), rho_out,
    )


@cuda.jit
def _max_norms_partial_kernel(vel, acc, partial):
    """Per-block maxima of |v|^2 and |a|^2 over a grid-stride loop -> partial (2, blocks)."""
    sv = cuda.shared.array(SCAN_THREADS, float64)
    sa = cuda.shared.array(SCAN_THREADS, float64)
    t = cuda.threadIdx.x
    vmax2 = 0.0
    amax2 = 0.0
    i = cuda.grid(1)
    stride = cuda.gridsize(1)
    while i < vel.shape[1]:
        v2 = vel[0, i] * vel[0, i] + vel[1, i] * vel[1, i] + vel[2, i] * vel[2, i]
        a2 = acc[0, i] * acc[0, i] + acc[1, i] * acc[1, i] + acc[2, i] * acc[2, i]
        vmax2 = max(vmax2, v2)
        amax2 = max(amax2, a2)
        i += stride
    sv[t] = vmax2
    sa[t] = amax2
    cuda.syncthreads()
    half = SCAN_THREADS // 2
    while half > 0:
        if t < half:
            sv[t] = max(sv[t], sv[t + half])
            sa[t] = max(sa[t], sa[t + half])
        cuda.syncthreads()
        half //= 2
    if t == 0:
        partial[0, cuda.blockIdx.x] = sv[0]
        partial[1, cuda.blockIdx.x] = sa[0]


@cuda.jit
def _max_norms_final_kernel(partial, n_partial, result):
    """Single block: maxima over the first n_partial partial results, square roots -> result."""
    sv = cuda.shared.array(SCAN_THREADS, float64)
    sa = cuda.shared.array(SCAN_THREADS, float64)
    t = cuda.threadIdx.x
    vmax2 = 0.0
    amax2 = 0.0
    for k in range(t, n_partial, SCAN_THREADS):
        vmax2 = max(vmax2, partial[0, k])
        amax2 = max(amax2, partial[1, k])
    sv[t] = vmax2
    sa[t] = amax2
    cuda.syncthreads()
    half = SCAN_THREADS // 2
    while half > 0:
        if t < half:
            sv[t] = max(sv[t], sv[t + half])
            sa[t] = max(sa[t], sa[t + half])
        cuda.syncthreads()
        half //= 2
    if t == 0:
        result[0] = math.sqrt(sv[0])
        result[1] = math.sqrt(sa[0])


@cuda.jit
def _momentum_partial_kernel(vel, mass, partial):
    """Per-block sums of m v over a grid-stride loop -> partial (3, blocks)."""
    sx = cuda.shared.array(SCAN_THREADS, float64)
    sy = cuda.shared.array(SCAN_THREADS, float64)
    sz = cuda.shared.array(SCAN_THREADS, float64)
    t = cuda.threadIdx.x
    px = 0.0
    py = 0.0
    pz = 0.0
    i = cuda.grid(1)
    stride = cuda.gridsize(1)
    while i < vel.shape[1]:
        px += mass[i] * vel[0, i]
        py += mass[i] * vel[1, i]
        pz += mass[i] * vel[2, i]
        i += stride
    sx[t] = px
    sy[t] = py
    sz[t] = pz
    cuda.syncthreads()
    half = SCAN_THREADS // 2
    while half > 0:  # a fixed tree: the sum does not depend on scheduling
        if t < half:
            sx[t] += sx[t + half]
            sy[t] += sy[t + half]
            sz[t] += sz[t + half]
        cuda.syncthreads()
        half //= 2
    if t == 0:
        partial[0, cuda.blockIdx.x] = sx[0]
        partial[1, cuda.blockIdx.x] = sy[0]
        partial[2, cuda.blockIdx.x] = sz[0]


_reduce_buffers: dict[str, object] = {}


def momentum_sum(vel, mass) -> np.ndarray:
    """(3,) sum of m v over a family on the device; only the per-block partial sums leave it.

    Deterministic (a fixed launch and a fixed reduction tree; the partials are added on the
    host in block order), so a hold-velocity run does not read the whole family back each step.
    """
    if vel.shape[1] == 0:
        return np.zeros(3)
    if "momentum" not in _reduce_buffers:
        _reduce_buffers["momentum"] = cuda.device_array((3, REDUCE_BLOCKS), dtype=np.float64)
    partial = _reduce_buffers["momentum"]
    blocks = min(REDUCE_BLOCKS, _blocks(vel.shape[1], SCAN_THREADS))
    _momentum_partial_kernel[blocks, SCAN_THREADS](vel, mass, partial)
    return partial.copy_to_host()[:, :blocks].sum(axis=1)


def max_speed_and_accel(vel, acc) -> tuple[float, float]:
    """(max |v| [m/s], max |a| [m/s^2]) over (3, n) device arrays; only 2 numbers leave the GPU."""
    if vel.shape[1] == 0:
        return 0.0, 0.0
    if "partial" not in _reduce_buffers:
        _reduce_buffers["partial"] = cuda.device_array((2, REDUCE_BLOCKS), dtype=np.float64)
        _reduce_buffers["result"] = cuda.device_array(2, dtype=np.float64)
    partial, result = _reduce_buffers["partial"], _reduce_buffers["result"]
    blocks = min(REDUCE_BLOCKS, _blocks(vel.shape[1], SCAN_THREADS))
    _max_norms_partial_kernel[blocks, SCAN_THREADS](vel, acc, partial)
    _max_norms_final_kernel[1, SCAN_THREADS](partial, blocks, result)
    host = result.copy_to_host()
    return float(host[0]), float(host[1])


@cuda.jit
def _interpolate_kernel(
    points, f_pos, f_rho, f_p, f_mass, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, pressure_out, volume_fraction_out,
):
    i = cuda.grid(1)
    if i < points.shape[1]:
        grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
        interpolation_row(
            i, grid, points, f_pos, f_rho, f_p, f_mass, f_cell_start, h, norm, pressure_out,
            volume_fraction_out)


def interpolate_fields(
    points, f_pos, f_rho, f_p, f_mass, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, pressure_out, volume_fraction_out,
) -> None:
    """Kernel interpolation at arbitrary points from the fluid.

    pressure_out = sum_f V_f p_f W / sum_f V_f W; volume_fraction_out = sum_f V_f W.

    Args:
        points: (3, np) sample points [m] (device array).
        pressure_out, volume_fraction_out: (np,) device outputs [Pa], [-].
    """
    n = points.shape[1]
    if n == 0:
        return
    r = _real(f_pos)
    _interpolate_kernel[_blocks(n), THREADS_PER_BLOCK](
        points, f_pos, f_rho, f_p, f_mass, f_cell_start,
        grid_lo, grid_inv_cell, grid_n, periodic, box_len, r(h), r(norm), pressure_out,
        volume_fraction_out,
    )


# ---- fluid forces on solid particles (coupling) --------------------------------------------------

@cuda.jit
def _solid_forces_kernel(
    s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_tag, min_tag, f_pos, f_vel, f_rho, f_p,
    f_mass, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, mu, alpha_av, c0, force,
):
    s = cuda.grid(1)
    if s < s_pos.shape[1]:
        grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
        solid_force_row(
            s, grid, s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_tag, min_tag, f_pos, f_vel,
            f_rho, f_p, f_mass, f_cell_start, h, norm, mu, alpha_av, c0, force)


def compute_solid_forces(
    s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_tag, min_tag, f_pos, f_vel, f_rho, f_p,
    f_mass, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, mu, alpha_av, c0, force,
) -> None:
    """Pressure, viscous and artificial-viscosity force of the fluid on every solid particle.

    Each pair term has the operands and order of ``compute_acceleration`` (momentum conserved).

    Args:
        s_pos, s_vel: (3, ns) solid positions [m], velocities [m/s].
        s_rho, s_p, s_volume: (ns,) solid density, pressure [Pa], volume [m^3].
        s_tag, min_tag: solids with s_tag < min_tag get force 0 (the CPU kernel's rule).
        f_pos, f_vel: (3, nf) fluid positions, velocities at the start of the step.
        f_rho, f_p, f_mass: (nf,) fluid density, pressure, mass.
        force: (3, ns) output [N].
    """
    n = s_pos.shape[1]
    if n == 0:
        return
    r = _real(f_pos)
    _solid_forces_kernel[_blocks(n), THREADS_PER_BLOCK](
        s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_tag, int(min_tag), f_pos, f_vel,
        f_rho, f_p, f_mass, f_cell_start,
        grid_lo, grid_inv_cell, grid_n, periodic, box_len, r(h), r(norm), r(mu), r(alpha_av),
        r(c0), force,
    )


@cuda.jit
def _correction_forces_kernel(
    s_pos, s_vel, s_volume, s_tag, min_tag, f_pos, f_vel_pred, f_mass, f_share, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, spacing, dt, force, mode,
):
    s = cuda.grid(1)
    if s < s_pos.shape[1]:
        grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
        correction_force_row(
            s, grid, s_pos, s_vel, s_volume, s_tag, min_tag, f_pos, f_vel_pred, f_mass, f_share,
            f_cell_start, h, norm, spacing, dt, force, mode)


def add_solid_correction_forces(
    s_pos, s_vel, s_volume, s_tag, min_tag, f_pos, f_vel_pred, f_mass, f_share, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, spacing, dt, force, mode,
) -> None:
    """Add the reaction of the velocity correction to the force on every solid particle.

    Args:
        s_tag, min_tag: solids with s_tag < min_tag are skipped.
        f_vel_pred: (3, nf) fluid velocities v' before the correction [m/s].
        f_share: (nf,) the cap factor each fluid particle applied (``apply_velocity_correction``).
        dt: the step [s]. force: (3, ns) accumulated [N].
        mode: as in ``apply_velocity_correction`` (the same pair change, opposite sign).
    """
    n = s_pos.shape[1]
    if n == 0:
        return
    r = _real(f_pos)
    _correction_forces_kernel[_blocks(n), THREADS_PER_BLOCK](
        s_pos, s_vel, s_volume, s_tag, int(min_tag), f_pos, f_vel_pred, f_mass, f_share,
        f_cell_start,
        grid_lo, grid_inv_cell, grid_n, periodic, box_len, r(h), r(norm), r(spacing), r(dt),
        force, int(mode),
    )


# ---- porous zones (sph_core.porous): Darcy-Forchheimer drag, implicit --------------------------


@cuda.jit
def _porous_drag_kernel(f_pos, f_vel, f_tag, zone_box, zone_profile, zone_vertices, zone_coef,
                        vertical, dt):
    i = cuda.grid(1)
    if i < f_pos.shape[1]:
        porous_drag_row(
            i, f_pos, f_vel, f_tag, zone_box, zone_profile, zone_vertices, zone_coef, vertical, dt)


def apply_porous_drag(f_pos, f_vel, f_tag, zone_box, zone_profile, zone_vertices, zone_coef,
                      vertical, dt) -> None:
    """Implicit Darcy-Forchheimer drag in porous zones (``sph_core.backends.cpu``)."""
    n = f_pos.shape[1]
    if n:
        _porous_drag_kernel[_blocks(n), THREADS_PER_BLOCK](
            f_pos, f_vel, f_tag, zone_box, zone_profile, zone_vertices, zone_coef,
            int(vertical), _real(f_vel)(dt))
