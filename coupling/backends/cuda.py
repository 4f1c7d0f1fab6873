"""CUDA backend of the coupling: numba-cuda shells with the names of ``coupling.backends.cpu``.

Thread ``s`` (a solid slot), ``i`` (a local id) or ``b`` (a body) writes only what it owns, and
per-body sums run over the body's contiguous id range in id order, exactly as the CPU loops, so
float64 results agree with the CPU backend to round-off. No float atomics (``count_beyond``
counts with integer ones: an exact count). The no-slip wall velocity is part of ``sph_core``
(both backends). The leak check (``count_inside_bodies``) is an output and runs on host copies
with the CPU kernel. ``compute_body_centers`` has no CPU twin: the CPU system forms the (nb, 3)
reference points in Python, the GPU one keeps them on the device.

Importing this module imports ``numba.cuda``; the CPU path never imports it.
"""

from __future__ import annotations

import numpy as np
from numba import cuda

from coupling import coupling_math
from coupling.backends.cpu import DEM, FIXED, PRESCRIBED, SHAPE_BOX, SHAPE_CYLINDER, SHAPE_SPHERE
from particles.cuda import device_function
from sph_core.backends import cuda as sph_cuda

__all__ = ["DEM", "FIXED", "PRESCRIBED", "SHAPE_BOX", "SHAPE_CYLINDER", "SHAPE_SPHERE"]

THREADS_PER_BLOCK = sph_cuda.THREADS_PER_BLOCK
min_image = sph_cuda.min_image


fringe_rate = device_function(coupling_math.fringe_rate)
fringe_relaxed_velocity = device_function(coupling_math.fringe_relaxed_velocity)


def _blocks(n: int) -> int:
    return (n + THREADS_PER_BLOCK - 1) // THREADS_PER_BLOCK


@device_function
def wrap(x, lo, length, periodic):
    """x wrapped into [lo, lo + length) on a periodic axis."""
    if periodic:
        x = lo + (x - lo) % length
    return x


# ---- kinematics and loads -------------------------------------------------------------------------

@cuda.jit
def _update_solid_kinematics_kernel(
    ids, tag, id0, ref_position, sphere_of, body_kind, body_disp, body_vel, body_acc,
    dem_pos, dem_vel, inv_dt, grid_lo, box_len, periodic, s_pos, s_vel, s_acc,
):
    s = cuda.grid(1)
    if s >= ids.shape[0]:
        return
    b = tag[s]
    if b < 0:
        return
    kind = body_kind[b]
    i = ids[s] - id0
    if kind == PRESCRIBED:
        for k in range(3):
            s_pos[k, s] = wrap(ref_position[k, i] + body_disp[b, k], grid_lo[k], box_len[k],
                               periodic[k])
            s_vel[k, s] = body_vel[b, k]
            s_acc[k, s] = body_acc[b, k]
    elif kind == DEM:
        j = sphere_of[i]
        for k in range(3):
            s_pos[k, s] = wrap(dem_pos[j, k], grid_lo[k], box_len[k], periodic[k])
            v_new = dem_vel[j, k]
            s_acc[k, s] = (v_new - s_vel[k, s]) * inv_dt
            s_vel[k, s] = v_new


def update_solid_kinematics(
    ids, tag, id0, ref_position, sphere_of, body_kind, body_disp, body_vel, body_acc,
    dem_pos, dem_vel, inv_dt, grid_lo, box_len, periodic, s_pos, s_vel, s_acc,
) -> None:
    """Position, velocity and acceleration of every solid particle from its body.

    Prescribed: x = x_ref + d_b(t), v = v_b(t), a = a_b(t). DEM: x and v = v_g + omega x r of the
    particle's sphere, a = (v^{n+1} - v^n) / dt (0 when inv_dt = 0). Walls (tag < 0) and fixed
    bodies are left as they are. Periodic axes are wrapped.

    Args:
        ids, tag: (ns,) int64 persistent id and body index (-1 = wall) of each slot.
        id0: smallest solid id. ref_position: (3, ns) [m] initial positions by local id.
        sphere_of: (ns,) int64 DEM sphere of each local id (-1: none).
        body_kind: (nb,) int64; body_disp, body_vel, body_acc: (nb, 3) [m], [m/s], [m/s^2].
        dem_pos, dem_vel: (n_spheres, 3) [m], [m/s].
        inv_dt: 1 / dt [1/s] of the step just taken, 0 to set a = 0.
        grid_lo, box_len: (3,) [m]; periodic: (3,) int64.
        s_pos, s_vel, s_acc: (3, ns) updated in place.
    """
    ns = ids.shape[0]
    if ns:
        _update_solid_kinematics_kernel[_blocks(ns), THREADS_PER_BLOCK](
            ids, tag, int(id0), ref_position, sphere_of, body_kind, body_disp, body_vel,
            body_acc, dem_pos, dem_vel, float(inv_dt), grid_lo, box_len, periodic, s_pos,
            s_vel, s_acc,
        )


