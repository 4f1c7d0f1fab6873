"""CPU backend: numba ``prange`` loop shells over cell-sorted particles, gather form.

Every kernel runs ``for i in prange(n): kernel_rows.<kernel>_row(i, ...)``, the function the CUDA
backend runs in its thread i, compiled here with ``numba.njit(inline="always")`` and this
backend's neighbour walk ``neighbour_sum`` (below), so the physics is written once. Each thread
writes only the particles it owns and sums its neighbours in cell order, so results are bitwise
identical for any thread count. Positions are (3, n) arrays (structure of arrays: row k is
coordinate k); 2-D runs keep z = 0 and one cell layer in z.

Grid arguments shared by all kernels:
    grid_lo (3,) [m]: lower corner of the cell grid.
    grid_inv_cell (3,) [1/m]: inverse cell size (cell size >= 2h / SUPPORT_CELLS).
    grid_n (3,) int64: number of cells per axis (1 in z for 2-D).
    periodic (3,) int64: 1 where the axis is periodic (then grid spans exactly the period).
    box_len (3,) [m]: period length per axis (used for the minimum image).
"""

import numba
import numpy as np
from numba import njit, prange

from particles import cpu as particle_grid
from sph_core.backends import kernel_rows
from sph_core.kernel_math import SUPPORT_CELLS

_jit_inline = njit(inline="always", cache=True)

#: floating-point licences of the kernels (issue 15): a division by a loop invariant may become a
#: multiplication by its reciprocal hoisted out of the neighbour loop ("arcp": the kernel's r / h
#: and / h^2, the p_a / rho_a^2 of the particle itself), a * b + c may be one fused multiply-add
#: ("contract"), and the sign of a zero may be ignored ("nsz"). Each changes a result by an ulp or
#: two at most; none reorders a sum ("reassoc" would let the compiler vectorise the neighbour
#: sums in an order that could depend on memory alignment), so every particle still sums its
#: neighbours in cell order and the results stay bitwise the same for any thread count. The
#: functions inlined into a kernel take its flags. Measured on spheric-2 at dx = 0.02 m, one
#: thread: momentum 183 -> 144 ms, continuity 149 -> 120 ms per pass (BENCHMARKS.md).
FASTMATH = {"arcp", "contract", "nsz"}
cell_coordinate = particle_grid.cell_coordinate


@_jit_inline
def particle_runs(cell_start, row, x0, x1, x2, x3):
    """Particle index ranges [p0, p1) and [q0, q1) of the cell runs of one grid row."""
    return cell_start[row + x0], cell_start[row + x1], cell_start[row + x2], cell_start[row + x3]


# ---- pruning of the neighbour walk (issue 15) --------------------------------------------------
#
# Every pair pass walks the (2 S + 1)^dim cells around a particle's cell as rows of cells along y
# and z, each row one contiguous x-run of particles. The walk skips what the support cannot reach
# from the particle's position in its cell: a row whose nearest point is 2h or more away, and the
# cells at either end of a row's x-run beyond the support's chord there (in 3-D about 84 of the
# 125 cells remain, the candidates per neighbour fall from 3.7 to 2.5). The periodic minimum image
# is one offset per run instead of a test per pair. The kept neighbours come in the same order as
# in the full walk, so every sum is the same to the bit.

#: relative slack of the pruning, in cells: a cell is kept when it lies within the support plus
#: this much (cells are assigned by floor((x - lo) / cell) in floating point)
PRUNE_SLACK = 1.0e-6


@_jit_inline
def axis_gap(x, lo, cell, c, d):
    """Distance [m] from coordinate x (in cell c) to the cell c + d along one axis, unwrapped.

    0 for d = 0; cell k spans [lo + k cell, lo + (k + 1) cell). The edge cells of a bounded axis
    also hold the particles beyond the grid (``cell_coord`` clamps), which reach only outwards,
    so the gap is still a lower bound of the distance to every particle of the cell.
    """
    if d < 0:
        g = x - (lo + (c + d + 1) * cell) - PRUNE_SLACK * cell
    elif d > 0:
        g = (lo + (c + d) * cell) - x - PRUNE_SLACK * cell
    else:
        return 0.0
    return g if g > 0.0 else 0.0


