"""CUDA backend: numba-cuda loop shells over cell-sorted particles, gather form.

The same kernel names and signatures as ``sph_core.backends.cpu``: each public function is a thin
launch wrapper around a ``@cuda.jit`` kernel in which thread ``a`` updates particle ``a`` only and
sums its neighbours cell by cell in the same order as the CPU loop, so float64 results agree with
the CPU backend to round-off (bitwise under the simulator). The physics is not re-written: the pair
terms are the functions of ``sph_core.kernel_math`` and ``sph_core.fluid_math`` compiled with
``cuda.jit(device=True)``.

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

from particles import cuda as grid
from particles.cuda import SCAN_THREADS, SIMULATOR, THREADS_PER_BLOCK  # noqa: F401 (re-exported)
from sph_core import fluid_math, kernel_math
from sph_core.backends import compile_composite
from sph_core.kernel_math import SUPPORT_CELLS

#: blocks of the first reduction pass (grid-stride loop over the particles).
REDUCE_BLOCKS = 4 if SIMULATOR else 256

_device = grid.device_function
kernel_w = _device(kernel_math.wendland_c2)
kernel_dw_dr_over_r = _device(kernel_math.wendland_c2_dw_dr_over_r)
tait_pressure = _device(fluid_math.tait_pressure)
tait_density = _device(fluid_math.tait_density)
pressure_pair_factor = _device(fluid_math.pressure_pair_factor)
morris_viscous_factor = _device(fluid_math.morris_viscous_factor)
delta_sph_factor = _device(fluid_math.delta_sph_factor)
monaghan_viscous_factor = _device(fluid_math.monaghan_viscous_factor)
solid_contact_weight = _device(fluid_math.solid_contact_weight)
correction_pair_velocity = _device(fluid_math.correction_pair_velocity)
hydrostatic_density = compile_composite(fluid_math.hydrostatic_density, _device,
                                        {"tait_density": tait_density})
fourtakas_diffusion_factor = compile_composite(fluid_math.fourtakas_diffusion_factor, _device,
                                               {"hydrostatic_density": hydrostatic_density})
shifting_pair_weight = _device(fluid_math.shifting_pair_weight)
shift_displacement = _device(fluid_math.shift_displacement)
pair_acceleration = compile_composite(fluid_math.pair_acceleration, _device, {
    "pressure_pair_factor": pressure_pair_factor,
    "monaghan_viscous_factor": monaghan_viscous_factor,
    "morris_viscous_factor": morris_viscous_factor,
})


@grid.device_function
def cell_coord(x, lo, inv, n):
    """Cell coordinate of x along one axis, clamped to [0, n-1]."""
    c = int(math.floor((x - lo) * inv))
    if c < 0:
        return 0
    if c >= n:
        return n - 1
    return c


@grid.device_function
def neighbour_cell(c, d, n, periodic):
    """Cell index c + d along one axis, wrapped when periodic, -1 when outside the grid."""
    k = c + d
    if k < 0:
        return k + n if periodic else -1
    if k >= n:
        return k - n if periodic else -1
    return k


@grid.device_function
def min_image(d, length, periodic):
    """Minimum-image separation along a periodic axis."""
    if periodic:
        if d > 0.5 * length:
            return d - length
        if d < -0.5 * length:
            return d + length
    return d


# ---- array management (the CPU backend has the same names) -------------------------------------

def to_device(array: np.ndarray, dtype=None):
    """Copy a host array to the device (C-contiguous, cast to ``dtype`` when given)."""
    return cuda.to_device(np.ascontiguousarray(array, dtype=dtype))


def to_host(array) -> np.ndarray:
    """Copy a device array to a new host array."""
    return array.copy_to_host()


def zeros(shape, dtype=np.float64):
    """A device array of zeros."""
    return cuda.to_device(np.zeros(shape, dtype=dtype))


def empty(shape, dtype=np.float64):
    """An uninitialised device array."""
    return cuda.device_array(shape, dtype=dtype)


def empty_like(array):
    """An uninitialised device array of the shape and dtype of ``array``."""
    return cuda.device_array(array.shape, dtype=array.dtype)


def copy(array):
    """A device copy of a device array (no host round trip)."""
    out = cuda.device_array(array.shape, dtype=array.dtype)
    out.copy_to_device(array)
    return out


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

compute_cell_ids = grid.compute_cell_ids
gather_rows = grid.gather_rows
gather_values = grid.gather_values
gather_ids = grid.gather_ids


def counting_sort(cell_id, n_cells, order, cell_start) -> None:
    """Stable counting sort by cell: ``order`` lists particles cell by cell.

    Args:
        cell_id: (n,) int64 cell of each particle.
        n_cells: number of cells.
        order: (n,) int64 output permutation (new position -> old index).
        cell_start: (n_cells + 1,) int64 output; cell c holds sorted slots
            cell_start[c] .. cell_start[c+1]-1.
    """
    grid.counting_sort(cell_id, cell_start[: n_cells + 1], grid.scratch("fill", n_cells), order)


# ---- fluid state and interactions ----------------------------------------------------------------

@cuda.jit
def _pressure_kernel(rho, rho0, b_tait, p):
    i = cuda.grid(1)
    if i < rho.shape[0]:
        p[i] = tait_pressure(rho[i], rho0, b_tait)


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
    if s >= s_pos.shape[1]:
        return
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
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
        kz = neighbour_cell(cz, dz, nz, periodic[2])
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            ky = neighbour_cell(cy, dy, ny, periodic[1])
            if ky < 0:
                continue
            for dx in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                kx = neighbour_cell(cx, dx, nx, periodic[0])
                if kx < 0:
                    continue
                c = (kz * ny + ky) * nx + kx
                for f in range(f_cell_start[c], f_cell_start[c + 1]):
                    rx = min_image(xs - f_pos[0, f], box_len[0], periodic[0])
                    ry = min_image(ys - f_pos[1, f], box_len[1], periodic[1])
                    rz = min_image(zs - f_pos[2, f], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2:
                        continue
                    w = kernel_w(math.sqrt(r2), h, norm)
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
    # Adami et al. (2012) no-slip: the viscous term sees the wall moving at 2 v_s - v~_s
    if no_slip != 0 and sum_w > 0.0:
        s_vel_visc[0, s] = 2.0 * s_vel[0, s] - sum_vx / sum_w
        s_vel_visc[1, s] = 2.0 * s_vel[1, s] - sum_vy / sum_w
        s_vel_visc[2, s] = 2.0 * s_vel[2, s] - sum_vz / sum_w
    else:
        s_vel_visc[0, s] = s_vel[0, s]
        s_vel_visc[1, s] = s_vel[1, s]
        s_vel_visc[2, s] = s_vel[2, s]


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
    h, norm, mu, alpha_av, c0, gravity, acc,
):
    a = cuda.grid(1)
    if a >= f_pos.shape[1]:
        return
    if f_tag[a] != 0:
        return  # a mirror ghost (sph_core.mirror)
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
    vxa, vya, vza = f_vel[0, a], f_vel[1, a], f_vel[2, a]
    rho_a = f_rho[a]
    p_a = f_p[a]
    cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
    cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
    cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
    ax = 0.0
    ay = 0.0
    az = 0.0
    for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
        kz = neighbour_cell(cz, dz, nz, periodic[2])
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            ky = neighbour_cell(cy, dy, ny, periodic[1])
            if ky < 0:
                continue
            for dx in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                kx = neighbour_cell(cx, dx, nx, periodic[0])
                if kx < 0:
                    continue
                c = (kz * ny + ky) * nx + kx
                for b in range(f_cell_start[c], f_cell_start[c + 1]):
                    rx = min_image(xa - f_pos[0, b], box_len[0], periodic[0])
                    ry = min_image(ya - f_pos[1, b], box_len[1], periodic[1])
                    rz = min_image(za - f_pos[2, b], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2 or b == a:
                        continue
                    fw = kernel_dw_dr_over_r(math.sqrt(r2), h, norm)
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
                for s in range(s_cell_start[c], s_cell_start[c + 1]):
                    rx = min_image(xa - s_pos[0, s], box_len[0], periodic[0])
                    ry = min_image(ya - s_pos[1, s], box_len[1], periodic[1])
                    rz = min_image(za - s_pos[2, s], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2:
                        continue
                    fw = kernel_dw_dr_over_r(math.sqrt(r2), h, norm)
                    rho_s = s_rho[s]
                    dax, day, daz = pair_acceleration(
                        p_a, rho_a, s_p[s], rho_s, rho_s * s_volume[s], rx, ry, rz, r2,
                        vxa - s_vel[0, s], vya - s_vel[1, s], vza - s_vel[2, s],
                        vxa - s_vel_visc[0, s], vya - s_vel_visc[1, s], vza - s_vel_visc[2, s],
                        fw, h, mu, alpha_av, c0,
                    )
                    ax += dax
                    ay += day
                    az += daz
    acc[0, a] = ax + gravity[0]
    acc[1, a] = ay + gravity[1]
    acc[2, a] = az + gravity[2]


def compute_acceleration(
    f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
    s_pos, s_vel, s_vel_visc, s_rho, s_p, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, mu, alpha_av, c0, gravity, acc,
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
        r(h), r(norm), r(mu), r(alpha_av), r(c0), gravity, acc,
    )


@cuda.jit
def _density_rate_kernel(
    f_pos, f_vel, f_rho, f_p, f_mass, f_tag, f_cell_start,
    s_pos, s_vel, s_rho, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len,
    h, norm, delta_coeff, hydrostatic, rho0, b_tait, gravity, drho_dt,
):
    a = cuda.grid(1)
    if a >= f_pos.shape[1]:
        return
    if f_tag[a] != 0:
        return  # a mirror ghost (sph_core.mirror)
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
    vxa, vya, vza = f_vel[0, a], f_vel[1, a], f_vel[2, a]
    rho_a = f_rho[a]
    cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
    cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
    cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
    drho = 0.0
    for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
        kz = neighbour_cell(cz, dz, nz, periodic[2])
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            ky = neighbour_cell(cy, dy, ny, periodic[1])
            if ky < 0:
                continue
            for dx in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                kx = neighbour_cell(cx, dx, nx, periodic[0])
                if kx < 0:
                    continue
                c = (kz * ny + ky) * nx + kx
                for b in range(f_cell_start[c], f_cell_start[c + 1]):
                    rx = min_image(xa - f_pos[0, b], box_len[0], periodic[0])
                    ry = min_image(ya - f_pos[1, b], box_len[1], periodic[1])
                    rz = min_image(za - f_pos[2, b], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2 or b == a:
                        continue
                    fw = kernel_dw_dr_over_r(math.sqrt(r2), h, norm)
                    m_b = f_mass[b]
                    drho += m_b * fw * (
                        (vxa - f_vel[0, b]) * rx + (vya - f_vel[1, b]) * ry
                        + (vza - f_vel[2, b]) * rz
                    )
                    if delta_coeff != 0.0:
                        if hydrostatic != 0:
                            psi = fourtakas_diffusion_factor(
                                rho_a, f_rho[b], f_p[b],
                                gravity[0] * rx + gravity[1] * ry + gravity[2] * rz, rho0,
                                b_tait, r2, h,
                            )
                        else:
                            psi = delta_sph_factor(rho_a, f_rho[b], r2, h)
                        drho += delta_coeff * (m_b / f_rho[b]) * psi * fw * r2
                for s in range(s_cell_start[c], s_cell_start[c + 1]):
                    rx = min_image(xa - s_pos[0, s], box_len[0], periodic[0])
                    ry = min_image(ya - s_pos[1, s], box_len[1], periodic[1])
                    rz = min_image(za - s_pos[2, s], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2:
                        continue
                    fw = kernel_dw_dr_over_r(math.sqrt(r2), h, norm)
                    m_s = s_rho[s] * s_volume[s]
                    drho += m_s * fw * (
                        (vxa - s_vel[0, s]) * rx + (vya - s_vel[1, s]) * ry
                        + (vza - s_vel[2, s]) * rz
                    )
    drho_dt[a] = drho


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
    if a >= f_pos.shape[1]:
        return
    if f_tag[a] != 0:
        shift[0, a] = 0.0  # a mirror ghost (sph_core.mirror)
        shift[1, a] = 0.0
        shift[2, a] = 0.0
        return
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
    cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
    cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
    cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
    sx = 0.0
    sy = 0.0
    sz = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    div_r = 0.0
    for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
        kz = neighbour_cell(cz, dz, nz, periodic[2])
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            ky = neighbour_cell(cy, dy, ny, periodic[1])
            if ky < 0:
                continue
            for dx in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                kx = neighbour_cell(cx, dx, nx, periodic[0])
                if kx < 0:
                    continue
                c = (kz * ny + ky) * nx + kx
                for b in range(f_cell_start[c], f_cell_start[c + 1]):
                    rx = min_image(xa - f_pos[0, b], box_len[0], periodic[0])
                    ry = min_image(ya - f_pos[1, b], box_len[1], periodic[1])
                    rz = min_image(za - f_pos[2, b], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2 or b == a:
                        continue
                    r = math.sqrt(r2)
                    vfw = f_mass[b] / f_rho[b] * kernel_dw_dr_over_r(r, h, norm)
                    vfs = vfw * shifting_pair_weight(kernel_w(r, h, norm), w_dx)
                    sx += vfs * rx
                    sy += vfs * ry
                    sz += vfs * rz
                    gx += vfw * rx
                    gy += vfw * ry
                    gz += vfw * rz
                    div_r -= vfw * r2
                for s in range(s_cell_start[c], s_cell_start[c + 1]):
                    rx = min_image(xa - s_pos[0, s], box_len[0], periodic[0])
                    ry = min_image(ya - s_pos[1, s], box_len[1], periodic[1])
                    rz = min_image(za - s_pos[2, s], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2:
                        continue
                    r = math.sqrt(r2)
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
    if i >= pos.shape[1]:
        return
    for k in range(3):
        x = pos[k, i] + shift[k, i]
        if periodic[k]:
            if x < grid_lo[k]:
                x += box_len[k]
            elif x >= grid_lo[k] + box_len[k]:
                x -= box_len[k]
        pos[k, i] = x


def apply_shift(pos, shift, grid_lo, box_len, periodic) -> None:
    """x += shift for (3, n) arrays, then wrap periodic axes into [lo, lo + L)."""
    n = pos.shape[1]
    if n:
        _apply_shift_kernel[_blocks(n), THREADS_PER_BLOCK](pos, shift, grid_lo, box_len, periodic)


@cuda.jit
def _kick_kernel(vel, acc, dt):
    i = cuda.grid(1)
    if i < vel.shape[1]:
        vel[0, i] += acc[0, i] * dt
        vel[1, i] += acc[1, i] * dt
        vel[2, i] += acc[2, i] * dt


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
    if a >= f_pos.shape[1]:
        return
    if f_tag[a] != 0:
        return  # a mirror ghost (sph_core.mirror)
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
    cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
    cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
    cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
    wsum = 0.0
    dvx = 0.0
    dvy = 0.0
    dvz = 0.0
    for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
        kz = neighbour_cell(cz, dz, nz, periodic[2])
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            ky = neighbour_cell(cy, dy, ny, periodic[1])
            if ky < 0:
                continue
            for dx in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                kx = neighbour_cell(cx, dx, nx, periodic[0])
                if kx < 0:
                    continue
                c = (kz * ny + ky) * nx + kx
                for s in range(s_cell_start[c], s_cell_start[c + 1]):
                    rx = min_image(xa - s_pos[0, s], box_len[0], periodic[0])
                    ry = min_image(ya - s_pos[1, s], box_len[1], periodic[1])
                    rz = min_image(za - s_pos[2, s], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2:
                        continue
                    r = math.sqrt(r2)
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


def apply_velocity_correction(
    f_pos, f_vel, f_tag, s_pos, s_vel, s_volume, s_cell_start,
    grid_lo, grid_inv_cell, grid_n, periodic, box_len, h, norm, spacing, share, mode,
) -> None:
    """Velocity-correction interaction of fluid with solid particles (Sakaguchi & Nishiura).

    v_f <- v'_f + scale_f sum_s alpha(r_fs) V_s W_fs (v_s - v'_f), with the summed weight capped
    at 1; ``share[f]`` = scale_f.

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
    if i >= pos.shape[1]:
        return
    rho[i] += drho_dt[i] * dt
    for k in range(3):
        x = pos[k, i] + vel[k, i] * dt
        if periodic[k]:
            if x < grid_lo[k]:
                x += box_len[k]
            elif x >= grid_lo[k] + box_len[k]:
                x -= box_len[k]
        pos[k, i] = x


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
    if a >= f_pos.shape[1]:
        return
    if f_tag[a] != 0:
        return  # a mirror ghost (sph_core.mirror)
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    xa, ya, za = f_pos[0, a], f_pos[1, a], f_pos[2, a]
    cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
    cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
    cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
    num = 0.0
    den = 0.0
    for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
        kz = neighbour_cell(cz, dz, nz, periodic[2])
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            ky = neighbour_cell(cy, dy, ny, periodic[1])
            if ky < 0:
                continue
            for dx in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                kx = neighbour_cell(cx, dx, nx, periodic[0])
                if kx < 0:
                    continue
                c = (kz * ny + ky) * nx + kx
                for b in range(f_cell_start[c], f_cell_start[c + 1]):
                    rx = min_image(xa - f_pos[0, b], box_len[0], periodic[0])
                    ry = min_image(ya - f_pos[1, b], box_len[1], periodic[1])
                    rz = min_image(za - f_pos[2, b], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2:
                        continue
                    w = kernel_w(math.sqrt(r2), h, norm)
                    num += f_mass[b] * w
                    den += f_mass[b] / f_rho[b] * w
                for s in range(s_cell_start[c], s_cell_start[c + 1]):
                    rx = min_image(xa - s_pos[0, s], box_len[0], periodic[0])
                    ry = min_image(ya - s_pos[1, s], box_len[1], periodic[1])
                    rz = min_image(za - s_pos[2, s], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2:
                        continue
                    w = kernel_w(math.sqrt(r2), h, norm)
                    num += s_rho[s] * s_volume[s] * w
                    den += s_volume[s] * w
    rho_out[a] = num / den if den > 0.0 else f_rho[a]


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
    if i >= points.shape[1]:
        return
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    xa, ya, za = points[0, i], points[1, i], points[2, i]
    cx = cell_coord(xa, grid_lo[0], grid_inv_cell[0], nx)
    cy = cell_coord(ya, grid_lo[1], grid_inv_cell[1], ny)
    cz = cell_coord(za, grid_lo[2], grid_inv_cell[2], nz)
    sw = 0.0
    spw = 0.0
    for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
        kz = neighbour_cell(cz, dz, nz, periodic[2])
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            ky = neighbour_cell(cy, dy, ny, periodic[1])
            if ky < 0:
                continue
            for dx in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                kx = neighbour_cell(cx, dx, nx, periodic[0])
                if kx < 0:
                    continue
                c = (kz * ny + ky) * nx + kx
                for b in range(f_cell_start[c], f_cell_start[c + 1]):
                    rx = min_image(xa - f_pos[0, b], box_len[0], periodic[0])
                    ry = min_image(ya - f_pos[1, b], box_len[1], periodic[1])
                    rz = min_image(za - f_pos[2, b], box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2:
                        continue
                    vw = f_mass[b] / f_rho[b] * kernel_w(math.sqrt(r2), h, norm)
                    sw += vw
                    spw += vw * f_p[b]
    volume_fraction_out[i] = sw
    pressure_out[i] = spw / sw if sw > 1e-12 else 0.0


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
    if s >= s_pos.shape[1]:
        return
    if s_tag[s] < min_tag:
        force[0, s] = 0.0
        force[1, s] = 0.0
        force[2, s] = 0.0
        return
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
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
        kz = neighbour_cell(cz, dz, nz, periodic[2])
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            ky = neighbour_cell(cy, dy, ny, periodic[1])
            if ky < 0:
                continue
            for dx in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                kx = neighbour_cell(cx, dx, nx, periodic[0])
                if kx < 0:
                    continue
                c = (kz * ny + ky) * nx + kx
                for f in range(f_cell_start[c], f_cell_start[c + 1]):
                    # r and v of the pair as seen from the fluid particle (a = f, b = s)
                    rx = min_image(f_pos[0, f] - xs, box_len[0], periodic[0])
                    ry = min_image(f_pos[1, f] - ys, box_len[1], periodic[1])
                    rz = min_image(f_pos[2, f] - zs, box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2:
                        continue
                    fw = kernel_dw_dr_over_r(math.sqrt(r2), h, norm)
                    vxf, vyf, vzf = f_vel[0, f], f_vel[1, f], f_vel[2, f]
                    dax, day, daz = pair_acceleration(
                        f_p[f], f_rho[f], s_p[s], rho_s, m_s, rx, ry, rz, r2,
                        vxf - s_vel[0, s], vyf - s_vel[1, s], vzf - s_vel[2, s],
                        vxf - s_vel_visc[0, s], vyf - s_vel_visc[1, s], vzf - s_vel_visc[2, s],
                        fw, h, mu, alpha_av, c0,
                    )
                    m_f = f_mass[f]
                    fx -= m_f * dax
                    fy -= m_f * day
                    fz -= m_f * daz
    force[0, s] = fx
    force[1, s] = fy
    force[2, s] = fz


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
    if s >= s_pos.shape[1] or s_tag[s] < min_tag:
        return
    nx, ny, nz = grid_n[0], grid_n[1], grid_n[2]
    support2 = 4.0 * h * h
    xs, ys, zs = s_pos[0, s], s_pos[1, s], s_pos[2, s]
    cx = cell_coord(xs, grid_lo[0], grid_inv_cell[0], nx)
    cy = cell_coord(ys, grid_lo[1], grid_inv_cell[1], ny)
    cz = cell_coord(zs, grid_lo[2], grid_inv_cell[2], nz)
    fx = 0.0
    fy = 0.0
    fz = 0.0
    for dz in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
        kz = neighbour_cell(cz, dz, nz, periodic[2])
        if kz < 0 or (nz == 1 and dz != 0):
            continue
        for dy in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
            ky = neighbour_cell(cy, dy, ny, periodic[1])
            if ky < 0:
                continue
            for dx in range(-SUPPORT_CELLS, SUPPORT_CELLS + 1):
                kx = neighbour_cell(cx, dx, nx, periodic[0])
                if kx < 0:
                    continue
                c = (kz * ny + ky) * nx + kx
                for f in range(f_cell_start[c], f_cell_start[c + 1]):
                    rx = min_image(f_pos[0, f] - xs, box_len[0], periodic[0])
                    ry = min_image(f_pos[1, f] - ys, box_len[1], periodic[1])
                    rz = min_image(f_pos[2, f] - zs, box_len[2], periodic[2])
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= support2:
                        continue
                    r = math.sqrt(r2)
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
porous_zone_index = _device(fluid_math.porous_zone_index)
porous_drag_velocity = _device(fluid_math.porous_drag_velocity)


@cuda.jit
def _porous_drag_kernel(f_pos, f_vel, f_tag, zone_box, zone_profile, zone_vertices, zone_coef,
                        vertical, dt):
    i = cuda.grid(1)
    if i >= f_pos.shape[1] or f_tag[i] != 0:
        return
    k = porous_zone_index(f_pos[0, i], f_pos[1, i], f_pos[2, i], zone_box, zone_profile,
                          zone_vertices, vertical)
    if k < 0:
        return
    vx, vy, vz = porous_drag_velocity(f_vel[0, i], f_vel[1, i], f_vel[2, i], zone_coef[k, 0],
                                      zone_coef[k, 1], dt)
    f_vel[0, i] = vx
    f_vel[1, i] = vy
    f_vel[2, i] = vz


def apply_porous_drag(f_pos, f_vel, f_tag, zone_box, zone_profile, zone_vertices, zone_coef,
                      vertical, dt) -> None:
    """Implicit Darcy-Forchheimer drag in porous zones (``sph_core.backends.cpu``)."""
    n = f_pos.shape[1]
    if n:
        _porous_drag_kernel[_blocks(n), THREADS_PER_BLOCK](
            f_pos, f_vel, f_tag, zone_box, zone_profile, zone_vertices, zone_coef,
            int(vertical), _real(f_vel)(dt))
