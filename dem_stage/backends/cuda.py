"""CUDA backend of the DEM stage: numba-cuda shells around the scalar physics in ``*_math``.

The same kernel names and signatures as ``dem_stage.backends.cpu`` for the contact step, the QDEM
element step and the rigid bodies (loads, kick, NO_SQUISH drift, sphere update; one thread per
body loops over its sphere range). Each public function launches a ``@cuda.jit`` kernel in which
thread i writes only the rows it owns (sphere i, element e, QDEM particle k, body b), in the
summation order of the CPU loop (contacts sorted by partner id, element contributions through the
fixed transposed index), so float64 results agree with the CPU backend to round-off. The contact
laws, failure criteria, quadruple forces and rotations are the functions of ``contact_math``,
``failure_math``, ``qdem_math`` and ``rigid_math`` compiled with ``cuda.jit(device=True)``; no
physics is re-written here. The interaction kernels use no atomics; the cell sort is a device
counting sort (histogram and scatter with atomics, then a per-cell insertion sort by id, which
restores exactly the stable order of the CPU sort). ``sphere_status`` and ``note_overflow`` are
single-block reductions with no CPU twin: a GPU ``DemSystem.advance`` reads back one small status
array instead of checking flags after every sub-step. ``collect_struck_contacts`` (the contact
rows of a struck body for the impact bookkeeping; an integer atomic picks each row's slot, the
host sorts the rows) has no CPU twin either: the CPU system gathers the same rows with numpy.

Arrays are device arrays with the CPU backend's shapes ((n, 3) rows per sphere). Importing this
module imports ``numba.cuda``; the CPU path never imports it.
"""

from __future__ import annotations

import math
import os

import numpy as np
from numba import cuda, float64, int64

from particles.compile import compile_in_order

from .. import failure_math, qdem_math, rigid_math
from . import kernel_rows

SIMULATOR = os.environ.get("NUMBA_ENABLE_CUDASIM") == "1"
THREADS_PER_BLOCK = 32 if SIMULATOR else 128
SCAN_THREADS = 32 if SIMULATOR else 512

_device = cuda.jit(device=True)
compute_contact_forces_row = compile_in_order(_device, kernel_rows.COMPILE_ORDER)[
    "compute_contact_forces_row"]
failure_index = _device(failure_math.failure_index)
softening_damage = _device(failure_math.softening_damage)
principal_stresses = _device(failure_math.principal_stresses)
tetra_forces = _device(qdem_math.tetra_forces)
mass_weighted_mean = _device(qdem_math.mass_weighted_mean)


# Body motion codes, as in the CPU backend (one per body, never per sphere).
FREE = 0
FIXED = 1
PRESCRIBED = 2
ELASTIC = 3


def _blocks(n: int, tpb: int = THREADS_PER_BLOCK) -> int:
    return (n + tpb - 1) // tpb


_scratch: dict[str, object] = {}


def _buffer(name: str, size: int):
    """A cached int64 device scratch buffer of at least ``size`` elements (for the scan)."""
    buf = _scratch.get(name)
    if buf is None or buf.shape[0] < size:
        buf = cuda.device_array(max(size, 1), dtype=np.int64)
        _scratch[name] = buf
    return buf


# ---- cell list ------------------------------------------------------------------------------------

@cuda.jit
def _cell_index_kernel(position, active, origin, inv_cell, n_cx, n_cy, n_cz, cell_of):
    i = cuda.grid(1)
    if i >= position.shape[0]:
        return
    if active[i] == 0:
        cell_of[i] = -1
        return
    cx = min(max(int((position[i, 0] - origin[0]) * inv_cell), 0), n_cx - 1)
    cy = min(max(int((position[i, 1] - origin[1]) * inv_cell), 0), n_cy - 1)
    cz = min(max(int((position[i, 2] - origin[2]) * inv_cell), 0), n_cz - 1)
    cell_of[i] = (cx * n_cy + cy) * n_cz + cz


def compute_cell_index(position, active, origin, inv_cell, n_cx, n_cy, n_cz, cell_of) -> None:
    """Cell of each active sphere (-1 when inactive).

    Args:
        position: sphere centres, shape (n, 3) [m].
        active: 1 if the sphere takes part in contact, shape (n,) uint8.
        origin: lower corner of the grid, shape (3,) [m].
        inv_cell: 1 / cell edge [1/m].
        n_cx, n_cy, n_cz: cells per axis.
        cell_of: output cell index, shape (n,) int64.
    """
    n = position.shape[0]
    if n:
        _cell_index_kernel[_blocks(n), THREADS_PER_BLOCK](
            position, active, origin, float(inv_cell), int(n_cx), int(n_cy), int(n_cz), cell_of)


@cuda.jit
def _zero_kernel(values):
    i = cuda.grid(1)
    if i < values.shape[0]:
        values[i] = 0


@cuda.jit
def _histogram_kernel(cell_of, counts):
    i = cuda.grid(1)
    if i < cell_of.shape[0] and cell_of[i] >= 0:
        cuda.atomic.add(counts, cell_of[i] + 1, 1)


