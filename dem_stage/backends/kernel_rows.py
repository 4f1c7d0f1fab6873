"""What one iteration of a DEM kernel does (sphere i, ...), written once for both backends.

The CPU backend runs ``for i in prange(n): <kernel>_row(i, ...)`` and the CUDA backend one thread
per i calling the same function: each backend compiles these plain functions with
``particles.compile.compile_in_order`` (``numba.njit(inline="always")`` or
``cuda.jit(device=True)``), with its compiled versions of the ``*_math`` functions they call. The
arguments are those of the kernel of the same name (shapes and units in
``backends.cpu.compute_contact_forces``). Iteration i writes only the rows of sphere i.

Importing this module needs no numba: the functions run as plain Python (the names they call are
the ``*_math`` functions), which is how the compiled versions are checked against each other.
"""

from __future__ import annotations

import math

from ..contact_math import (
    carry_tangential_spring,
    contact_point_velocity,
    normal_force,
    tangential_force,
)

# ---- contacts -------------------------------------------------------------------------------------


def is_bonded(i, j, bond_ptr, bond_partner, bond_count):
    """True if spheres i and j share an intact lattice bond (CSR of bonds, intact count > 0)."""
    for b in range(bond_ptr[i], bond_ptr[i + 1]):
        if bond_partner[b] == j:
            return bond_count[b] > 0
    return False


def plane_gap(x, y, z, plane_point, plane_normal, p):
    """Signed distance of the point (x, y, z) from plane p, positive on its free side [m]."""
    return (
        (x - plane_point[p, 0]) * plane_normal[p, 0]
        + (y - plane_point[p, 1]) * plane_normal[p, 1]
        + (z - plane_point[p, 2]) * plane_normal[p, 2]
    )