@cuda.jit
def _scatter_external_force_kernel(ids, tag, id0, sphere_of, body_kind, solid_force,
                                   external_force):
    s = cuda.grid(1)
    if s >= ids.shape[0]:
        return
    b = tag[s]
    if b < 0 or body_kind[b] != DEM:
        return
    j = sphere_of[ids[s] - id0]
    for k in range(3):
        external_force[j, k] = solid_force[k, s]


def scatter_external_force(ids, tag, id0, sphere_of, body_kind, solid_force,
                           external_force) -> None:
    """external_force[sphere] = force of the fluid on the solid particle of that sphere [N].

    Args:
        ids, tag: (ns,) int64; id0: smallest solid id; sphere_of: (ns,) int64 by local id;
        body_kind: (nb,) int64; solid_force: (3, ns) [N] by slot; external_force:
        (n_spheres, 3) [N] (one writer each).
    """
    ns = ids.shape[0]
    if ns:
        _scatter_external_force_kernel[_blocks(ns), THREADS_PER_BLOCK](
            ids, tag, int(id0), sphere_of, body_kind, solid_force, external_force)


@cuda.jit
def _scatter_by_id_kernel(ids, id0, slot_values, out):
    s = cuda.grid(1)
    if s >= ids.shape[0]:
        return
    i = ids[s] - id0
    for k in range(slot_values.shape[0]):
        out[k, i] = slot_values[k, s]


def scatter_by_id(ids, id0, slot_values, out) -> None:
    """out[:, ids[s] - id0] = slot_values[:, s] for (3, ns) arrays (slot order -> id order)."""
    ns = ids.shape[0]
    if ns:
        _scatter_by_id_kernel[_blocks(ns), THREADS_PER_BLOCK](ids, int(id0), slot_values, out)


@cuda.jit
def _count_beyond_kernel(position, axis, limit, counter):
    i = cuda.grid(1)
    if i < position.shape[1] and not position[axis, i] <= limit:
        cuda.atomic.add(counter, 0, 1)


_counter = []  # one device integer, allocated on first use


def count_beyond(position, axis, limit) -> int:
    """Number of particles whose ``position[axis]`` is not <= ``limit`` (past it, or NaN).

    An integer count (atomic adds, the same on every run): one number comes back to the host
    instead of the positions (the damage monitor's outflow sink asks every step).

    Args:
        position: (3, n) device array [m]. axis: 0, 1 or 2. limit: [m].
    """
    n = position.shape[1]
    if n == 0:
        return 0
    if not _counter:
        _counter.append(cuda.to_device(np.zeros(1, dtype=np.int64)))
    counter = _counter[0]
    counter.copy_to_device(np.zeros(1, dtype=np.int64))
    _count_beyond_kernel[_blocks(n), THREADS_PER_BLOCK](position, axis, limit, counter)
    return int(counter.copy_to_host()[0])


@cuda.jit
def _reduce_body_loads_kernel(
    body_first, body_count, force_by_id, position_by_id, body_center, box_len, periodic,
    force, torque,
):
    b = cuda.grid(1)
    if b >= body_first.shape[0]:
        return
    fx = 0.0
    fy = 0.0
    fz = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for i in range(body_first[b], body_first[b] + body_count[b]):
        rx = min_image(position_by_id[0, i] - body_center[b, 0], box_len[0], periodic[0])
        ry = min_image(position_by_id[1, i] - body_center[b, 1], box_len[1], periodic[1])
        rz = min_image(position_by_id[2, i] - body_center[b, 2], box_len[2], periodic[2])
        f0 = force_by_id[0, i]
        f1 = force_by_id[1, i]
        f2 = force_by_id[2, i]
        fx += f0
        fy += f1
        fz += f2
        tx += ry * f2 - rz * f1
        ty += rz * f0 - rx * f2
        tz += rx * f1 - ry * f0
    force[b, 0] = fx
    force[b, 1] = fy
    force[b, 2] = fz
    torque[b, 0] = tx
    torque[b, 1] = ty
    torque[b, 2] = tz