@cuda.jit
def _scan_blocks_kernel(data, n, block_sums):
    """Inclusive Hillis-Steele scan of each block of SCAN_THREADS values; block totals out."""
    tmp = cuda.shared.array(SCAN_THREADS, int64)
    t = cuda.threadIdx.x
    i = cuda.blockIdx.x * SCAN_THREADS + t
    tmp[t] = data[i] if i < n else 0
    cuda.syncthreads()
    offset = 1
    while offset < SCAN_THREADS:
        v = tmp[t - offset] if t >= offset else 0
        cuda.syncthreads()
        tmp[t] += v
        cuda.syncthreads()
        offset *= 2
    if i < n:
        data[i] = tmp[t]
    if t == SCAN_THREADS - 1:
        block_sums[cuda.blockIdx.x] = tmp[t]


@cuda.jit
def _add_block_offsets_kernel(data, n, block_sums):
    b = cuda.blockIdx.x
    i = b * SCAN_THREADS + cuda.threadIdx.x
    if b > 0 and i < n:
        data[i] += block_sums[b - 1]


def _inclusive_scan(data, n: int, level: int = 0) -> None:
    nb = _blocks(n, SCAN_THREADS)
    sums = _buffer(f"scan{level}", nb)
    _scan_blocks_kernel[nb, SCAN_THREADS](data, n, sums)
    if nb > 1:
        _inclusive_scan(sums, nb, level + 1)
        _add_block_offsets_kernel[nb, SCAN_THREADS](data, n, sums)


@cuda.jit
def _copy_kernel(src, dst, n):
    i = cuda.grid(1)
    if i < n:
        dst[i] = src[i]


@cuda.jit
def _scatter_kernel(cell_of, fill, sorted_index):
    i = cuda.grid(1)
    if i < cell_of.shape[0] and cell_of[i] >= 0:
        slot = cuda.atomic.add(fill, cell_of[i], 1)
        sorted_index[slot] = i


@cuda.jit
def _sort_cells_kernel(cell_start, n_cells, sorted_index):
    """Insertion sort of each cell's entries by sphere id (the CPU sort's stable order)."""
    c = cuda.grid(1)
    if c >= n_cells:
        return
    lo = cell_start[c]
    hi = cell_start[c + 1]
    for k in range(lo + 1, hi):
        v = sorted_index[k]
        j = k - 1
        while j >= lo and sorted_index[j] > v:
            sorted_index[j + 1] = sorted_index[j]
            j -= 1
        sorted_index[j + 1] = v


def sort_by_cell(cell_of, cell_start, cell_fill, sorted_index) -> None:
    """Counting sort of the spheres by cell (stable: ascending global id inside a cell).

    Args:
        cell_of: cell of each sphere or -1, shape (n,) int64.
        cell_start: output CSR offsets, shape (n_cells + 1,) int64.
        cell_fill: scratch, shape (n_cells + 1,) int64.
        sorted_index: output sphere ids grouped by cell, shape (n,) int64 (tail unused).
    """
    n = cell_of.shape[0]
    m = cell_start.shape[0]
    n_cells = m - 1
    _zero_kernel[_blocks(m), THREADS_PER_BLOCK](cell_start)
    if n == 0:
        return
    _histogram_kernel[_blocks(n), THREADS_PER_BLOCK](cell_of, cell_start)
    _inclusive_scan(cell_start, m)
    _copy_kernel[_blocks(m), THREADS_PER_BLOCK](cell_start, cell_fill, m)
    _scatter_kernel[_blocks(n), THREADS_PER_BLOCK](cell_of, cell_fill, sorted_index)
    _sort_cells_kernel[_blocks(n_cells), THREADS_PER_BLOCK](cell_start, n_cells, sorted_index)


# ---- contacts -------------------------------------------------------------------------------------

@cuda.jit
def _contact_forces_kernel(
    position, velocity, omega, radius, inv_mass, compliance, shear_compliance, body_id,
    body_self_contact, active, bond_ptr, bond_partner, bond_count, cell_of, cell_start,
    sorted_index, n_cx, n_cy, n_cz, plane_point, plane_normal, law, linear_stiffness, damping,
    stiffness_ratio, friction, dt, hist_count_old, hist_partner_old, hist_xi_old, hist_count_new,
    hist_partner_new, hist_xi_new, force, torque, overflow, max_overlap, max_overlap_partner,
    wall_force,
):
    i = cuda.grid(1)
    if i < position.shape[0]:
        compute_contact_forces_row(
            i, position, velocity, omega, radius, inv_mass, compliance, shear_compliance,
            body_id, body_self_contact, active, bond_ptr, bond_partner, bond_count, cell_of,
            cell_start, sorted_index, n_cx, n_cy, n_cz, plane_point, plane_normal, law,
            linear_stiffness, damping, stiffness_ratio, friction, dt, hist_count_old,
            hist_partner_old, hist_xi_old, hist_count_new, hist_partner_new, hist_xi_new, force,
            torque, overflow, max_overlap, max_overlap_partner, wall_force,
        )


def compute_contact_forces(
    position, velocity, omega, radius, inv_mass, compliance, shear_compliance, body_id,
    body_self_contact, active, bond_ptr, bond_partner, bond_count, cell_of, cell_start,
    sorted_index, n_cx, n_cy, n_cz, plane_point, plane_normal, law, linear_stiffness, damping,
    stiffness_ratio, friction, dt, hist_count_old, hist_partner_old, hist_xi_old, hist_count_new,
    hist_partner_new, hist_xi_new, force, torque, overflow, max_overlap, max_overlap_partner,
    wall_force,
) -> None:
    """Contact force and torque on every sphere from its neighbours and the walls (gather form).

    Arguments, shapes and units as in ``dem_stage.backends.cpu.compute_contact_forces`` (device
    arrays; the scalars law, n_c*, stiffness, damping, ratio, friction and dt by value).
    """
    n = position.shape[0]
    if n == 0:
        return
    _contact_forces_kernel[_blocks(n), THREADS_PER_BLOCK](
        position, velocity, omega, radius, inv_mass, compliance, shear_compliance, body_id,
        body_self_contact, active, bond_ptr, bond_partner, bond_count, cell_of, cell_start,
        sorted_index, int(n_cx), int(n_cy), int(n_cz), plane_point, plane_normal, int(law),
        float(linear_stiffness), float(damping), float(stiffness_ratio), float(friction),
        float(dt), hist_count_old, hist_partner_old, hist_xi_old, hist_count_new,
        hist_partner_new, hist_xi_new, force, torque, overflow, max_overlap, max_overlap_partner,
        wall_force,
    )


