"""CPU backend: numba ``prange`` loop shells over cell-sorted particles, gather form.

Every interaction kernel loops over the particles it updates in parallel; each thread writes only
the particles it owns and sums its neighbours in cell order, so results are bitwise identical for
any thread count. Positions are (3, n) arrays (structure of arrays: row k is coordinate k); 2-D runs
keep z = 0 and one cell layer in z.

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

from particles import cpu as grid
from sph_core import fluid_math, kernel_math
from sph_core.backends import compile_composite
from sph_core.kernel_math import SUPPORT_CELLS

_jit_inline = njit(inline="always", cache=True)
kernel_w = _jit_inline(kernel_math.wendland_c2)
kernel_dw_dr_over_r = _jit_inline(kernel_math.wendland_c2_dw_dr_over_r)
tait_pressure = _jit_inline(fluid_math.tait_pressure)
tait_density = _jit_inline(fluid_math.tait_density)
pressure_pair_factor = _jit_inline(fluid_math.pressure_pair_factor)
morris_viscous_factor = _jit_inline(fluid_math.morris_viscous_factor)
delta_sph_factor = _jit_inline(fluid_math.delta_sph_factor)
monaghan_viscous_factor = _jit_inline(fluid_math.monaghan_viscous_factor)
solid_contact_weight = _jit_inline(fluid_math.solid_contact_weight)
correction_pair_velocity = _jit_inline(fluid_math.correction_pair_velocity)
hydrostatic_density = compile_composite(fluid_math.hydrostatic_density, _jit_inline,
                                        {"tait_density": tait_density})
fourtakas_diffusion_factor = compile_composite(fluid_math.fourtakas_diffusion_factor, _jit_inline,
                                               {"hydrostatic_density": hydrostatic_density})
shifting_pair_weight = _jit_inline(fluid_math.shifting_pair_weight)
shift_displacement = _jit_inline(fluid_math.shift_displacement)
pair_acceleration = compile_composite(fluid_math.pair_acceleration, _jit_inline, {
    "pressure_pair_factor": pressure_pair_factor,
    "monaghan_viscous_factor": monaghan_viscous_factor,
    "morris_viscous_factor": morris_viscous_factor,
})


@_jit_inline
def cell_coord(x, lo, inv, n):
    c = int(np.floor((x - lo) * inv))
    if c < 0:
        return 0
    if c >= n:
        return n - 1
    return c


@_jit_inline
def neighbour_cell(c, d, n, periodic):
    """Cell index c + d along one axis, wrapped when periodic, -1 when outside the grid."""
    k = c + d
    if k < 0:
        return k + n if periodic else -1
    if k >= n:
        return k - n if periodic else -1
    return k


@_jit_inline
def x_cell_runs(cx, nx, periodic):
    """Cells cx - R .. cx + R along x (R = SUPPORT_CELLS) as two runs [x0, x1) and [x2, x3).

    Cells of one grid row are contiguous in the cell-sorted arrays, so the x neighbours of a cell
    are one or (across a periodic seam) two contiguous particle ranges.
    """
    lo = cx - SUPPORT_CELLS
    hi = cx + SUPPORT_CELLS + 1
    if not periodic:
        return max(lo, 0), min(hi, nx), 0, 0
    if lo < 0:
        return 0, hi, nx + lo, nx
    if hi > nx:
        return lo, nx, 0, hi - nx
    return lo, hi, 0, 0


@_jit_inline
def particle_runs(cell_start, row, x0, x1, x2, x3):
    """Particle index ranges [p0, p1) and [q0, q1) of the cell runs of one grid row."""
    return cell_start[row + x0], cell_start[row + x1], cell_start[row + x2], cell_start[row + x3]


@_jit_inline
def min_image(d, length, periodic):
    if periodic:
        if d > 0.5 * length:
            return d - length
        if d < -0.5 * length:
            return d + length
    return d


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


# The cell sort and the gathers are the particle-grid primitives of ``particles.cpu`` (shared with
# the DEM stage; positions by column, cells x fastest as ``cell_coord`` here).
compute_cell_ids = grid.compute_cell_ids
gather_rows = grid.gather_rows
gather_values = grid.gather_values
gather_ids = grid.gather_ids
same_ints = grid.same_ints


@njit(cache=True)
def counting_sort(cell_id, n_cells, order, cell_start):
    """Stable counting sort by cell: ``order`` lists particles cell by cell.

    Args:
        cell_id: (n,) int64 cell of each particle.
        n_cells: number of cells.
        order: (n,) int64 output permutation (new position -> old index).
        cell_start: (n_cells + 1,) int64 output; cell c holds sorted slots
            cell_start[c] .. cell_start[c+1]-1.
    """
    grid.counting_sort(cell_id, cell_start[: n_cells + 1], np.empty(n_cells, np.int64), order)


@njit(parallel=True, cache=True)
def compute_pressure(rho, rho0, b_tait, p):
    """Tait pressure of every fluid particle: rho (n,) [kg/m^3] -> p (n,) [Pa]."""
    for i in prange(rho.shape[0]):
        p[i] = tait_pressure(rho[i], rho0, b_tait)


@njit(parallel=True, cache=True)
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
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    # loop-invariant grid flags as locals, so the candidate loop does not reload them
    per_x, per_y, per_z = periodic[0], periodic[1], periodic[2]
    len_x, len_y, len_z = box_len[0], box_len[1], box_len[2]
    for s in prange(s_pos.shape[1]):
        xs, ys, zs = s_pos[0, s], s_pos[1, s], s_pos[2, s]
        cx = cell_coord(xs, grid_lo[0], grid_inv_cell[0], nx)
        cy = cell_coord(ys, grid_lo[1], grid_inv_cell[1], ny)
        cz = cell_coord(zs, grid_lo[2], grid_inv_cell[2], nz)
        sum_w = 0.0
        sum_pw = 0.0
        sum_rx = 0.0
        sum_ry = 0.0
        sum_rz = 0.0
        sum_vx = 0.0
        sum_vy = 0.0
        sum_vz = 0.0
        for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            kz = neighbour_cell(cz, dz, nz, per_z)
            if kz < 0 or (nz == 1 and dz != 0):
                continue
            for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                ky = neighbour_cell(cy, dy, ny, per_y)
                if ky < 0:
                    continue
                row = (kz * ny + ky) * nx
                x0, x1, x2, x3 = x_cell_runs(cx, nx, per_x)
                if x1 > x0:  # always true; keeps the loop bodies at one depth
                    p0, p1, q0, q1 = particle_runs(f_cell_start, row, x0, x1, x2, x3)
                    for kk in range(p1 - p0 + q1 - q0):
                        f = p0 + kk if kk < p1 - p0 else q0 + kk - (p1 - p0)
                        rx = min_image(xs - f_pos[0, f], len_x, per_x)
                        ry = min_image(ys - f_pos[1, f], len_y, per_y)
                        rz = min_image(zs - f_pos[2, f], len_z, per_z)
                        r2 = rx * rx + ry * ry + rz * rz
                        if r2 >= support2:
                            continue
                        w = kernel_w(np.sqrt(r2), h, norm)
                        sum_w += w
                        sum_pw += f_p[f] * w
                        rw = f_rho[f] * w
                        sum_rx += rw * rx
                        sum_ry += rw * ry
                        sum_rz += rw * rz
                        sum_vx += f_vel[0, f] * w
                        sum_vy += f_vel[1, f] * w
                        sum_vz += f_vel[2, f] * w
        p = 0.0
        if sum_w > 0.0:
            p = (
                sum_pw
                + (gravity[0] - s_acc[0, s]) * sum_rx
                + (gravity[1] - s_acc[1, s]) * sum_ry
                + (gravity[2] - s_acc[2, s]) * sum_rz
            ) / sum_w
            if p < 0.0:
                p = 0.0
        s_p[s] = p
        s_rho[s] = tait_density(p, rho0, b_tait)
        # Adami et al. (2012) no-slip: the viscous term sees the wall moving at 2 v_s - v~_s,
        # v~_s the fluid velocity smoothed onto the solid particle
        if no_slip != 0 and sum_w > 0.0:
            s_vel_visc[0, s] = 2.0 * s_vel[0, s] - sum_vx / sum_w
            s_vel_visc[1, s] = 2.0 * s_vel[1, s] - sum_vy / sum_w
            s_vel_visc[2, s] = 2.0 * s_vel[2, s] - sum_vz / sum_w
        else:
            s_vel_visc[0, s] = s_vel[0, s]
            s_vel_visc[1, s] = s_vel[1, s]
            s_vel_visc[2, s] = s_vel[2, s]


@njit(parallel=True, cache=True)
def compute_acceleration(
    f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
    s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, mu, alpha_av, c0, gravity, acc,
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
        gravity: (3,) [m/s^2].
        acc: (3, nf) output [m/s^2].

    References:
        Monaghan (1994), doi:10.1006/jcph.1994.1034; Morris et al. (1997),
        doi:10.1006/jcph.1997.5776.
    """
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    # loop-invariant grid flags as locals, so the candidate loop does not reload them
    per_x, per_y, per_z = periodic[0], periodic[1], periodic[2]
    len_x, len_y, len_z = box_len[0], box_len[1], box_len[2]
    lo_x, lo_y, lo_z = grid_lo[0], grid_lo[1], grid_lo[2]
    cell_x, cell_y, cell_z = (1.0 / grid_inv_cell[0], 1.0 / grid_inv_cell[1],
                              1.0 / grid_inv_cell[2])
    for a in prange(f_pos.shape[1]):
        if f_tag[a] != 0:
            continue  # a mirror ghost: sph_core.mirror copies its state from its partner
        xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
        vxa, vya, vza = f_vel[0, a], f_vel[1, a], f_vel[2, a]
        rho_a = f_rho[a]
        p_a = f_p[a]
        cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
        cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
        cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
        gm2, gm1, gp1, gp2 = x_gaps2(xa, cx, lo_x, cell_x)
        ax = 0.0
        ay = 0.0
        az = 0.0
        for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            kz, gz2, oz = axis_row(za, cz, dz, nz, per_z, lo_z, cell_z, len_z)
            if kz < 0 or (nz == 1 and dz != 0) or gz2 >= support2:
                continue
            for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                ky, gy2, oy = axis_row(ya, cy, dy, ny, per_y, lo_y, cell_y, len_y)
                if ky < 0 or gz2 + gy2 >= support2:
                    continue
                row = (kz * ny + ky) * nx
                x0, x1, x2, x3, ox2 = x_reach_runs(cx, nx, per_x, len_x, support2 - gz2 - gy2,
                                                      gm2, gm1, gp1, gp2)
                if x1 > x0:  # always true; keeps the loop bodies at one depth
                    p0, p1, q0, q1 = particle_runs(f_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for b in range(b0, b1):
                            rx = (xa - f_pos[0, b]) + ox
                            ry = (ya - f_pos[1, b]) + oy
                            rz = (za - f_pos[2, b]) + oz
                            r2 = rx * rx + ry * ry + rz * rz
                            if r2 >= support2 or b == a:
                                continue
                            # grad_a W_ab = fw * r_ab; r_ab . grad_a W_ab = fw * r2
                            fw = kernel_dw_dr_over_r(np.sqrt(r2), h, norm)
                            vx = vxa - f_vel[0, b]
                            vy = vya - f_vel[1, b]
                            vz = vza - f_vel[2, b]
                            dax, day, daz = pair_acceleration(
                                p_a, rho_a, f_p[b], f_rho[b], f_mass[b], rx, ry, rz, r2,
                                vx, vy, vz, vx, vy, vz, fw, h, mu, alpha_av, c0,
                            )
                            ax += dax
                            ay += day
                            az += daz
                    p0, p1, q0, q1 = particle_runs(s_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for s in range(b0, b1):
                            rx = (xa - s_pos[0, s]) + ox
                            ry = (ya - s_pos[1, s]) + oy
                            rz = (za - s_pos[2, s]) + oz
                            r2 = rx * rx + ry * ry + rz * rz
                            if r2 >= support2:
                                continue
                            fw = kernel_dw_dr_over_r(np.sqrt(r2), h, norm)
                            rho_s = s_rho[s]
                            dax, day, daz = pair_acceleration(
                                p_a, rho_a, s_p[s], rho_s, rho_s * s_volume[s], rx, ry, rz, r2,
                                vxa - s_vel[0, s], vya - s_vel[1, s], vza - s_vel[2, s],
                                vxa - s_vel_visc[0, s], vya - s_vel_visc[1, s],
                                vza - s_vel_visc[2, s], fw, h, mu, alpha_av, c0,
                            )
                            ax += dax
                            ay += day
                            az += daz
        acc[0, a] = ax + gravity[0]
        acc[1, a] = ay + gravity[1]
        acc[2, a] = az + gravity[2]


@njit(parallel=True, cache=True)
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
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    # loop-invariant grid flags as locals, so the candidate loop does not reload them
    per_x, per_y, per_z = periodic[0], periodic[1], periodic[2]
    len_x, len_y, len_z = box_len[0], box_len[1], box_len[2]
    lo_x, lo_y, lo_z = grid_lo[0], grid_lo[1], grid_lo[2]
    cell_x, cell_y, cell_z = (1.0 / grid_inv_cell[0], 1.0 / grid_inv_cell[1],
                              1.0 / grid_inv_cell[2])
    gx, gy, gz = gravity[0], gravity[1], gravity[2]
    for a in prange(f_pos.shape[1]):
        if f_tag[a] != 0:
            continue  # a mirror ghost: sph_core.mirror copies its state from its partner
        xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
        vxa, vya, vza = f_vel[0, a], f_vel[1, a], f_vel[2, a]
        rho_a = f_rho[a]
        cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
        cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
        cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
        gm2, gm1, gp1, gp2 = x_gaps2(xa, cx, lo_x, cell_x)
        drho = 0.0
        for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            kz, gz2, oz = axis_row(za, cz, dz, nz, per_z, lo_z, cell_z, len_z)
            if kz < 0 or (nz == 1 and dz != 0) or gz2 >= support2:
                continue
            for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                ky, gy2, oy = axis_row(ya, cy, dy, ny, per_y, lo_y, cell_y, len_y)
                if ky < 0 or gz2 + gy2 >= support2:
                    continue
                row = (kz * ny + ky) * nx
                x0, x1, x2, x3, ox2 = x_reach_runs(cx, nx, per_x, len_x, support2 - gz2 - gy2,
                                                      gm2, gm1, gp1, gp2)
                if x1 > x0:  # always true; keeps the loop bodies at one depth
                    p0, p1, q0, q1 = particle_runs(f_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for b in range(b0, b1):
                            rx = (xa - f_pos[0, b]) + ox
                            ry = (ya - f_pos[1, b]) + oy
                            rz = (za - f_pos[2, b]) + oz
                            r2 = rx * rx + ry * ry + rz * rz
                            if r2 >= support2 or b == a:
                                continue
                            fw = kernel_dw_dr_over_r(np.sqrt(r2), h, norm)
                            m_b = f_mass[b]
                            drho += m_b * fw * (
                                (vxa - f_vel[0, b]) * rx + (vya - f_vel[1, b]) * ry
                                + (vza - f_vel[2, b]) * rz
                            )
                            if delta_coeff != 0.0:
                                if hydrostatic != 0:
                                    psi = fourtakas_diffusion_factor(
                                        rho_a, f_rho[b], f_p[b], gx * rx + gy * ry + gz * rz, rho0,
                                        b_tait, r2, h,
                                    )
                                else:
                                    psi = delta_sph_factor(rho_a, f_rho[b], r2, h)
                                drho += delta_coeff * (m_b / f_rho[b]) * psi * fw * r2
                    p0, p1, q0, q1 = particle_runs(s_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for s in range(b0, b1):
                            rx = (xa - s_pos[0, s]) + ox
                            ry = (ya - s_pos[1, s]) + oy
                            rz = (za - s_pos[2, s]) + oz
                            r2 = rx * rx + ry * ry + rz * rz
                            if r2 >= support2:
                                continue
                            fw = kernel_dw_dr_over_r(np.sqrt(r2), h, norm)
                            m_s = s_rho[s] * s_volume[s]
                            drho += m_s * fw * (
                                (vxa - s_vel[0, s]) * rx + (vya - s_vel[1, s]) * ry
                                + (vza - s_vel[2, s]) * rz
                            )
        drho_dt[a] = drho


@njit(parallel=True, cache=True)
def kick_velocity(vel, acc, dt):
    """Predictor v' = v + a dt for (3, n) arrays."""
    for i in prange(vel.shape[1]):
        vel[0, i] += acc[0, i] * dt
        vel[1, i] += acc[1, i] * dt
        vel[2, i] += acc[2, i] * dt


@njit(parallel=True, cache=True)
def apply_velocity_correction(
    f_pos, f_vel, f_tag, s_pos, s_vel, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, spacing, share, mode,
):
    """Velocity-correction interaction of fluid with solid particles (Sakaguchi & Nishiura).

    v_f <- v'_f + sum_s alpha(r_fs) V_s W_fs (v_s - v'_f), i.e. F_fs dt with
    f_fs = alpha (v_s - v'_f)/dt. The summed weight is capped at 1 (full adoption of the solid
    velocity); the applied fraction of each pair, ``share[f]`` = scale of fluid particle f, lets the
    solid side apply exactly the opposite momentum.

    Args:
        f_pos, f_vel: (3, nf) fluid positions [m], predicted velocities [m/s] (updated in place).
        f_tag: (nf,) fluid tags; a slot with tag != 0 (a mirror ghost) is skipped.
        s_pos, s_vel, s_volume: solid positions (3, ns) [m], velocities (3, ns) [m/s], volumes [m^3].
        spacing: particle spacing [m] (scale of alpha).
        share: (nf,) output, the factor applied to every pair weight of fluid particle f.
        mode: which part of v_s - v'_f is adopted (``fluid_math.correction_pair_velocity``).
    """
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    # loop-invariant grid flags as locals, so the candidate loop does not reload them
    per_x, per_y, per_z = periodic[0], periodic[1], periodic[2]
    len_x, len_y, len_z = box_len[0], box_len[1], box_len[2]
    for a in prange(f_pos.shape[1]):
        if f_tag[a] != 0:
            continue  # a mirror ghost: sph_core.mirror copies its state from its partner
        xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
        cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
        cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
        cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
        wsum = 0.0
        dvx = 0.0
        dvy = 0.0
        dvz = 0.0
        for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            kz = neighbour_cell(cz, dz, nz, per_z)
            if kz < 0 or (nz == 1 and dz != 0):
                continue
            for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                ky = neighbour_cell(cy, dy, ny, per_y)
                if ky < 0:
                    continue
                row = (kz * ny + ky) * nx
                x0, x1, x2, x3 = x_cell_runs(cx, nx, per_x)
                if x1 > x0:  # always true; keeps the loop bodies at one depth
                    p0, p1, q0, q1 = particle_runs(s_cell_start, row, x0, x1, x2, x3)
                    for kk in range(p1 - p0 + q1 - q0):
                        s = p0 + kk if kk < p1 - p0 else q0 + kk - (p1 - p0)
                        rx = min_image(xa - s_pos[0, s], len_x, per_x)
                        ry = min_image(ya - s_pos[1, s], len_y, per_y)
                        rz = min_image(za - s_pos[2, s], len_z, per_z)
                        r2 = rx * rx + ry * ry + rz * rz
                        if r2 >= support2:
                            continue
                        r = np.sqrt(r2)
                        alpha = solid_contact_weight(r, spacing)
                        if alpha == 0.0:
                            continue
                        w = alpha * s_volume[s] * kernel_w(r, h, norm)
                        wsum += w
                        ex, ey, ez = correction_pair_velocity(
                            w, s_vel[0, s] - f_vel[0, a], s_vel[1, s] - f_vel[1, a],
                            s_vel[2, s] - f_vel[2, a], rx, ry, rz, r, mode)
                        dvx += ex
                        dvy += ey
                        dvz += ez
        scale = 1.0
        if wsum > 1.0:
            scale = 1.0 / wsum
        share[a] = scale
        f_vel[0, a] += scale * dvx
        f_vel[1, a] += scale * dvy
        f_vel[2, a] += scale * dvz


@njit(parallel=True, cache=True)
def drift(pos, vel, rho, drho_dt, dt, grid_lo, box_len, periodic):
    """rho += drho/dt dt, x += v dt, then wrap periodic axes into [lo, lo + L)."""
    for i in prange(pos.shape[1]):
        rho[i] += drho_dt[i] * dt
        for k in range(3):
            x = pos[k, i] + vel[k, i] * dt
            if periodic[k]:
                if x < grid_lo[k]:
                    x += box_len[k]
                elif x >= grid_lo[k] + box_len[k]:
                    x -= box_len[k]
            pos[k, i] = x


@njit(parallel=True, cache=True)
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
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    # loop-invariant grid flags as locals, so the candidate loop does not reload them
    per_x, per_y, per_z = periodic[0], periodic[1], periodic[2]
    len_x, len_y, len_z = box_len[0], box_len[1], box_len[2]
    lo_x, lo_y, lo_z = grid_lo[0], grid_lo[1], grid_lo[2]
    cell_x, cell_y, cell_z = (1.0 / grid_inv_cell[0], 1.0 / grid_inv_cell[1],
                              1.0 / grid_inv_cell[2])
    for a in prange(f_pos.shape[1]):
        if f_tag[a] != 0:
            shift[0, a] = 0.0  # a mirror ghost: sph_core.mirror copies its state from its partner
            shift[1, a] = 0.0
            shift[2, a] = 0.0
            continue
        xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
        cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
        cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
        cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
        gm2, gm1, gp1, gp2 = x_gaps2(xa, cx, lo_x, cell_x)
        sx = 0.0
        sy = 0.0
        sz = 0.0
        gx = 0.0
        gy = 0.0
        gz = 0.0
        div_r = 0.0
        for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            kz, gz2, oz = axis_row(za, cz, dz, nz, per_z, lo_z, cell_z, len_z)
            if kz < 0 or (nz == 1 and dz != 0) or gz2 >= support2:
                continue
            for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                ky, gy2, oy = axis_row(ya, cy, dy, ny, per_y, lo_y, cell_y, len_y)
                if ky < 0 or gz2 + gy2 >= support2:
                    continue
                row = (kz * ny + ky) * nx
                x0, x1, x2, x3, ox2 = x_reach_runs(cx, nx, per_x, len_x, support2 - gz2 - gy2,
                                                      gm2, gm1, gp1, gp2)
                if x1 > x0:  # always true; keeps the loop bodies at one depth
                    p0, p1, q0, q1 = particle_runs(f_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for b in range(b0, b1):
                            rx = (xa - f_pos[0, b]) + ox
                            ry = (ya - f_pos[1, b]) + oy
                            rz = (za - f_pos[2, b]) + oz
                            r2 = rx * rx + ry * ry + rz * rz
                            if r2 >= support2 or b == a:
                                continue
                            r = np.sqrt(r2)
                            vfw = f_mass[b] / f_rho[b] * kernel_dw_dr_over_r(r, h, norm)
                            vfs = vfw * shifting_pair_weight(kernel_w(r, h, norm), w_dx)
                            sx += vfs * rx
                            sy += vfs * ry
                            sz += vfs * rz
                            gx += vfw * rx
                            gy += vfw * ry
                            gz += vfw * rz
                            div_r -= vfw * r2
                    p0, p1, q0, q1 = particle_runs(s_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for s in range(b0, b1):
                            rx = (xa - s_pos[0, s]) + ox
                            ry = (ya - s_pos[1, s]) + oy
                            rz = (za - s_pos[2, s]) + oz
                            r2 = rx * rx + ry * ry + rz * rz
                            if r2 >= support2:
                                continue
                            r = np.sqrt(r2)
                            vfw = s_volume[s] * kernel_dw_dr_over_r(r, h, norm)
                            vfs = vfw * shifting_pair_weight(kernel_w(r, h, norm), w_dx)
                            sx += vfs * rx
                            sy += vfs * ry
                            sz += vfs * rz
                            gx += vfw * rx
                            gy += vfw * ry
                            gz += vfw * rz
                            div_r -= vfw * r2
        dxa, dya, dza = shift_displacement(sx, sy, sz, gx, gy, gz, div_r, dim, coeff, max_shift)
        shift[0, a] = dxa
        shift[1, a] = dya
        shift[2, a] = dza


@njit(parallel=True, cache=True)
def apply_shift(pos, shift, grid_lo, box_len, periodic):
    """x += shift for (3, n) arrays, then wrap periodic axes into [lo, lo + L)."""
    for i in prange(pos.shape[1]):
        for k in range(3):
            x = pos[k, i] + shift[k, i]
            if periodic[k]:
                if x < grid_lo[k]:
                    x += box_len[k]
                elif x >= grid_lo[k] + box_len[k]:
                    x -= box_len[k]
            pos[k, i] = x


@njit(parallel=True, cache=True)
def shepard_density(
    f_pos, f_rho, f_mass, f_tag, f_cell_start, s_pos, s_rho, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, rho_out,
):
    """Shepard re-initialisation rho_a = sum_b m_b W_ab / sum_b (m_b/rho_b) W_ab (fluid + solid).

    References:
        Colagrossi & Landrini (2003), J. Comput. Phys. 191, 448-475,
        doi:10.1016/S0021-9991(03)00324-3.
    """
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    # loop-invariant grid flags as locals, so the candidate loop does not reload them
    per_x, per_y, per_z = periodic[0], periodic[1], periodic[2]
    len_x, len_y, len_z = box_len[0], box_len[1], box_len[2]
    lo_x, lo_y, lo_z = grid_lo[0], grid_lo[1], grid_lo[2]
    cell_x, cell_y, cell_z = (1.0 / grid_inv_cell[0], 1.0 / grid_inv_cell[1],
                              1.0 / grid_inv_cell[2])
    for a in prange(f_pos.shape[1]):
        if f_tag[a] != 0:
            continue  # a mirror ghost: sph_core.mirror copies its state from its partner
        xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
        cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
        cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
        cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
        gm2, gm1, gp1, gp2 = x_gaps2(xa, cx, lo_x, cell_x)
        num = 0.0
        den = 0.0
        for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            kz, gz2, oz = axis_row(za, cz, dz, nz, per_z, lo_z, cell_z, len_z)
            if kz < 0 or (nz == 1 and dz != 0) or gz2 >= support2:
                continue
            for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                ky, gy2, oy = axis_row(ya, cy, dy, ny, per_y, lo_y, cell_y, len_y)
                if ky < 0 or gz2 + gy2 >= support2:
                    continue
                row = (kz * ny + ky) * nx
                x0, x1, x2, x3, ox2 = x_reach_runs(cx, nx, per_x, len_x, support2 - gz2 - gy2,
                                                      gm2, gm1, gp1, gp2)
                if x1 > x0:  # always true; keeps the loop bodies at one depth
                    p0, p1, q0, q1 = particle_runs(f_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for b in range(b0, b1):
                            rx = (xa - f_pos[0, b]) + ox
                            ry = (ya - f_pos[1, b]) + oy
                            rz = (za - f_pos[2, b]) + oz
                            r2 = rx * rx + ry * ry + rz * rz
                            if r2 >= support2:
                                continue
                            w = kernel_w(np.sqrt(r2), h, norm)
                            num += f_mass[b] * w
                            den += f_mass[b] / f_rho[b] * w
                    p0, p1, q0, q1 = particle_runs(s_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for s in range(b0, b1):
                            rx = (xa - s_pos[0, s]) + ox
                            ry = (ya - s_pos[1, s]) + oy
                            rz = (za - s_pos[2, s]) + oz
                            r2 = rx * rx + ry * ry + rz * rz
                            if r2 >= support2:
                                continue
                            w = kernel_w(np.sqrt(r2), h, norm)
                            num += s_rho[s] * s_volume[s] * w
                            den += s_volume[s] * w
        rho_out[a] = num / den if den > 0.0 else f_rho[a]


@njit(parallel=True, cache=True)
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


@njit(parallel=True, cache=True)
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
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    # loop-invariant grid flags as locals, so the candidate loop does not reload them
    per_x, per_y, per_z = periodic[0], periodic[1], periodic[2]
    len_x, len_y, len_z = box_len[0], box_len[1], box_len[2]
    lo_x, lo_y, lo_z = grid_lo[0], grid_lo[1], grid_lo[2]
    cell_x, cell_y, cell_z = (1.0 / grid_inv_cell[0], 1.0 / grid_inv_cell[1],
                              1.0 / grid_inv_cell[2])
    for i in prange(points.shape[1]):
        xa, ya, za = points[0, i], points[1, i], points[2, i]
        cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
        cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
        cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
        gm2, gm1, gp1, gp2 = x_gaps2(xa, cx, lo_x, cell_x)
        sw = 0.0
        spw = 0.0
        for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            kz, gz2, oz = axis_row(za, cz, dz, nz, per_z, lo_z, cell_z, len_z)
            if kz < 0 or (nz == 1 and dz != 0) or gz2 >= support2:
                continue
            for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                ky, gy2, oy = axis_row(ya, cy, dy, ny, per_y, lo_y, cell_y, len_y)
                if ky < 0 or gz2 + gy2 >= support2:
                    continue
                row = (kz * ny + ky) * nx
                x0, x1, x2, x3, ox2 = x_reach_runs(cx, nx, per_x, len_x, support2 - gz2 - gy2,
                                                      gm2, gm1, gp1, gp2)
                if x1 > x0:  # always true; keeps the loop bodies at one depth
                    p0, p1, q0, q1 = particle_runs(f_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for b in range(b0, b1):
                            rx = (xa - f_pos[0, b]) + ox
                            ry = (ya - f_pos[1, b]) + oy
                            rz = (za - f_pos[2, b]) + oz
                            r2 = rx * rx + ry * ry + rz * rz
                            if r2 >= support2:
                                continue
                            vw = f_mass[b] / f_rho[b] * kernel_w(np.sqrt(r2), h, norm)
                            sw += vw
                            spw += vw * f_p[b]
        volume_fraction_out[i] = sw
        pressure_out[i] = spw / sw if sw > 1e-12 else 0.0


def set_threads(n: int) -> None:
    """Set the number of numba worker threads (results do not depend on it)."""
    numba.set_num_threads(n)


@njit(parallel=True, cache=True)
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
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    # loop-invariant grid flags as locals, so the candidate loop does not reload them
    per_x, per_y, per_z = periodic[0], periodic[1], periodic[2]
    len_x, len_y, len_z = box_len[0], box_len[1], box_len[2]
    for s in prange(s_pos.shape[1]):
        if s_tag[s] < min_tag:
            force[0, s] = 0.0
            force[1, s] = 0.0
            force[2, s] = 0.0
            continue
        xs, ys, zs = s_pos[0, s], s_pos[1, s], s_pos[2, s]
        rho_s = s_rho[s]
        m_s = rho_s * s_volume[s]
        cx = cell_coord(xs, grid_lo[0], grid_inv_cell[0], nx)
        cy = cell_coord(ys, grid_lo[1], grid_inv_cell[1], ny)
        cz = cell_coord(zs, grid_lo[2], grid_inv_cell[2], nz)
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            kz = neighbour_cell(cz, dz, nz, per_z)
            if kz < 0 or (nz == 1 and dz != 0):
                continue
            for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                ky = neighbour_cell(cy, dy, ny, per_y)
                if ky < 0:
                    continue
                row = (kz * ny + ky) * nx
                x0, x1, x2, x3 = x_cell_runs(cx, nx, per_x)
                if x1 > x0:  # always true; keeps the loop bodies at one depth
                    p0, p1, q0, q1 = particle_runs(f_cell_start, row, x0, x1, x2, x3)
                    for kk in range(p1 - p0 + q1 - q0):
                        f = p0 + kk if kk < p1 - p0 else q0 + kk - (p1 - p0)
                        # r and v of the pair as seen from the fluid particle (a = f, b = s)
                        rx = min_image(f_pos[0, f] - xs, len_x, per_x)
                        ry = min_image(f_pos[1, f] - ys, len_y, per_y)
                        rz = min_image(f_pos[2, f] - zs, len_z, per_z)
                        r2 = rx * rx + ry * ry + rz * rz
                        if r2 >= support2:
                            continue
                        fw = kernel_dw_dr_over_r(np.sqrt(r2), h, norm)
                        vxf, vyf, vzf = f_vel[0, f], f_vel[1, f], f_vel[2, f]
                        dax, day, daz = pair_acceleration(
                            f_p[f], f_rho[f], s_p[s], rho_s, m_s, rx, ry, rz, r2,
                            vxf - s_vel[0, s], vyf - s_vel[1, s], vzf - s_vel[2, s],
                            vxf - s_vel_visc[0, s], vyf - s_vel_visc[1, s],
                            vzf - s_vel_visc[2, s], fw, h, mu, alpha_av, c0,
                        )
                        m_f = f_mass[f]
                        fx -= m_f * dax
                        fy -= m_f * day
                        fz -= m_f * daz
        force[0, s] = fx
        force[1, s] = fy
        force[2, s] = fz


@njit(parallel=True, cache=True)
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
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    # loop-invariant grid flags as locals, so the candidate loop does not reload them
    per_x, per_y, per_z = periodic[0], periodic[1], periodic[2]
    len_x, len_y, len_z = box_len[0], box_len[1], box_len[2]
    for s in prange(s_pos.shape[1]):
        if s_tag[s] < min_tag:
            continue
        xs, ys, zs = s_pos[0, s], s_pos[1, s], s_pos[2, s]
        cx = cell_coord(xs, grid_lo[0], grid_inv_cell[0], nx)
        cy = cell_coord(ys, grid_lo[1], grid_inv_cell[1], ny)
        cz = cell_coord(zs, grid_lo[2], grid_inv_cell[2], nz)
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            kz = neighbour_cell(cz, dz, nz, per_z)
            if kz < 0 or (nz == 1 and dz != 0):
                continue
            for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                ky = neighbour_cell(cy, dy, ny, per_y)
                if ky < 0:
                    continue
                row = (kz * ny + ky) * nx
                x0, x1, x2, x3 = x_cell_runs(cx, nx, per_x)
                if x1 > x0:  # always true; keeps the loop bodies at one depth
                    p0, p1, q0, q1 = particle_runs(f_cell_start, row, x0, x1, x2, x3)
                    for kk in range(p1 - p0 + q1 - q0):
                        f = p0 + kk if kk < p1 - p0 else q0 + kk - (p1 - p0)
                        rx = min_image(f_pos[0, f] - xs, len_x, per_x)
                        ry = min_image(f_pos[1, f] - ys, len_y, per_y)
                        rz = min_image(f_pos[2, f] - zs, len_z, per_z)
                        r2 = rx * rx + ry * ry + rz * rz
                        if r2 >= support2:
                            continue
                        r = np.sqrt(r2)
                        alpha = solid_contact_weight(r, spacing)
                        if alpha == 0.0:
                            continue
                        w = f_share[f] * (alpha * s_volume[s] * kernel_w(r, h, norm))
                        m_f = f_mass[f]
                        jx, jy, jz = correction_pair_velocity(
                            m_f * w, s_vel[0, s] - f_vel_pred[0, f],
                            s_vel[1, s] - f_vel_pred[1, f], s_vel[2, s] - f_vel_pred[2, f],
                            rx, ry, rz, r, mode)
                        fx -= jx / dt
                        fy -= jy / dt
                        fz -= jz / dt
        force[0, s] += fx
        force[1, s] += fy
        force[2, s] += fz


@njit(parallel=True, cache=True)
def count_neighbours(f_pos, f_cell_start, s_pos, s_cell_start, grid_lo, grid_inv_cell, grid_n,
                     periodic, box_len, h, counts):
    """Diagnostic: number of fluid + solid neighbours within 2h of every fluid particle."""
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    # loop-invariant grid flags as locals, so the candidate loop does not reload them
    per_x, per_y, per_z = periodic[0], periodic[1], periodic[2]
    len_x, len_y, len_z = box_len[0], box_len[1], box_len[2]
    lo_x, lo_y, lo_z = grid_lo[0], grid_lo[1], grid_lo[2]
    cell_x, cell_y, cell_z = (1.0 / grid_inv_cell[0], 1.0 / grid_inv_cell[1],
                              1.0 / grid_inv_cell[2])
    for a in prange(f_pos.shape[1]):
        xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
        cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
        cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
        cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
        gm2, gm1, gp1, gp2 = x_gaps2(xa, cx, lo_x, cell_x)
        n = 0
        for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            kz, gz2, oz = axis_row(za, cz, dz, nz, per_z, lo_z, cell_z, len_z)
            if kz < 0 or (nz == 1 and dz != 0) or gz2 >= support2:
                continue
            for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                ky, gy2, oy = axis_row(ya, cy, dy, ny, per_y, lo_y, cell_y, len_y)
                if ky < 0 or gz2 + gy2 >= support2:
                    continue
                row = (kz * ny + ky) * nx
                x0, x1, x2, x3, ox2 = x_reach_runs(cx, nx, per_x, len_x, support2 - gz2 - gy2,
                                                      gm2, gm1, gp1, gp2)
                if x1 > x0:  # always true; keeps the loop bodies at one depth
                    p0, p1, q0, q1 = particle_runs(f_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for b in range(b0, b1):
                            rx = (xa - f_pos[0, b]) + ox
                            ry = (ya - f_pos[1, b]) + oy
                            rz = (za - f_pos[2, b]) + oz
                            if rx * rx + ry * ry + rz * rz < support2 and b != a:
                                n += 1
                    p0, p1, q0, q1 = particle_runs(s_cell_start, row, x0, x1, x2, x3)
                    for run in range(2):  # the x-run, then its part across a seam
                        b0, b1, ox = (p0, p1, 0.0) if run == 0 else (q0, q1, ox2)
                        for s in range(b0, b1):
                            rx = (xa - s_pos[0, s]) + ox
                            ry = (ya - s_pos[1, s]) + oy
                            rz = (za - s_pos[2, s]) + oz
                            if rx * rx + ry * ry + rz * rz < support2:
                                n += 1
        counts[a] = n


# ---- array management: the CUDA backend has the same names and returns device arrays ----------

def to_device(array: np.ndarray, dtype=None) -> np.ndarray:
    """The array as the kernels take it: C-contiguous, cast to ``dtype`` (no copy if it already is)."""
    return np.ascontiguousarray(array, dtype=dtype)


def to_host(array: np.ndarray) -> np.ndarray:
    """Host view of a backend array: the array itself on the CPU."""
    return array


def zeros(shape, dtype=np.float64) -> np.ndarray:
    """An array of zeros."""
    return np.zeros(shape, dtype=dtype)


def empty(shape, dtype=np.float64) -> np.ndarray:
    """An uninitialised array."""
    return np.empty(shape, dtype=dtype)


def empty_like(array: np.ndarray) -> np.ndarray:
    """An uninitialised array of the shape and dtype of ``array``."""
    return np.empty_like(array)


def copy(array: np.ndarray) -> np.ndarray:
    """A copy of ``array``."""
    return array.copy()


def momentum_sum(velocity: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """(3,) sum of m v over a family: velocity (3, n) [m/s], mass (n,) [kg] -> [kg m/s]."""
    return (velocity * mass).sum(axis=1)


def synchronize() -> None:
    """Nothing to wait for on the CPU (kernels return when done)."""


# ---- porous zones (sph_core.porous): Darcy-Forchheimer drag, implicit --------------------------
porous_zone_index = _jit_inline(fluid_math.porous_zone_index)
porous_drag_velocity = _jit_inline(fluid_math.porous_drag_velocity)


@njit(parallel=True, cache=True)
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
        if f_tag[i] != 0:
            continue
        k = porous_zone_index(f_pos[0, i], f_pos[1, i], f_pos[2, i], zone_box, zone_profile,
                              zone_vertices, vertical)
        if k < 0:
            continue
        vx, vy, vz = porous_drag_velocity(f_vel[0, i], f_vel[1, i], f_vel[2, i],
                                          zone_coef[k, 0], zone_coef[k, 1], dt)
        f_vel[0, i] = vx
        f_vel[1, i] = vy
        f_vel[2, i] = vz