def reduce_body_loads(
    body_first, body_count, force_by_id, position_by_id, body_center, box_len, periodic,
    force, torque,
) -> None:
    """Force and torque of the fluid on every body, summed over its ids in id order.

    F_b = sum_s f_s, T_b = sum_s (x_s - c_b) x f_s (minimum image on periodic axes).

    Args:
        body_first, body_count: (nb,) int64 first local id and number of particles of each body.
        force_by_id, position_by_id: (3, ns) [N], [m] by local id.
        body_center: (nb, 3) reference point of the torque [m].
        box_len: (3,) [m]; periodic: (3,) int64.
        force, torque: (nb, 3) outputs [N], [N m].
    """
    nb = body_first.shape[0]
    if nb:
        _reduce_body_loads_kernel[_blocks(nb), THREADS_PER_BLOCK](
            body_first, body_count, force_by_id, position_by_id, body_center, box_len, periodic,
            force, torque)


@cuda.jit
def _body_centers_kernel(body_kind, body_center, body_disp, dem_body, dem_body_position, out):
    b = cuda.grid(1)
    if b >= body_kind.shape[0]:
        return
    for k in range(3):
        if body_kind[b] == DEM:
            out[b, k] = dem_body_position[dem_body[b], k]
        else:
            out[b, k] = body_center[b, k] + body_disp[b, k]


def compute_body_centers(body_kind, body_center, body_disp, dem_body, dem_body_position,
                         out) -> None:
    """Reference point of every body: the DEM centre of mass, else centre + displacement [m].

    Args:
        body_kind: (nb,) int64; body_center, body_disp: (nb, 3) [m]; dem_body: (nb,) int64 DEM
            body of "dem" bodies; dem_body_position: (n_dem_bodies, 3) [m]; out: (nb, 3) [m].
    """
    nb = body_kind.shape[0]
    if nb:
        _body_centers_kernel[_blocks(nb), THREADS_PER_BLOCK](
            body_kind, body_center, body_disp, dem_body, dem_body_position, out)


# ---- fringe (relaxation) zone -----------------------------------------------------------------

@cuda.jit
def _relax_velocity_fringe_kernel(
    f_pos, f_vel, target, axis, start, length, rise, rate_max, box_len, periodic, dt,
):
    a = cuda.grid(1)
    if a >= f_pos.shape[1]:
        return
    rate = fringe_rate(f_pos[axis, a], start, length, rise, rate_max, box_len, periodic)
    if rate > 0.0:
        for k in range(3):
            f_vel[k, a] = fringe_relaxed_velocity(f_vel[k, a], target[k], rate, dt)


def relax_velocity_fringe(
    f_pos, f_vel, target, axis, start, length, rise, rate_max, box_len, periodic, dt,
) -> None:
    """Relax the fluid velocity towards the free stream inside a fringe band (one axis).

    v <- v + (1 - exp(-lambda(x) dt)) (U - v), lambda(x) from ``coupling_math.fringe_rate``.

    Args:
        f_pos: (3, nf) fluid positions [m]; f_vel: (3, nf) fluid velocities [m/s], in place.
        target: (3,) free-stream velocity U [m/s] (device array).
        axis: streamwise axis; start, length, rise: band start, width, ramp width [m].
        rate_max: 1 / tau_f [1/s]; box_len: box length along ``axis`` [m]; periodic: 0/1; dt [s].

    References:
        Nordstrom, Nordin & Henningson (1999), SIAM J. Sci. Comput. 20(4), 1365-1393,
        doi:10.1137/S1064827596310251.
    """
    nf = f_pos.shape[1]
    if nf:
        _relax_velocity_fringe_kernel[_blocks(nf), THREADS_PER_BLOCK](
            f_pos, f_vel, target, int(axis), float(start), float(length), float(rise),
            float(rate_max), float(box_len), int(periodic), float(dt))