# ---- QDEM quadruples ------------------------------------------------------------------------------

@cuda.jit
def _element_forces_kernel(
    position, velocity, tetrahedra, alive, dm_inv, volume, lam, mu, tau,
    tensile_strength, compressive_strength, criterion, ultimate, damage, element_force,
    element_stress, failure,
):
    e = cuda.grid(1)
    if e >= tetrahedra.shape[0]:
        return
    if alive[e] == 0:
        for a in range(4):
            element_force[e, a, 0] = 0.0
            element_force[e, a, 1] = 0.0
            element_force[e, a, 2] = 0.0
        for a in range(6):
            element_stress[e, a] = 0.0
        failure[e] = 0.0
        return
    stress = element_stress[e]
    tetra_forces(
        position, velocity, tetrahedra[e], dm_inv[e], volume[e], lam[e], mu[e], tau[e],
        element_force[e], stress,
    )
    if criterion[e] < 0:
        failure[e] = 0.0
    else:
        s1, s2, s3 = principal_stresses(
            stress[0], stress[1], stress[2], stress[3], stress[4], stress[5]
        )
        index = failure_index(
            s1, s3, tensile_strength[e], compressive_strength[e], criterion[e]
        )
        failure[e] = index
        d = max(damage[e], softening_damage(index, ultimate[e]))
        damage[e] = d
        if ultimate[e] > 1.0 and d > 0.0:  # a softening quadruple carries (1 - D) of it
            keep = 1.0 - d
            for a in range(4):
                element_force[e, a, 0] *= keep
                element_force[e, a, 1] *= keep
                element_force[e, a, 2] *= keep
            for a in range(6):
                stress[a] *= keep


def compute_element_forces(
    position, velocity, tetrahedra, alive, dm_inv, volume, lam, mu, tau,
    tensile_strength, compressive_strength, criterion, ultimate, damage, element_force,
    element_stress, failure,
) -> None:
    """Nodal forces, Cauchy stress and failure index of every intact quadruple.

    Args:
        position, velocity: particle state, shape (n, 3) [m], [m/s].
        tetrahedra: particle ids, shape (ne, 4) int64; alive: 1 if intact, shape (ne,) uint8.
        dm_inv: inverse rest edge matrices, shape (ne, 3, 3) [1/m]; volume: rest volumes (ne,)
            [m^3].
        lam, mu: Lame constants, shape (ne,) [Pa]; tau: Kelvin-Voigt time, shape (ne,) [s].
        tensile_strength, compressive_strength: f_t, f_c, shape (ne,) [Pa].
        criterion: 0 Rankine, 1 Mohr-Coulomb, -1 none, shape (ne,) int64.
        ultimate: index of complete softening kappa_u (``failure_math.ultimate_index``;
            1 = brittle), shape (ne,) [-].
        damage: in/out damage D, raised to ``softening_damage`` of the index (never
            lowered), shape (ne,) [-]; D = 1 means failed (the orchestrator removes it).
        element_force: output, shape (ne, 4, 3) [N]; element_stress: output (ne, 6) [Pa],
            both ``(1 - D)`` times the elastic ones for a softening quadruple;
        failure: output failure index of the elastic (undamaged) stress, shape (ne,) [-].
    """
    ne = tetrahedra.shape[0]
    if ne == 0:
        return
    _element_forces_kernel[_blocks(ne), THREADS_PER_BLOCK](
        position, velocity, tetrahedra, alive, dm_inv, volume, lam, mu, tau,
        tensile_strength, compressive_strength, criterion, ultimate, damage, element_force,
    element_stress, failure,
    )


@cuda.jit
def _gather_particle_forces_kernel(
    particles, node_element_ptr, node_element_slot, alive, element_force, contact_force,
    external_force, total_force,
):
    k = cuda.grid(1)
    if k >= particles.shape[0]:
        return
    i = particles[k]
    fx = contact_force[i, 0] + external_force[i, 0]
    fy = contact_force[i, 1] + external_force[i, 1]
    fz = contact_force[i, 2] + external_force[i, 2]
    for m in range(node_element_ptr[k], node_element_ptr[k + 1]):
        slot = node_element_slot[m]
        e = slot // 4
        if alive[e] == 0:
            continue
        a = slot - 4 * e
        fx += element_force[e, a, 0]
        fy += element_force[e, a, 1]
        fz += element_force[e, a, 2]
    total_force[i, 0] = fx
    total_force[i, 1] = fy
    total_force[i, 2] = fz