@_jit_inline
def axis_row(x, c, d, n, periodic, lo, cell, length):
    """Row of cells at offset d along y or z: (index, squared gap [m^2], image offset [m]).

    The index is -1 outside a bounded grid; the image offset (-L past the upper seam of a periodic
    axis, +L past the lower one, else 0) is added to x_a - x_b of every pair in the row.
    """
    k = neighbour_cell(c, d, n, periodic)
    g = axis_gap(x, lo, cell, c, d)
    shift = 0.0
    if periodic:
        if c + d >= n:
            shift = -length
        elif c + d < 0:
            shift = length
    return k, g * g, shift


@_jit_inline
def x_gaps2(x, cx, lo, cell):
    """Squared gaps [m^2] from x to the cells cx - 2, cx - 1, cx + 1, cx + 2 along x (``axis_gap``),
    once per particle: each row's x-run is then trimmed without a square root."""
    gm2 = axis_gap(x, lo, cell, cx, -2)
    gm1 = axis_gap(x, lo, cell, cx, -1)
    gp1 = axis_gap(x, lo, cell, cx, 1)
    gp2 = axis_gap(x, lo, cell, cx, 2)
    return gm2 * gm2, gm1 * gm1, gp1 * gp1, gp2 * gp2


@_jit_inline
def x_reach_runs(cx, nx, periodic, length, room2, gm2, gm1, gp1, gp2):
    """The x-run of one row trimmed to the support's chord: (x0, x1, x2, x3, offset).

    Cells [x0, x1) and (across a periodic seam) [x2, x3) whose squared gap along x (``x_gaps2``)
    is below ``room2`` = (2h)^2 minus the row's squared gap in y and z; ``offset`` is the image
    offset of the second run (0 if empty).
    """
    dlo = -2 if gm2 < room2 else (-1 if gm1 < room2 else 0)
    dhi = 2 if gp2 < room2 else (1 if gp1 < room2 else 0)
    c0 = cx + dlo
    c1 = cx + dhi + 1
    if not periodic:
        return max(c0, 0), min(c1, nx), 0, 0, 0.0
    if c0 < 0:
        return 0, c1, nx + c0, nx, length
    if c1 > nx:
        return c0, nx, 0, c1 - nx, -length
    return c0, c1, 0, 0, 0.0


if SUPPORT_CELLS != 2:  # x_gaps2 / x_reach_runs spell out the offsets -2 .. 2
    raise ImportError("sph_core.backends.cpu: the pruned walk expects SUPPORT_CELLS = 2")


@_jit_inline
def x_cell_runs(cx, nx, periodic, reach):
    """Cells cx - reach .. cx + reach along x as two runs [x0, x1) and [x2, x3) (the full walk).

    Cells of one grid row are contiguous in the cell-sorted arrays, so the x neighbours of a cell
    are one or (across a periodic seam) two contiguous particle ranges.
    """
    lo = cx - reach
    hi = cx + reach + 1
    if not periodic:
        return max(lo, 0), min(hi, nx), 0, 0
    if lo < 0:
        return 0, hi, nx + lo, nx
    if hi > nx:
        return lo, nx, 0, hi - nx
    return lo, hi, 0, 0


@_jit_inline
def run_sum(acc, x, y, z, skip, oy, oz, ox2, cell_start, row, x0, x1, x2, x3, pos, pair, args,
            support2):
    """``acc`` folded with ``pair`` over the particles of one row's x-run [x0, x1) and its part
    [x2, x3) across a periodic seam (image offset ox2), those within the support but ``skip``."""
    p0, p1, q0, q1 = particle_runs(cell_start, row, x0, x1, x2, x3)
    for run in range(2):  # the x-run, then its part across a seam
        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
        for b in range(b0, b1):
            rx = (x - pos[0, b]) + ox
            ry = (y - pos[1, b]) + oy
            rz = (z - pos[2, b]) + oz
            r2 = rx * rx + ry * ry + rz * rz
            if r2 >= support2 or b == skip:
                continue
            acc = pair(acc, b, rx, ry, rz, r2, args)
    return acc