def collect_contacts(
    i, position, radius, inv_mass, body_id, body_self_contact, bond_ptr, bond_partner,
    bond_count, cell_of, cell_start, sorted_index, n_cx, n_cy, n_cz, plane_point, plane_normal,
    hist_partner_new, overflow,
):
    """Contacts of sphere i into ``hist_partner_new[i]`` (planes as ``-1 - p``), sorted by key.

    Candidates are the planes, then the spheres of the 27 cells around i that overlap it, skipping
    pairs that cannot move (both fixed), spheres of the same rigid or unbreakable body and bonded
    pairs of a QDEM body. The insertion sort by partner key makes the summation order independent
    of the cells and the threads. Sets ``overflow[i]`` when more than the capacity are found.

    Returns:
        The number of contacts stored (at most the capacity).
    """
    capacity = hist_partner_new.shape[1]
    xi = position[i, 0]
    yi = position[i, 1]
    zi = position[i, 2]
    ri = radius[i]
    count = 0
    for p in range(plane_point.shape[0]):
        gap = plane_gap(xi, yi, zi, plane_point, plane_normal, p)
        if gap < ri and inv_mass[i] > 0.0:
            if count < capacity:
                hist_partner_new[i, count] = -1 - p
                count += 1
            else:
                overflow[i] = 1
    c = cell_of[i]
    cz0 = c % n_cz
    cy0 = (c // n_cz) % n_cy
    cx0 = c // (n_cz * n_cy)
    bi = body_id[i]
    for cx in range(max(cx0 - 1, 0), min(cx0 + 2, n_cx)):
        for cy in range(max(cy0 - 1, 0), min(cy0 + 2, n_cy)):
            for cz in range(max(cz0 - 1, 0), min(cz0 + 2, n_cz)):
                cell = (cx * n_cy + cy) * n_cz + cz
                for s in range(cell_start[cell], cell_start[cell + 1]):
                    j = sorted_index[s]
                    if j == i:
                        continue
                    if inv_mass[i] + inv_mass[j] == 0.0:
                        continue
                    dx = position[j, 0] - xi
                    dy = position[j, 1] - yi
                    dz = position[j, 2] - zi
                    reach = ri + radius[j]
                    if dx * dx + dy * dy + dz * dz >= reach * reach:
                        continue
                    if body_id[j] == bi:
                        if body_self_contact[bi] == 0:
                            continue
                        if is_bonded(i, j, bond_ptr, bond_partner, bond_count):
                            continue
                    if count < capacity:
                        hist_partner_new[i, count] = j
                        count += 1
                    else:
                        overflow[i] = 1
    for a in range(1, count):
        key = hist_partner_new[i, a]
        b = a - 1
        while b >= 0 and hist_partner_new[i, b] > key:
            hist_partner_new[i, b + 1] = hist_partner_new[i, b]
            b -= 1
        hist_partner_new[i, b + 1] = key
    return count


def compute_contact_forces_row(
    i, position, velocity, omega, radius, inv_mass, compliance, shear_compliance, body_id,
    body_self_contact, active, bond_ptr, bond_partner, bond_count, cell_of, cell_start,
    sorted_index, n_cx, n_cy, n_cz, plane_point, plane_normal, law, linear_stiffness, damping,
    stiffness_ratio, friction, dt, hist_count_old, hist_partner_old, hist_xi_old, hist_count_new,
    hist_partner_new, hist_xi_new, force, torque, overflow, max_overlap, max_overlap_partner,
    wall_force,
):
    """Contact force and torque on sphere i (``compute_contact_forces``, one sphere).

    Per contact (in partner order): the normal, overlap and effective properties (sphere or
    plane), the contact-point velocities (``contact_point_velocity``), the normal force
    (``normal_force``), the spring carried over by partner key from ``hist_*_old``
    (``carry_tangential_spring``), the tangential force with its Coulomb cap and slip reset
    (``tangential_force``); the force on i is ``-f_n n + F_t``, its torque ``(l_i n) x F``. Both
    spheres of a pair evaluate the same operations on exactly negated vectors, so their forces
    are exactly opposite.
    """
    force[i, 0] = 0.0
    force[i, 1] = 0.0
    force[i, 2] = 0.0
    torque[i, 0] = 0.0
    torque[i, 1] = 0.0
    torque[i, 2] = 0.0
    wall_force[i, 0] = 0.0
    wall_force[i, 1] = 0.0
    wall_force[i, 2] = 0.0
    overflow[i] = 0
    max_overlap[i] = 0.0
    max_overlap_partner[i] = 0
    hist_count_new[i] = 0
    if active[i] == 0:
        return
    count = collect_contacts(
        i, position, radius, inv_mass, body_id, body_self_contact, bond_ptr, bond_partner,
        bond_count, cell_of, cell_start, sorted_index, n_cx, n_cy, n_cz, plane_point,
        plane_normal, hist_partner_new, overflow,
    )
    hist_count_new[i] = count
    xi = position[i, 0]
    yi = position[i, 1]
    zi = position[i, 2]
    ri = radius[i]
    old = 0
    n_old = hist_count_old[i]
    fx = 0.0
    fy = 0.0
    fz = 0.0
    wfx = 0.0
    wfy = 0.0
    wfz = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for a in range(count):
        key = hist_partner_new[i, a]
        if key < 0:
            p = -1 - key
            nx = -plane_normal[p, 0]
            ny = -plane_normal[p, 1]
            nz = -plane_normal[p, 2]
            delta = ri - plane_gap(xi, yi, zi, plane_point, plane_normal, p)
            r_star = ri
            e_star = 1.0 / compliance[i]
            g_star = 1.0 / shear_compliance[i]
            m_star = 1.0 / inv_mass[i]
            vjx = 0.0
            vjy = 0.0
            vjz = 0.0
            smaller = ri
        else:
            j = key
            dx = position[j, 0] - xi
            dy = position[j, 1] - yi
            dz = position[j, 2] - zi
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            nx = dx / dist
            ny = dy / dist
            nz = dz / dist
            rj = radius[j]
            delta = ri + rj - dist
            r_star = ri * rj / (ri + rj)
            e_star = 1.0 / (compliance[i] + compliance[j])
            g_star = 1.0 / (shear_compliance[i] + shear_compliance[j])
            m_star = 1.0 / (inv_mass[i] + inv_mass[j])
            vjx, vjy, vjz = contact_point_velocity(
                velocity[j, 0], velocity[j, 1], velocity[j, 2], omega[j, 0], omega[j, 1],
                omega[j, 2], -(rj - 0.5 * delta), nx, ny, nz,
            )
            smaller = min(ri, rj)
        if delta / smaller > max_overlap[i]:
            max_overlap[i] = delta / smaller
            max_overlap_partner[i] = key
        li = ri - 0.5 * delta
        vix, viy, viz = contact_point_velocity(
            velocity[i, 0], velocity[i, 1], velocity[i, 2], omega[i, 0], omega[i, 1],
            omega[i, 2], li, nx, ny, nz,
        )
        # Relative velocity of i's contact point with respect to j's.
        ux = vix - vjx
        uy = viy - vjy
        uz = viz - vjz
        delta_dot = ux * nx + uy * ny + uz * nz
        f_n = normal_force(law, delta, delta_dot, e_star, r_star, m_star, linear_stiffness,
                           damping)
        # Spring from the previous evaluation (both lists sorted: a moving pointer).
        while old < n_old and hist_partner_old[i, old] < key:
            old += 1
        sx = 0.0
        sy = 0.0
        sz = 0.0
        if old < n_old and hist_partner_old[i, old] == key:
            sx, sy, sz = carry_tangential_spring(
                hist_xi_old[i, old, 0], hist_xi_old[i, old, 1], hist_xi_old[i, old, 2],
                nx, ny, nz,
            )
        ftx, fty, ftz, sx, sy, sz = tangential_force(
            law, delta, sx, sy, sz, ux - delta_dot * nx, uy - delta_dot * ny,
            uz - delta_dot * nz, dt, f_n, g_star, r_star, m_star, linear_stiffness,
            stiffness_ratio, damping, friction,
        )
        hist_xi_new[i, a, 0] = sx
        hist_xi_new[i, a, 1] = sy
        hist_xi_new[i, a, 2] = sz
        # Force on i: normal repulsion along -n plus the tangential force.
        cfx = -f_n * nx + ftx
        cfy = -f_n * ny + fty
        cfz = -f_n * nz + ftz
        fx += cfx
        fy += cfy
        fz += cfz
        if key < 0:
            wfx += cfx
            wfy += cfy
            wfz += cfz
        lix = li * nx
        liy = li * ny
        liz = li * nz
        tx += liy * cfz - liz * cfy
        ty += liz * cfx - lix * cfz
        tz += lix * cfy - liy * cfx
    force[i, 0] = fx
    force[i, 1] = fy
    force[i, 2] = fz
    wall_force[i, 0] = wfx
    wall_force[i, 1] = wfy
    wall_force[i, 2] = wfz
    torque[i, 0] = tx
    torque[i, 1] = ty
    torque[i, 2] = tz


#: What a backend compiles, callees first (``particles.compile.compile_in_order``).
COMPILE_ORDER = (
    tangential_force.__globals__["tangential_stiffness"],
    tangential_force.__globals__["tangential_damping"],
    tangential_force.__globals__["coulomb_scale"],
    normal_force,
    contact_point_velocity,
    carry_tangential_spring,
    tangential_force,
    is_bonded,
    plane_gap,
    collect_contacts,
    compute_contact_forces_row,
)