def gather_particle_forces(
    particles, node_element_ptr, node_element_slot, alive, element_force, contact_force,
    external_force, total_force,
) -> None:
    """Total force on every QDEM particle: contacts + external + its quadruples (fixed order).

    Args:
        particles: ids of QDEM particles, shape (nq,) int64.
        node_element_ptr: CSR offsets per entry of ``particles``, shape (nq + 1,) int64.
        node_element_slot: ``4 * element + local node`` entries, int64.
        alive: element intact flags, shape (ne,) uint8.
        element_force: shape (ne, 4, 3) [N].
        contact_force, external_force: shape (n, 3) [N].
        total_force: output, shape (n, 3) [N] (rows of QDEM particles only).
    """
    nq = particles.shape[0]
    if nq == 0:
        return
    _gather_particle_forces_kernel[_blocks(nq), THREADS_PER_BLOCK](
        particles, node_element_ptr, node_element_slot, alive, element_force, contact_force,
        external_force, total_force,
    )


@cuda.jit
def _kick_particles_kernel(particles, fixed, total_force, mass, gravity, drag, dt_half, planar,
                           velocity):
    k = cuda.grid(1)
    if k >= particles.shape[0]:
        return
    i = particles[k]
    if fixed[i] == 1:
        velocity[i, 0] = 0.0
        velocity[i, 1] = 0.0
        velocity[i, 2] = 0.0
        return
    inv_m = 1.0 / mass[i]
    for a in range(3):
        accel = total_force[i, a] * inv_m + gravity[a] - drag * velocity[i, a]
        velocity[i, a] += accel * dt_half
    if planar:
        velocity[i, 2] = 0.0


def kick_particles(particles, fixed, total_force, mass, gravity, drag, dt_half, planar,
                   velocity) -> None:
    """Half kick of QDEM particles: ``v += (F/m + g - drag v) dt/2`` (as the CPU kernel)."""
    nq = particles.shape[0]
    if nq:
        _kick_particles_kernel[_blocks(nq), THREADS_PER_BLOCK](
            particles, fixed, total_force, mass, gravity, float(drag), float(dt_half),
            bool(planar), velocity)


@cuda.jit
def _drift_particles_kernel(particles, fixed, velocity, dt, position):
    k = cuda.grid(1)
    if k >= particles.shape[0]:
        return
    i = particles[k]
    if fixed[i] == 1:
        return
    position[i, 0] += velocity[i, 0] * dt
    position[i, 1] += velocity[i, 1] * dt
    position[i, 2] += velocity[i, 2] * dt


def drift_particles(particles, fixed, velocity, dt, position) -> None:
    """Drift of QDEM particles: ``x += v dt`` (fixed particles stay)."""
    nq = particles.shape[0]
    if nq:
        _drift_particles_kernel[_blocks(nq), THREADS_PER_BLOCK](particles, fixed, velocity,
                                                                float(dt), position)


# ---- rigid bodies ---------------------------------------------------------------------------------

quat_rotate = _device(rigid_math.quat_rotate)
quat_rotate_inverse = _device(rigid_math.quat_rotate_inverse)
quat_multiply = _device(rigid_math.quat_multiply)
free_rotor_substep = _device(rigid_math.free_rotor_substep)
body_angular_momentum = _device(rigid_math.body_angular_momentum)
momentum_from_body_torque = _device(rigid_math.momentum_from_body_torque)
rotation_quaternion = _device(rigid_math.rotation_quaternion)


@cuda.jit
def _reduce_body_loads_kernel(
    body_sphere_ptr, body_sphere, position, contact_force, contact_torque, external_force,
    body_position, body_force, body_torque,
):
    # One thread per body, its spheres in the CSR order of the CPU loop (gather, no atomics).
    b = cuda.grid(1)
    if b >= body_position.shape[0]:
        return
    fx = 0.0
    fy = 0.0
    fz = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for k in range(body_sphere_ptr[b], body_sphere_ptr[b + 1]):
        s = body_sphere[k]
        sfx = contact_force[s, 0] + external_force[s, 0]
        sfy = contact_force[s, 1] + external_force[s, 1]
        sfz = contact_force[s, 2] + external_force[s, 2]
        rx = position[s, 0] - body_position[b, 0]
        ry = position[s, 1] - body_position[b, 1]
        rz = position[s, 2] - body_position[b, 2]
        fx += sfx
        fy += sfy
        fz += sfz
        tx += ry * sfz - rz * sfy + contact_torque[s, 0]
        ty += rz * sfx - rx * sfz + contact_torque[s, 1]
        tz += rx * sfy - ry * sfx + contact_torque[s, 2]
    body_force[b, 0] = fx
    body_force[b, 1] = fy
    body_force[b, 2] = fz
    body_torque[b, 0] = tx
    body_torque[b, 1] = ty
    body_torque[b, 2] = tz


def reduce_body_loads(
    body_sphere_ptr, body_sphere, position, contact_force, contact_torque, external_force,
    body_position, body_force, body_torque,
) -> None:
    """Force and torque about the centre of mass of every rigid body, summed in sphere order.

    ``F_g = sum_s (F_s + F_ext,s)``, ``tau_g = sum_s (x_s - x_g) x (F_s + F_ext,s) + T_s``.

    Args:
        body_sphere_ptr: CSR offsets of each body's spheres, shape (nb + 1,) int64 (empty for QDEM).
        body_sphere: sphere ids, int64.
        position: sphere centres, shape (n, 3) [m].
        contact_force, contact_torque: per sphere, shape (n, 3) [N], [N m].
        external_force: per sphere, shape (n, 3) [N] (applied at the sphere centre).
        body_position: centres of mass, shape (nb, 3) [m].
        body_force, body_torque: outputs, shape (nb, 3) [N], [N m].
    """
    nb = body_position.shape[0]
    if nb:
        _reduce_body_loads_kernel[_blocks(nb), THREADS_PER_BLOCK](
            body_sphere_ptr, body_sphere, position, contact_force, contact_torque, external_force,
            body_position, body_force, body_torque,
        )