@_jit_inline
def neighbour_sum(acc, x, y, z, skip, grid, cell_start, pos, pair, args, cell_start2, pos2, pair2,
                  args2):
    """The pruned walk (the contract in ``kernel_rows``): row by row, the rows and the x-run
    ends the support cannot reach skipped, the periodic image one offset per row."""
    (nx, ny, nz, per_x, per_y, per_z, len_x, len_y, len_z, lo_x, lo_y, lo_z, inv_x, inv_y, inv_z,
     cell_x, cell_y, cell_z, support2) = grid
    cx = cell_coordinate(x, lo_x, inv_x, nx)
    cy = cell_coordinate(y, lo_y, inv_y, ny)
    cz = cell_coordinate(z, lo_z, inv_z, nz)
    gm2, gm1, gp1, gp2 = x_gaps2(x, cx, lo_x, cell_x)
    for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
        kz, gz2, oz = axis_row(z, cz, dz, nz, per_z, lo_z, cell_z, len_z)
        if kz < 0 or (nz == 1 and dz != 0) or gz2 >= support2:
            continue
        for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            ky, gy2, oy = axis_row(y, cy, dy, ny, per_y, lo_y, cell_y, len_y)
            if ky < 0 or gz2 + gy2 >= support2:
                continue
            row = (kz * ny + ky) * nx
            x0, x1, x2, x3, ox2 = x_reach_runs(cx, nx, per_x, len_x, support2 - gz2 - gy2,
                                               gm2, gm1, gp1, gp2)
            acc = run_sum(acc, x, y, z, skip, oy, oz, ox2, cell_start, row, x0, x1, x2, x3, pos,
                          pair, args, support2)
            if pair2 is not None:
                acc = run_sum(acc, x, y, z, -1, oy, oz, ox2, cell_start2, row, x0, x1, x2, x3,
                              pos2, pair2, args2, support2)
    return acc


@_jit_inline
def full_row_sum(acc, x, y, z, skip, cell_start, row, x0, x1, x2, x3, pos, pair, args, grid):
    """``acc`` folded with ``pair`` over the particles of one row's x-runs, the minimum image
    per pair (the full walk)."""
    per_x, per_y, per_z, len_x, len_y, len_z = grid[3], grid[4], grid[5], grid[6], grid[7], grid[8]
    support2 = grid[18]
    p0, p1, q0, q1 = particle_runs(cell_start, row, x0, x1, x2, x3)
    for kk in range(p1 - p0 + q1 - q0):
        b = p0 + kk if kk < p1 - p0 else q0 + kk - (p1 - p0)
        rx = min_image(x - pos[0, b], len_x, per_x)
        ry = min_image(y - pos[1, b], len_y, per_y)
        rz = min_image(z - pos[2, b], len_z, per_z)
        r2 = rx * rx + ry * ry + rz * rz
        if r2 >= support2 or b == skip:
            continue
        acc = pair(acc, b, rx, ry, rz, r2, args)
    return acc


@_jit_inline
def block_sum(acc, x, y, z, skip, grid, sx, sy, sz, cell_start, pos, pair, args, cell_start2, pos2,
              pair2, args2):
    """Every cell within sx, sy, sz cells of the particle's along x, y, z, the minimum image per
    pair (``neighbour_sum_full`` with S = SUPPORT_CELLS on every axis)."""
    nx, ny, nz, per_x, per_y, per_z = grid[0], grid[1], grid[2], grid[3], grid[4], grid[5]
    cx = cell_coordinate(x, grid[9], grid[12], nx)
    cy = cell_coordinate(y, grid[10], grid[13], ny)
    cz = cell_coordinate(z, grid[11], grid[14], nz)
    for dz in range(-sz, sz + 1):
        kz = neighbour_cell(cz, dz, nz, per_z)
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-sy, sy + 1):
            ky = neighbour_cell(cy, dy, ny, per_y)
            if ky < 0:
                continue
            row = (kz * ny + ky) * nx
            x0, x1, x2, x3 = x_cell_runs(cx, nx, per_x, sx)
            acc = full_row_sum(acc, x, y, z, skip, cell_start, row, x0, x1, x2, x3, pos, pair,
                               args, grid)
            if pair2 is not None:
                acc = full_row_sum(acc, x, y, z, -1, cell_start2, row, x0, x1, x2, x3, pos2, pair2,
                                   args2, grid)
    return acc