@cuda.jit
def _reduce_elastic_bodies_kernel(elastic_sphere_ptr, elastic_sphere, mass, body_mass, position,
                                  velocity, body_position, body_velocity):
    # One thread per body, its particles in the CSR order of the CPU loop (gather, no atomics).
    b = cuda.grid(1)
    if b >= body_mass.shape[0]:
        return
    lo = elastic_sphere_ptr[b]
    hi = elastic_sphere_ptr[b + 1]
    if lo == hi:
        return
    inv = 1.0 / body_mass[b]
    for a in range(3):
        body_position[b, a] = mass_weighted_mean(lo, hi, elastic_sphere, mass, inv, position, a)
        body_velocity[b, a] = mass_weighted_mean(lo, hi, elastic_sphere, mass, inv, velocity, a)


def reduce_elastic_bodies(elastic_sphere_ptr, elastic_sphere, mass, body_mass, position, velocity,
                          body_position, body_velocity) -> None:
    """Centre of mass and mean velocity of every QDEM body (see the CPU backend)."""
    nb = body_mass.shape[0]
    if nb:
        _reduce_elastic_bodies_kernel[_blocks(nb), THREADS_PER_BLOCK](
            elastic_sphere_ptr, elastic_sphere, mass, body_mass, position, velocity,
            body_position, body_velocity)


@cuda.jit
def _reduce_body_contact_forces_kernel(
    body_sphere_ptr, body_sphere, contact_force, wall_force, time, body_contact_force,
    body_wall_force, contact_peak, contact_peak_run, contact_peak_time,
):
    # One thread per body, its spheres in the CSR order of the CPU loop (gather, no atomics).
    b = cuda.grid(1)
    if b >= body_contact_force.shape[0]:
        return
    cx = 0.0
    cy = 0.0
    cz = 0.0
    wx = 0.0
    wy = 0.0
    wz = 0.0
    for k in range(body_sphere_ptr[b], body_sphere_ptr[b + 1]):
        s = body_sphere[k]
        cx += contact_force[s, 0] - wall_force[s, 0]
        cy += contact_force[s, 1] - wall_force[s, 1]
        cz += contact_force[s, 2] - wall_force[s, 2]
        wx += wall_force[s, 0]
        wy += wall_force[s, 1]
        wz += wall_force[s, 2]
    body_contact_force[b, 0] = cx
    body_contact_force[b, 1] = cy
    body_contact_force[b, 2] = cz
    body_wall_force[b, 0] = wx
    body_wall_force[b, 1] = wy
    body_wall_force[b, 2] = wz
    f_c = math.sqrt(cx * cx + cy * cy + cz * cz)
    f_w = math.sqrt(wx * wx + wy * wy + wz * wz)
    contact_peak[b, 0] = max(contact_peak[b, 0], f_c)
    contact_peak[b, 1] = max(contact_peak[b, 1], f_w)
    if f_c > contact_peak_run[b, 0]:
        contact_peak_run[b, 0] = f_c
        contact_peak_time[b] = time
    contact_peak_run[b, 1] = max(contact_peak_run[b, 1], f_w)


def reduce_body_contact_forces(
    body_sphere_ptr, body_sphere, contact_force, wall_force, time, body_contact_force,
    body_wall_force, contact_peak, contact_peak_run, contact_peak_time,
) -> None:
    """Contact force on every rigid body from other bodies and from the walls, and their peaks.

    Arguments, shapes and units as in ``dem_stage.backends.cpu.reduce_body_contact_forces``
    (device arrays; ``time`` by value).
    """
    nb = body_contact_force.shape[0]
    if nb:
        _reduce_body_contact_forces_kernel[_blocks(nb), THREADS_PER_BLOCK](
            body_sphere_ptr, body_sphere, contact_force, wall_force, float(time),
            body_contact_force, body_wall_force, contact_peak, contact_peak_run,
            contact_peak_time,
        )


@cuda.jit(device=True)
def space_omega(q0, q1, q2, q3, p0, p1, p2, p3, ix, iy, iz):
    """Space-frame angular velocity of a body from (q, p) and its principal moments [rad/s]."""
    lx, ly, lz = body_angular_momentum((q0, q1, q2, q3), (p0, p1, p2, p3))
    return quat_rotate(q0, q1, q2, q3, lx / ix, ly / iy, lz / iz)


@cuda.jit
def _kick_bodies_kernel(
    motion, body_force, body_torque, mass, inertia, inertia_z, gravity, dt_half, planar,
    quaternion, momentum, velocity, omega,
):
    b = cuda.grid(1)
    if b >= motion.shape[0]:
        return
    if motion[b] != FREE:
        return
    inv_m = 1.0 / mass[b]
    for a in range(3):
        velocity[b, a] += (body_force[b, a] * inv_m + gravity[a]) * dt_half
    if planar:
        velocity[b, 2] = 0.0
        omega[b, 0] = 0.0
        omega[b, 1] = 0.0
        omega[b, 2] += body_torque[b, 2] / inertia_z[b] * dt_half
        return
    q0 = quaternion[b, 0]
    q1 = quaternion[b, 1]
    q2 = quaternion[b, 2]
    q3 = quaternion[b, 3]
    tx, ty, tz = quat_rotate_inverse(
        q0, q1, q2, q3, body_torque[b, 0], body_torque[b, 1], body_torque[b, 2]
    )
    dp = momentum_from_body_torque((q0, q1, q2, q3), tx, ty, tz)
    for a in range(4):
        momentum[b, a] += dt_half * dp[a]
    wx, wy, wz = space_omega(
        q0, q1, q2, q3, momentum[b, 0], momentum[b, 1], momentum[b, 2], momentum[b, 3],
        inertia[b, 0], inertia[b, 1], inertia[b, 2],
    )
    omega[b, 0] = wx
    omega[b, 1] = wy
    omega[b, 2] = wz