@_jit_inline
def neighbour_sum_full(acc, x, y, z, skip, grid, cell_start, pos, pair, args, cell_start2, pos2,
                       pair2, args2):
    """The full walk (the contract in ``kernel_rows``): every cell of the (2 S + 1)^dim block,
    the minimum image per pair, so it needs no cell list of the current positions."""
    return block_sum(acc, x, y, z, skip, grid, SUPPORT_CELLS, SUPPORT_CELLS, SUPPORT_CELLS,
                     cell_start, pos, pair, args, cell_start2, pos2, pair2, args2)


@_jit_inline
def neighbour_sum_within(acc, x, y, z, skip, grid, reach, cell_start, pos, pair, args,
                         cell_start2, pos2, pair2, args2):
    """The full walk over the cells that hold every particle within ``reach`` [m] (the contract in
    ``kernel_rows``)."""
    return block_sum(acc, x, y, z, skip, grid, reach_cells(reach, grid[12]),
                     reach_cells(reach, grid[13]), reach_cells(reach, grid[14]),
                     cell_start, pos, pair, args, cell_start2, pos2, pair2, args2)


reach_cells = _jit_inline(kernel_rows.reach_cells)
_rows = kernel_rows.compile_rows(_jit_inline, neighbour_sum, neighbour_sum_full,
                                 neighbour_sum_within)
(neighbour_cell, min_image, walk_grid, pressure_row, solid_pressure_row, acceleration_row,
 density_rate_row, kick_row, velocity_correction_row, drift_row, shifting_row, shift_row,
 shepard_row, interpolation_row, solid_force_row, correction_force_row, porous_drag_row,
 shift_correction_row, shift_correction_apply_row, count_neighbours_row) = (
    _rows[name] for name in kernel_rows.BACKEND_NAMES)


# The cell sort and the gathers are the particle-grid primitives of ``particles.cpu`` (shared with
# the DEM stage; positions by column, cells x fastest).
compute_cell_ids = particle_grid.compute_cell_ids
gather_rows = particle_grid.gather_rows
gather_values = particle_grid.gather_values
gather_ids = particle_grid.gather_ids
copy_into = particle_grid.copy_into
same_ints = particle_grid.same_ints


#: integer type of ``CellList.cell_start``: int32 (n_cells + 1 offsets of at most 2**31 particles;
#: the grid of cells of h has about twice as many cells as particles, so int64 offsets would be
#: the largest array after the particle fields)
CELL_START_DTYPE = np.int32


@njit(cache=True)
def counting_sort(cell_id, n_cells, order, cell_start):
    """Stable counting sort by cell: ``order`` lists particles cell by cell.

    Args:
        cell_id: (n,) int64 cell of each particle.
        n_cells: number of cells.
        order: (n,) int64 output permutation (new position -> old index).
        cell_start: (n_cells + 1,) ``CELL_START_DTYPE`` output; cell c holds sorted slots
            cell_start[c] .. cell_start[c+1]-1.
    """
    particle_grid.counting_sort_in_place(cell_id, cell_start[: n_cells + 1], order)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def compute_pressure(rho, rho0, b_tait, p):
    """Tait pressure of every fluid particle: rho (n,) [kg/m^3] -> p (n,) [Pa]."""
    for i in prange(rho.shape[0]):
        pressure_row(i, rho, rho0, b_tait, p)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def compute_solid_pressure(
    s_pos, s_vel, s_acc, f_pos, f_vel, f_rho, f_p, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, gravity, rho0, b_tait, no_slip, s_p, s_rho, s_vel_visc,
):
    """Pressure and density of solid particles extrapolated from the fluid (Adami et al. 2012).

    p_s = [sum_f p_f W_sf + (g - a_s) . sum_f rho_f r_sf W_sf] / sum_f W_sf, clipped at 0 so that
    solids never pull fluid (no wall adhesion of splashes); rho_s from the inverse Tait EOS.

    Args:
        s_pos, s_acc: (3, ns) solid positions [m] and accelerations [m/s^2].
        f_pos, f_rho, f_p: fluid positions (3, nf) [m], densities [kg/m^3], pressures [Pa].
        f_cell_start: (n_cells + 1,) fluid cell offsets.
        gravity: (3,) [m/s^2].
        s_p, s_rho: (ns,) outputs [Pa], [kg/m^3].
    """
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for s in prange(s_pos.shape[1]):
        solid_pressure_row(
            s, grid, s_pos, s_vel, s_acc, f_pos, f_vel, f_rho, f_p, f_cell_start, h, norm, gravity,
            rho0, b_tait, no_slip, s_p, s_rho, s_vel_visc)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def compute_acceleration(
    f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
    s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, mu, alpha_av, alpha_solid, c0, gravity, acc,
):
    """Momentum rate of every fluid particle (WCSPH, DESIGN.md section 2).

    dv_a/dt = g - sum_b m_b (p_a/rho_a^2 + p_b/rho_b^2) grad_a W_ab
              + sum_b m_b (mu_a + mu_b) (r_ab . grad_a W_ab) v_ab / (rho_a rho_b (r^2 + 0.01 h^2))
    over fluid and solid neighbours; a solid neighbour has mass rho_s V_s, its extrapolated
    pressure and density, and velocity v_s.

    Args:
        f_pos, f_vel: (3, nf) fluid positions [m], velocities [m/s].
        f_rho, f_p, f_mass: (nf,) density [kg/m^3], pressure [Pa], mass [kg].
        f_tag: (nf,) fluid tags; a slot with tag != 0 (a mirror ghost) is skipped.
        f_cell_start, s_cell_start: (n_cells + 1,) cell offsets of fluid and solid particles.
        s_pos, s_vel: (3, ns) solid positions [m] and velocities [m/s].
        s_rho, s_p, s_volume: (ns,) solid density, pressure, volume [m^3].
        h: smoothing length [m]; norm: kernel normalisation; mu: dynamic viscosity [Pa s].
        alpha_av: Monaghan artificial-viscosity coefficient (0 = off); c0: sound speed [m/s].
        alpha_solid: the coefficient on fluid-solid pairs (alpha_av, or 0 without the term
            there; ``SphParameters.solid_artificial_viscosity``).
        gravity: (3,) [m/s^2].
        acc: (3, nf) output [m/s^2].

    References:
        Monaghan (1994), doi:10.1006/jcph.1994.1034; Morris et al. (1997),
        doi:10.1006/jcph.1997.5776.
    """
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for a in prange(f_pos.shape[1]):
        acceleration_row(
            a, grid, f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start, s_pos, s_vel,
            s_vel_visc, s_rho, s_p, s_volume, s_cell_start, h, norm, mu, alpha_av, alpha_solid, c0,
            gravity, acc)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def compute_density_rate(
    f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
    s_pos, s_vel, s_rho, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, delta_coeff, hydrostatic, rho0, b_tait, gravity, drho_dt,
):
    """Continuity rate of every fluid particle, from the corrected velocities v^(n+1).

    drho_a/dt = sum_b m_b v_ab . grad_a W_ab  (fluid and solid neighbours; solids move with v_s)
                + delta h c0 sum_b V_b psi_ab r_ab . grad_a W_ab / (r^2 + 0.01 h^2)
    with psi_ab = 2 (rho_a - rho_b) (Molteni & Colagrossi 2009) or, with ``hydrostatic``,
    2 (rho_a - T(p_b + rho0 g . r_ab)) (the hydrostatic-consistent form after Fourtakas et al.
    2019, ``fluid_math.fourtakas_diffusion_factor``); fluid-fluid pairs only.
    Evaluating it after the velocity update makes the (velocity, density) pair a symplectic-Euler
    step; the forward-Euler pair is unconditionally unstable for the acoustic waves of WCSPH.

    Args:
        f_pos, f_vel: (3, nf) fluid positions [m], velocities [m/s].
        f_rho, f_p, f_mass: (nf,) density [kg/m^3], pressure [Pa] (Tait of f_rho), mass [kg].
        f_tag: (nf,) fluid tags; a slot with tag != 0 (a mirror ghost) is skipped.
        s_pos, s_vel, s_rho, s_volume: solid positions, velocities, densities, volumes.
        delta_coeff: delta * h * c0 [m^2/s], 0 disables density diffusion.
        hydrostatic: 1 for the hydrostatic-consistent form, 0 for Molteni-Colagrossi.
        rho0, b_tait: reference density [kg/m^3] and Tait stiffness [Pa].
        gravity: (3,) [m/s^2].
        drho_dt: (nf,) output [kg/(m^3 s)].

    References:
        Molteni & Colagrossi (2009), doi:10.1016/j.cpc.2008.12.004; Fourtakas et al. (2019),
        doi:10.1016/j.compfluid.2019.06.009.
    """
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for a in prange(f_pos.shape[1]):
        density_rate_row(
            a, grid, f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start, s_pos, s_vel, s_rho,
            s_volume, s_cell_start, h, norm, delta_coeff, hydrostatic, rho0, b_tait, gravity,
            drho_dt)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def kick_velocity(vel, acc, dt):
    """Predictor v' = v + a dt for (3, n) arrays."""
    for i in prange(vel.shape[1]):
        kick_row(i, vel, acc, dt)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def apply_velocity_correction(
    f_pos, f_vel, f_tag, s_pos, s_vel, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, spacing, share, mode,
):
    """Velocity-correction interaction of fluid with solid particles (Sakaguchi & Nishiura).

    v_f <- v'_f + sum_s alpha(r_fs) V_s W_fs (v_s - v'_f), i.e. F_fs dt with
    f_fs = alpha (v_s - v'_f)/dt. The summed weight is capped at 1 (full adoption of the solid
    velocity), and a fluid particle within dx/2 of a solid particle (inside its own volume) gets
    the full weight: its pair weights are divided by their sum, so it adopts the weighted solid
    velocity. (Without that, a particle lodged in a body's edge, summed weight 0.14, crept
    through the outer layer under the water's pressure: spheric2_convergence README.) The
    applied fraction of each pair, ``share[f]`` = scale of fluid particle f, lets the solid side
    apply exactly the opposite momentum.

    Args:
        f_pos, f_vel: (3, nf) fluid positions [m], predicted velocities [m/s] (updated in place).
        f_tag: (nf,) fluid tags; a slot with tag != 0 (a mirror ghost) is skipped.
        s_pos, s_vel, s_volume: solid positions (3, ns) [m], velocities (3, ns) [m/s], volumes [m^3].
        spacing: particle spacing [m] (scale of alpha).
        share: (nf,) output, the factor applied to every pair weight of fluid particle f.
        mode: which part of v_s - v'_f is adopted (``fluid_math.correction_pair_velocity``).
    """
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for a in prange(f_pos.shape[1]):
        velocity_correction_row(
            a, grid, f_pos, f_vel, f_tag, s_pos, s_vel, s_volume, s_cell_start, h, norm, spacing,
            share, mode)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def drift(pos, vel, rho, drho_dt, dt, grid_lo, box_len, periodic):
    """rho += drho/dt dt, x += v dt, then wrap periodic axes into [lo, lo + L)."""
    for i in prange(pos.shape[1]):
        drift_row(i, pos, vel, rho, drho_dt, dt, grid_lo, box_len, periodic)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def compute_shifting(
    f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, w_dx, dim, coeff, max_shift,
    shift,
):
    """Particle-shifting displacement of every fluid particle (delta-plus-SPH, Sun et al. 2017).

    shift_a = -coeff sum_b V_b [1 + R (W_ab/W(dx))^n] grad_a W_ab over fluid and solid
    neighbours (solids fill the space behind a wall, so a wall is not a free surface), tangential
    only where div r_a = -sum_b V_b r_ab . grad_a W_ab is below 0.95 dim (a kernel cut by the free
    surface; ``fluid_math.shift_displacement``).

    Args:
        f_pos, f_rho, f_mass: fluid positions (3, nf) [m], densities [kg/m^3], masses [kg].
        f_tag: (nf,) fluid tags; a mirror ghost (tag != 0) gets shift 0.
        s_pos, s_volume: solid positions (3, ns) [m], volumes (ns,) [m^3].
        w_dx: kernel value at the particle spacing [1/m^dim]; dim: 2 or 3.
        coeff: A h U dt [m^2]; max_shift: cap per particle [m].
        shift: (3, nf) output [m].

    References:
        Sun et al. (2017), doi:10.1016/j.cma.2016.12.024; Lind et al. (2012),
        doi:10.1016/j.jcp.2011.10.027.
    """
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for a in prange(f_pos.shape[1]):
        shifting_row(
            a, grid, f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_volume, s_cell_start, h,
            norm, w_dx, dim, coeff, max_shift, shift)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def apply_shift(pos, shift, grid_lo, box_len, periodic):
    """x += shift for (3, n) arrays, then wrap periodic axes into [lo, lo + L)."""
    for i in prange(pos.shape[1]):
        shift_row(i, pos, shift, grid_lo, box_len, periodic)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def compute_shift_correction(
    f_pos, f_vel, f_rho, f_mass, f_tag, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, shift, d_rho, d_vel,
):
    """Density and velocity of every shifted fluid particle re-interpolated onto its shift.

    d_f_a = sum_b V_b fw (r_ab . shift_a) (f_b - f_a) over fluid neighbours, for f = rho and the
    three velocity components (``fluid_math.shift_taylor_weight``); positions before the shift.

    Args:
        f_pos, f_vel, f_rho, f_mass: fluid positions (3, nf) [m], velocities (3, nf) [m/s],
            densities [kg/m^3], masses [kg]; f_tag: (nf,) tags (a mirror ghost gets 0).
        shift: (3, nf) the step's shift [m].
        d_rho: (nf,) output [kg/m^3]; d_vel: (3, nf) output [m/s].

    References:
        Xu, Stansby & Laurence (2009), doi:10.1016/j.jcp.2009.05.032.
    """
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for a in prange(f_pos.shape[1]):
        shift_correction_row(a, grid, f_pos, f_vel, f_rho, f_mass, f_tag, f_cell_start, h, norm,
                             shift, d_rho, d_vel)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def apply_shift_correction(rho, vel, d_rho, d_vel):
    """rho += d_rho (n,), v += d_vel (3, n)."""
    for i in prange(rho.shape[0]):
        shift_correction_apply_row(i, rho, vel, d_rho, d_vel)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def shepard_density(
    f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_rho, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, rho_out,
):
    """Shepard re-initialisation rho_a = sum_b m_b W_ab / sum_b (m_b/rho_b) W_ab (fluid + solid).

    References:
        Colagrossi & Landrini (2003), J. Comput. Phys. 191, 448-475,
        doi:10.1016/S0021-9991(03)00324-3.
    """
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for a in prange(f_pos.shape[1]):
        shepard_row(
            a, grid, f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_rho, s_volume,
            s_cell_start, h, norm, rho_out)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def max_speed_and_accel(vel, acc):
    """(max |v| [m/s], max |a| [m/s^2]) over (3, n) arrays; max is order-independent."""
    vmax2 = 0.0
    amax2 = 0.0
    for i in prange(vel.shape[1]):
        v2 = vel[0, i] ** 2 + vel[1, i] ** 2 + vel[2, i] ** 2
        a2 = acc[0, i] ** 2 + acc[1, i] ** 2 + acc[2, i] ** 2
        vmax2 = max(vmax2, v2)
        amax2 = max(amax2, a2)
    return np.sqrt(vmax2), np.sqrt(amax2)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def interpolate_fields(
    points, f_pos, f_rho, f_p, f_mass, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, pressure_out, volume_fraction_out,
):
    """Kernel interpolation at arbitrary points from the fluid.

    pressure_out = sum_f V_f p_f W / sum_f V_f W (Shepard-normalised, so points on walls with half
    a kernel of fluid still read the local pressure); volume_fraction_out = sum_f V_f W (about 1 in
    the water, 0 outside, 1/2 at a free surface).

    Args:
        points: (3, np) sample points [m].
        pressure_out, volume_fraction_out: (np,) outputs [Pa], [-].
    """
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for i in prange(points.shape[1]):
        interpolation_row(
            i, grid, points, f_pos, f_rho, f_p, f_mass, f_cell_start, h, norm, pressure_out,
            volume_fraction_out)