def kick_bodies(
    motion, body_force, body_torque, mass, inertia, inertia_z, gravity, dt_half, planar,
    quaternion, momentum, velocity, omega,
) -> None:
    """Half kick of free rigid bodies: translation and quaternion momentum.

    ``v += (F/m + g) dt/2``; ``p += dt/2 * 2 S(q) (0, R^T tau)`` (Miller et al. 2002). In planar
    mode the z force and the x, y torques are dropped and ``omega_z += tau_z / I_zz dt/2``.

    Args:
        motion: body motion code, shape (nb,) int64 (only FREE bodies are kicked).
        body_force, body_torque: shape (nb, 3) [N], [N m] (contacts + external, no gravity).
        mass: [kg], shape (nb,); inertia: principal moments (nb, 3) [kg m^2]; inertia_z: I_zz
            about the COM in the space frame (nb,) [kg m^2] (planar mode); gravity: (3,)
            [m/s^2]; dt_half [s]; planar.
        quaternion, momentum: orientation and conjugate momentum, shape (nb, 4).
        velocity, omega: in/out, shape (nb, 3) [m/s], [rad/s] (omega in the space frame).
    """
    nb = motion.shape[0]
    if nb:
        _kick_bodies_kernel[_blocks(nb), THREADS_PER_BLOCK](
            motion, body_force, body_torque, mass, inertia, inertia_z, gravity, float(dt_half),
            bool(planar), quaternion, momentum, velocity, omega,
        )


@cuda.jit
def _drift_bodies_kernel(motion, inertia, dt, planar, position, quaternion, momentum, velocity,
                         omega):
    b = cuda.grid(1)
    if b >= motion.shape[0]:
        return
    kind = motion[b]
    if kind == FIXED or kind == ELASTIC:
        return
    for a in range(3):
        position[b, a] += velocity[b, a] * dt
    q = (quaternion[b, 0], quaternion[b, 1], quaternion[b, 2], quaternion[b, 3])
    if kind == PRESCRIBED or planar:
        r = rotation_quaternion(omega[b, 0], omega[b, 1], omega[b, 2], dt)
        qr = quat_multiply(r[0], r[1], r[2], r[3], q[0], q[1], q[2], q[3])
        norm = math.sqrt(qr[0] * qr[0] + qr[1] * qr[1] + qr[2] * qr[2] + qr[3] * qr[3])
        for a in range(4):
            quaternion[b, a] = qr[a] / norm
        return
    p = (momentum[b, 0], momentum[b, 1], momentum[b, 2], momentum[b, 3])
    half = 0.5 * dt
    qa, pa = free_rotor_substep(3, half, inertia[b, 2], q, p)
    qb, pb = free_rotor_substep(2, half, inertia[b, 1], qa, pa)
    qc, pc = free_rotor_substep(1, dt, inertia[b, 0], qb, pb)
    qd, pd = free_rotor_substep(2, half, inertia[b, 1], qc, pc)
    qe, pe = free_rotor_substep(3, half, inertia[b, 2], qd, pd)
    for a in range(4):
        quaternion[b, a] = qe[a]
        momentum[b, a] = pe[a]
    wx, wy, wz = space_omega(
        qe[0], qe[1], qe[2], qe[3], pe[0], pe[1], pe[2], pe[3], inertia[b, 0], inertia[b, 1],
        inertia[b, 2],
    )
    omega[b, 0] = wx
    omega[b, 1] = wy
    omega[b, 2] = wz


def drift_bodies(motion, inertia, dt, planar, position, quaternion, momentum, velocity,
                 omega) -> None:
    """Drift of rigid bodies: ``x += v dt`` and the rotation over dt.

    Free bodies rotate by the NO_SQUISH splitting R3(h/2) R2(h/2) R1(h) R2(h/2) R3(h/2) (Miller et
    al. 2002, doi:10.1063/1.1473654), or about z in planar mode; prescribed bodies by the exact
    rotation of their given space-frame omega; fixed and QDEM bodies do not move here.

    Args:
        motion: body motion codes, shape (nb,) int64.
        inertia: principal moments, shape (nb, 3) [kg m^2].
        dt: [s]; planar: rotation about z only.
        position, quaternion, momentum, velocity, omega: body state (nb, 3|4) (in/out).
    """
    nb = motion.shape[0]
    if nb:
        _drift_bodies_kernel[_blocks(nb), THREADS_PER_BLOCK](
            motion, inertia, float(dt), bool(planar), position, quaternion, momentum, velocity,
            omega,
        )