def set_threads(n: int) -> None:
    """Set the number of numba worker threads (results do not depend on it)."""
    numba.set_num_threads(n)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def compute_solid_forces(
    s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_tag, min_tag, f_pos, f_vel, f_rho, f_p,
    f_mass, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, mu, alpha_av, c0, force,
):
    """Pressure, viscous and artificial-viscosity force of the fluid on every solid particle.

    Each fluid-solid pair term is evaluated with the same operands in the same order as in
    ``compute_acceleration``, so the force on the solid is bitwise the negative of the force on the
    fluid particle (momentum is conserved to round-off of the sums).

    Args:
        s_pos, s_vel: (3, ns) solid positions [m], velocities [m/s].
        s_rho, s_p, s_volume: (ns,) solid density, pressure [Pa], volume [m^3].
        s_tag: (ns,) body index of every solid particle (-1: fixed wall).
        min_tag: solids with s_tag < min_tag get force 0 without a neighbour walk (0: the
            walls' force is not wanted; -1: every solid).
        f_pos, f_vel: (3, nf) fluid positions, velocities at the start of the step.
        f_rho, f_p, f_mass: (nf,) fluid density, pressure, mass.
        force: (3, ns) output [N].
    """
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for s in prange(s_pos.shape[1]):
        solid_force_row(
            s, grid, s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_tag, min_tag, f_pos, f_vel,
            f_rho, f_p, f_mass, f_cell_start, h, norm, mu, alpha_av, c0, force)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def add_solid_correction_forces(
    s_pos, s_vel, s_volume, s_tag, min_tag, f_pos, f_vel_pred, f_mass, f_share, f_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, spacing, dt, force, mode,
):
    """Add the reaction of the velocity correction to the force on every solid particle.

    The fluid particle f gained momentum m_f share_f alpha V_s W (v_s - v'_f) from solid s; the
    solid receives the opposite impulse, divided by dt to give a force [N].

    Args:
        s_tag, min_tag: solids with s_tag < min_tag are skipped (``compute_solid_forces``).
        f_vel_pred: (3, nf) fluid velocities v' before the correction [m/s].
        f_share: (nf,) the cap factor each fluid particle applied (``apply_velocity_correction``).
        dt: the step [s]. force: (3, ns) accumulated [N].
        mode: as in ``apply_velocity_correction`` (the same pair change, opposite sign).
    """
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for s in prange(s_pos.shape[1]):
        correction_force_row(
            s, grid, s_pos, s_vel, s_volume, s_tag, min_tag, f_pos, f_vel_pred, f_mass, f_share,
            f_cell_start, h, norm, spacing, dt, force, mode)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def count_neighbours(f_pos, f_cell_start, s_pos, s_cell_start, grid_lo, grid_inv_cell, grid_n,
                     periodic, box_len, h, counts):
    """Diagnostic: number of fluid + solid neighbours within 2h of every fluid particle."""
    grid = walk_grid(grid_lo, grid_inv_cell, grid_n, periodic, box_len, h)
    for a in prange(f_pos.shape[1]):
        count_neighbours_row(a, grid, f_pos, f_cell_start, s_pos, s_cell_start, counts)