@cuda.jit
def _update_body_spheres_kernel(
    rigid_spheres, body_id, body_offset, body_position, body_quaternion, body_velocity,
    body_omega, position, velocity, omega,
):
    k = cuda.grid(1)
    if k >= rigid_spheres.shape[0]:
        return
    s = rigid_spheres[k]
    b = body_id[s]
    rx, ry, rz = quat_rotate(
        body_quaternion[b, 0], body_quaternion[b, 1], body_quaternion[b, 2],
        body_quaternion[b, 3],
        body_offset[s, 0], body_offset[s, 1], body_offset[s, 2],
    )
    wx = body_omega[b, 0]
    wy = body_omega[b, 1]
    wz = body_omega[b, 2]
    position[s, 0] = body_position[b, 0] + rx
    position[s, 1] = body_position[b, 1] + ry
    position[s, 2] = body_position[b, 2] + rz
    velocity[s, 0] = body_velocity[b, 0] + (wy * rz - wz * ry)
    velocity[s, 1] = body_velocity[b, 1] + (wz * rx - wx * rz)
    velocity[s, 2] = body_velocity[b, 2] + (wx * ry - wy * rx)
    omega[s, 0] = wx
    omega[s, 1] = wy
    omega[s, 2] = wz


def update_body_spheres(
    rigid_spheres, body_id, body_offset, body_position, body_quaternion, body_velocity, body_omega,
    position, velocity, omega,
) -> None:
    """Sphere centres and velocities of rigid bodies: ``x_s = x_g + R r_s``, ``v_s = v_g + w x r``.

    Args:
        rigid_spheres: ids of spheres in rigid bodies, shape (nr,) int64.
        body_id: owning body of each sphere, shape (n,) int64.
        body_offset: sphere centre in the body principal frame, shape (n, 3) [m].
        body_position, body_quaternion, body_velocity, body_omega: body state, (nb, 3|4).
        position, velocity, omega: outputs for the rigid spheres, shape (n, 3) [m], [m/s], [rad/s].
    """
    nr = rigid_spheres.shape[0]
    if nr:
        _update_body_spheres_kernel[_blocks(nr), THREADS_PER_BLOCK](
            rigid_spheres, body_id, body_offset, body_position, body_quaternion, body_velocity,
            body_omega, position, velocity, omega,
        )


# ---- status reductions (one block, no atomics) ----------------------------------------------------

@cuda.jit
def _sphere_status_kernel(position, velocity, active, radius, overflow_seen, status):
    # Thread t folds spheres t, t + T, ...; then a shared-memory tree over the T partial results.
    lo = cuda.shared.array((3, SCAN_THREADS), float64)
    hi = cuda.shared.array((3, SCAN_THREADS), float64)
    rmax = cuda.shared.array(SCAN_THREADS, float64)
    bad = cuda.shared.array(SCAN_THREADS, float64)
    t = cuda.threadIdx.x
    for a in range(3):
        lo[a, t] = math.inf
        hi[a, t] = -math.inf
    rmax[t] = 0.0
    bad[t] = 0.0
    for i in range(t, position.shape[0], SCAN_THREADS):
        for a in range(3):
            x = position[i, a]
            v = velocity[i, a]
            if not (math.isfinite(x) and math.isfinite(v)):
                bad[t] = 1.0
            if active[i] != 0:
                lo[a, t] = min(lo[a, t], x)
                hi[a, t] = max(hi[a, t], x)
        if active[i] != 0:
            rmax[t] = max(rmax[t], radius[i])
    cuda.syncthreads()
    width = SCAN_THREADS // 2
    while width > 0:
        if t < width:
            for a in range(3):
                lo[a, t] = min(lo[a, t], lo[a, t + width])
                hi[a, t] = max(hi[a, t], hi[a, t + width])
            rmax[t] = max(rmax[t], rmax[t + width])
            bad[t] = max(bad[t], bad[t + width])
        cuda.syncthreads()
        width //= 2
    if t == 0:
        for a in range(3):
            status[a] = lo[a, 0]
            status[3 + a] = hi[a, 0]
        status[6] = rmax[0]
        status[7] = bad[0]
        status[8] = overflow_seen[0]


def sphere_status(position, velocity, active, radius, overflow_seen, status) -> None:
    """Bounding box of the active spheres, non-finite flag and the overflow flag in one array.

    Args:
        position, velocity: shape (n, 3) [m], [m/s]; active: shape (n,) uint8; radius: (n,) [m].
        overflow_seen: shape (1,) float64, 1 if any contact evaluation overflowed its capacity.
        status: output, shape (9,): lower corner (3) [m], upper corner (3) [m], largest active
            radius [m], 1 if any position or velocity is non-finite, the overflow flag.
    """
    _sphere_status_kernel[1, SCAN_THREADS](position, velocity, active, radius, overflow_seen,
                                           status)


@cuda.jit
def _note_overflow_kernel(overflow, overflow_seen):
    part = cuda.shared.array(SCAN_THREADS, float64)
    t = cuda.threadIdx.x
    part[t] = 0.0
    for i in range(t, overflow.shape[0], SCAN_THREADS):
        if overflow[i] != 0:
            part[t] = 1.0
    cuda.syncthreads()
    width = SCAN_THREADS // 2
    while width > 0:
        if t < width:
            part[t] = max(part[t], part[t + width])
        cuda.syncthreads()
        width //= 2
    if t == 0 and part[0] > 0.0:
        overflow_seen[0] = 1.0


def note_overflow(overflow, overflow_seen) -> None:
    """Set ``overflow_seen[0] = 1`` if any sphere's contact list overflowed (stays set).

    Args:
        overflow: per-sphere flags of the last contact evaluation, shape (n,) uint8.
        overflow_seen: in/out, shape (1,) float64.
    """
    _note_overflow_kernel[1, SCAN_THREADS](overflow, overflow_seen)


@cuda.jit
def _note_failure_kernel(alive, damage, step, first_failure):
    e = cuda.grid(1)
    if e < alive.shape[0] and alive[e] == 1 and damage[e] >= 1.0:
        cuda.atomic.compare_and_swap(first_failure, -1, step)


def note_failure(alive, damage, step: int, first_failure) -> None:
    """Set ``first_failure[0] = step`` if it is still -1 and an intact quadruple has failed (D = 1).

    Launched after every sub-step of an advance, so fracture is found on the device and the host
    reads one number per advance (``DemSystem._advance_device``).

    Args:
        alive: 1 if the quadruple is intact, shape (ne,) uint8.
        damage: D of the last element evaluation, shape (ne,) [-].
        step: index of the sub-step inside the advance.
        first_failure: in/out, shape (1,) int64, -1 while nothing failed.
    """
    if alive.shape[0]:
        _note_failure_kernel[_blocks(alive.shape[0]), THREADS_PER_BLOCK](
            alive, damage, step, first_failure)


#: columns of the float rows of ``collect_struck_contacts``
STRUCK_FLOAT_COLUMNS = 17


@cuda.jit
def _struck_contacts_kernel(spheres, body, contact_force, wall_force, count, partner, body_id,
                            position, velocity, radius, counter, rows_int, rows_float):
    i = cuda.grid(1)
    if i >= spheres.shape[0]:
        return
    s = spheres[i]
    f0 = contact_force[s, 0] - wall_force[s, 0]
    f1 = contact_force[s, 1] - wall_force[s, 1]
    f2 = contact_force[s, 2] - wall_force[s, 2]
    if f0 == 0.0 and f1 == 0.0 and f2 == 0.0:
        return
    for slot in range(count[s]):
        p = partner[s, slot]
        if p < 0 or body_id[p] == body:
            continue
        k = cuda.atomic.add(counter, 0, 1)
        if k >= rows_int.shape[0]:
            continue  # the host sees counter > capacity, grows the buffers and asks again
        rows_int[k, 0] = i
        rows_int[k, 1] = slot
        rows_int[k, 2] = s
        rows_int[k, 3] = p
        rows_float[k, 0] = f0
        rows_float[k, 1] = f1
        rows_float[k, 2] = f2
        for a in range(3):
            rows_float[k, 3 + a] = position[s, a]
            rows_float[k, 6 + a] = position[p, a]
            rows_float[k, 9 + a] = velocity[s, a]
            rows_float[k, 12 + a] = velocity[p, a]
        rows_float[k, 15] = radius[s]
        rows_float[k, 16] = radius[p]


def collect_struck_contacts(spheres, body: int, contact_force, wall_force, count, partner,
                            body_id, position, velocity, radius, counter, rows_int,
                            rows_float) -> None:
    """Compact the contacts of one body's spheres with other bodies' spheres into row buffers.

    The impact bookkeeping (``coupling.impact``) needs, after every fluid step, the few sphere
    pairs in contact on a struck body, not the whole sphere state: one thread per sphere of the
    body appends a row per contact partner of another body (for spheres whose contact force less
    their wall force is not zero), so the host reads a counter and k rows. Rows land in atomic
    order; the host sorts them by (place in ``spheres``, slot), the order of the CPU path.

    Args:
        spheres: the body's sphere indices, shape (m,).
        body: its body index.
        contact_force, wall_force: (n, 3) [N] of the last contact evaluation.
        count, partner: the contact lists of that evaluation, (n,) and (n, cap) (planes < 0).
        body_id: (n,). position: (n, 3) [m]. velocity: (n, 3) [m/s]. radius: (n,) [m].
        counter: in/out (1,) int64, zeroed by the caller; ends as the number of rows found.
        rows_int: out (capacity, 4) int64: place in ``spheres``, slot, sphere, partner.
        rows_float: out (capacity, 17): the sphere's contact force less its wall force (3) [N],
            position of sphere and partner (3 + 3) [m], their velocities (3 + 3) [m/s], their
            radii (1 + 1) [m].
    """
    if spheres.shape[0]:
        _struck_contacts_kernel[_blocks(spheres.shape[0]), THREADS_PER_BLOCK](
            spheres, body, contact_force, wall_force, count, partner, body_id, position,
            velocity, radius, counter, rows_int, rows_float)


# ---- array management (the CPU backend has the same names) ----------------------------------------

def to_device(array: np.ndarray, dtype=None):
    """Copy a host array to the device (C-contiguous, cast to ``dtype`` when given)."""
    return cuda.to_device(np.ascontiguousarray(array, dtype=dtype))


def to_host(array) -> np.ndarray:
    """Copy a device array to a new host array."""
    return array.copy_to_host()


def zeros(shape, dtype=np.float64):
    """A device array of zeros."""
    return cuda.to_device(np.zeros(shape, dtype=dtype))


def copy(array):
    """A device copy of a device array (no host round trip)."""
    out = cuda.device_array(array.shape, dtype=array.dtype)
    out.copy_to_device(array)
    return out


def fill_zero(array) -> None:
    """Set every element of a device array to zero (no host round trip)."""
    flat = array.reshape(array.size) if array.ndim > 1 else array
    if flat.shape[0]:
        _zero_kernel[_blocks(flat.shape[0]), THREADS_PER_BLOCK](flat)