# ---- array management: the CUDA backend has the same names and returns device arrays ----------

to_device = particle_grid.to_device
to_host = particle_grid.to_host
zeros = particle_grid.zeros
copy = particle_grid.copy


def empty(shape, dtype=np.float64) -> np.ndarray:
    """An uninitialised array."""
    return np.empty(shape, dtype=dtype)


def empty_like(array: np.ndarray) -> np.ndarray:
    """An uninitialised array of the shape and dtype of ``array``."""
    return np.empty_like(array)


def momentum_sum(velocity: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """(3,) sum of m v over a family: velocity (3, n) [m/s], mass (n,) [kg] -> [kg m/s]."""
    return (velocity * mass).sum(axis=1)


def synchronize() -> None:
    """Nothing to wait for on the CPU (kernels return when done)."""


# ---- porous zones (sph_core.porous): Darcy-Forchheimer drag, implicit --------------------------


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def apply_porous_drag(f_pos, f_vel, f_tag, zone_box, zone_profile, zone_vertices, zone_coef,
                      vertical, dt):
    """Implicit Darcy-Forchheimer drag on the fluid particles inside porous zones.

    Membership is evaluated from the positions at every call (particles move in and out).

    Args:
        f_pos, f_vel: (3, nf) fluid positions [m] and velocities [m/s] (updated in place).
        f_tag: (nf,) fluid tags; a slot with tag != 0 (a mirror ghost) is skipped.
        zone_box, zone_profile, zone_vertices: zone geometry (``fluid_math.porous_zone_index``).
        zone_coef: (nz, 2) drag coefficients a [1/s] and b [1/m] per zone.
        vertical: index of the vertical axis (1 in 2-D, 2 in 3-D); dt: time step [s].
    """
    for i in prange(f_pos.shape[1]):
        porous_drag_row(
            i, f_pos, f_vel, f_tag, zone_box, zone_profile, zone_vertices, zone_coef, vertical, dt)
