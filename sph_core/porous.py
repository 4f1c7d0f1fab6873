"""Porous zones: water through rubble whose stones are smaller than the fluid resolution.

Where the stones of a mound span fewer than about three particle spacings the SPH cannot resolve
the pores. A porous zone then stands for the stones: the fluid particles fill the zone as they fill
open water, and inside it they feel the Darcy-Forchheimer drag of the stones,
``fluid_math.porous_drag_coefficients`` (Ergun 1952, A = 150, B = 1.75, or van Gent 1995's
alpha, beta).

Which velocity the particles carry. The continuity equation in a zone is the open-water one (no
porosity in it), so volume is conserved with the particles filling the whole zone: the volume flux
through any section is v A, A the section's whole area. Across a zone's face that flux is
continuous, so the particle velocity in the zone is the discharge per unit of total area, i.e. the
superficial (Darcy, filter) velocity q = n u, u the pore (interstitial) velocity. The drag is
therefore written in q; reading the particle velocity as u instead would give a mound 1/n times
(2.5 times at n = 0.4) the discharge Ergun gives for the same head.

The momentum equation solved in a zone. The volume-averaged equations of van Gent (1995) and Liu
et al. (1999, eq. 2), in q with the pore pressure p,

    (1 + c_A)/n dq/dt + (1/n^2) (q . grad) q
        = -(1/rho) grad p + g + (nu/n) lap q - a q - b |q| q,

are solved as

    dq/dt + (q . grad) q = -(1/rho) grad p + g + nu lap q - a q - b |q| q,

i.e. with the SPH's own pressure, gravity and viscous terms unchanged and neglecting

- the added mass c_A = gamma (1 - n)/n (van Gent: gamma = 0.34) and the 1/n on the local
  inertia: in a zone the water answers a change of head about (1 + c_A)/n (about 4 at n = 0.4)
  times too fast. The time scale of that answer is 1/(a + 2 b |q|), below 0.1 s for rubble
  under a tsunami's seepage speeds, against wave periods of minutes;
- the 1/n^2 on the convective term and the 1/n on the macroscopic viscous term (both small
  beside the drag wherever the drag matters).

All three vanish in a steady, uniform flow, where the equation is Ergun's law
-(1/rho) dp/dx = a q + b |q| q exactly (``tests/validation/ergun_seepage``).

Time integration. After the kick v* = v + a_SPH dt, ``apply_porous_drag`` replaces v* by the
backward-Euler solution of dv/dt = -(a + b |v|) v (``fluid_math.porous_drag_velocity``): stable
and monotone for any coefficient and step, and it does not enter the force limit of the time step
(a zone of fine gravel has a of order 1e4 1/s, far beyond what an explicit step could carry).

Membership is decided at every step from the particle positions (``fluid_math.porous_zone_index``):
particles move in and out of a zone, and a per-particle coefficient array would have to be
rebuilt after the drift and carried through every cell sort; the test costs a few comparisons per
particle and zone. Zone shapes: boxes, and boxes cut below a piecewise-linear top surface over x
(a trapezoid, or a rubble mound's cross-section with berms).

References:
    Ergun (1952), Chem. Eng. Prog. 48, 89-94.
    van Gent (1995), Coastal Eng., doi:10.1016/0378-3839(95)00031-5.
    Liu, Lin, Chang & Sakakiyama (1999), J. Waterw. Port Coast. Ocean Eng. 125(6), 322-330,
    doi:10.1061/(ASCE)0733-950X(1999)125:6(322).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from sph_core import fluid_math, kernel_math

#: bound standing for "no limit" along an axis a zone does not cut (2-D z); float32-safe.
UNBOUNDED = 1.0e30


@dataclass(frozen=True)
class PorousZone:
    """One zone: a box, optionally cut below a top surface over x, with its drag coefficients.

    Attributes:
        lower, upper: (3,) corners of the zone's box [m] (use +-UNBOUNDED for an axis not cut).
        profile: ((x, top), ...) vertices of the top surface [m] (x non-decreasing, top the
            absolute coordinate along the vertical axis); empty for a box.
        linear: a [1/s]; quadratic: b [1/m] (``fluid_math.porous_drag_coefficients``).
        name: for messages.
    """

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    linear: float
    quadratic: float
    profile: tuple[tuple[float, float], ...] = ()
    name: str = ""


class PorousZones:
    """The porous zones of a fluid system, as the arrays ``apply_porous_drag`` takes.

    Set ``FluidSystem.porous_zones`` to an instance; ``FluidSystem.step`` calls ``apply`` right
    after the kick.

    Args:
        zones: the zones (the first zone containing a particle counts).
        dim: 2 or 3 (the vertical axis is y in 2-D, z in 3-D).
    """

    def __init__(self, zones: list[PorousZone], dim: int) -> None:
        if not zones:
            raise ValueError("PorousZones: expected at least one zone")
        self.zones = list(zones)
        self.vertical = 1 if dim == 2 else 2
        nz = len(zones)
        k_max = max(2, max(len(z.profile) for z in zones))
        self.box = np.zeros((nz, 6))
        self.profile = np.zeros((nz, k_max, 2))
        self.vertices = np.zeros(nz, dtype=np.int64)
        self.coef = np.zeros((nz, 2))
        for k, z in enumerate(zones):
            self.box[k, :3] = z.lower
            self.box[k, 3:] = z.upper
            if z.profile:
                self.profile[k, :len(z.profile)] = z.profile
                self.vertices[k] = len(z.profile)
            self.coef[k] = (z.linear, z.quadratic)
        self._device: tuple | None = None  # (kernels, dtype, arrays) of the last apply

    def arrays(self, kernels, dtype) -> tuple:
        """(box, profile, vertices, coef) on ``kernels``' device in ``dtype`` (cached)."""
        if self._device is None or self._device[0] is not kernels or self._device[1] != dtype:
            arrays = (kernels.to_device(self.box, dtype), kernels.to_device(self.profile, dtype),
                      kernels.to_device(self.vertices, np.int64),
                      kernels.to_device(self.coef, dtype))
            self._device = (kernels, dtype, arrays)
        return self._device[2]

    def apply(self, system, dt: float) -> None:
        """Implicit drag on ``system``'s fluid particles inside the zones for the step ``dt``."""
        f = system.fluid
        box, profile, vertices, coef = self.arrays(system.kernels, system.dtype)
        system.kernels.apply_porous_drag(f.position, f.velocity, f.tag, box, profile, vertices,
                                         coef, self.vertical, dt)

    def membership(self, position: np.ndarray) -> np.ndarray:
        """(n,) index of the zone holding each host point (3, n) [m], -1 outside."""
        out = np.empty(position.shape[1], dtype=np.int64)
        zone_membership(np.ascontiguousarray(position, dtype=np.float64), self.box, self.profile,
                        self.vertices, self.vertical, out)
        return out


_zone_index = numba.njit(inline="always", cache=True)(fluid_math.porous_zone_index)


@numba.njit(cache=True)
def zone_membership(position, zone_box, zone_profile, zone_vertices, vertical, out):
    """out[i] = ``fluid_math.porous_zone_index`` of the host point position[:, i] (3, n) [m]."""
    for i in range(position.shape[1]):
        out[i] = _zone_index(position[0, i], position[1, i], position[2, i], zone_box,
                             zone_profile, zone_vertices, vertical)


_kernel_w = numba.njit(inline="always", cache=True)(kernel_math.wendland_c2)
_drag_velocity = numba.njit(inline="always", cache=True)(fluid_math.porous_drag_velocity)
_drag_coefficients = numba.njit(inline="always", cache=True)(fluid_math.porous_drag_coefficients)


@numba.njit(cache=True)
def apply_drag_with_stones(f_pos, f_vel, f_mass, f_tag, zone_box, zone_profile, zone_vertices,
                           vertical, s_pos, s_vel, s_vol, bin_start, bin_stone, bin_lo, bin_size,
                           bin_n, period_y, h, norm, diameter, nu, linear, quadratic,
                           min_porosity, max_porosity, dt, s_force):
    """Darcy-Forchheimer drag between the fluid in a zone and the free stones in it, both ways.

    For a fluid particle i in the zone (``fluid_math.porous_zone_index``), the stones k within
    the kernel support give the local solid fraction phi_i = sum_k V_k W(r_ik, h) and the local
    stone velocity v_s = sum_k V_k W_ik v_k / phi_i (unresolved SPH-DEM, Robinson et al. 2014).
    With the porosity n_i = 1 - phi_i (clipped below at ``min_porosity``; no stone or n_i >=
    ``max_porosity``: no drag) the coefficients a(n_i), b(n_i) are
    ``fluid_math.porous_drag_coefficients``, and the velocity relative to the stones is
    updated implicitly (``fluid_math.porous_drag_velocity``): v = v_s + D(v* - v_s). The momentum
    the particle lost, m_i (v - v*), goes as a force to its stones in the shares V_k W_ik / phi_i:
    fluid and stones exchange it exactly (to round-off).

    One serial loop (each fluid particle adds to several stones): the sums run in particle and
    bin order, the same bits at any thread count.

    Args:
        f_pos, f_vel: (3, nf) fluid positions [m], velocities [m/s] (updated); f_mass: (nf,) [kg];
            f_tag: (nf,), a slot with tag != 0 (a mirror ghost) is skipped.
        zone_box, zone_profile, zone_vertices, vertical: the zone (``PorousZones`` arrays).
        s_pos, s_vel: (m, 3) stone centres of mass [m] and velocities [m/s]; s_vol: (m,) [m^3].
        bin_start: (nbx * nby + 1,) CSR offsets of the stones binned in x-y cells of bin_size
            (>= 2h) from bin_lo (2,); bin_stone: (m,) stone indices; bin_n: (2,) bins in x, y.
        period_y: the periodic length in y [m] (0: not periodic).
        h: smoothing length [m]; norm: the 3-D Wendland C2 constant.
        diameter: D [m]; nu: [m^2/s]; linear, quadratic: A, B [-] (van Gent: alpha, beta).
        dt: step [s]. s_force: (m, 3) [N], the stones' reaction (added to).

    Returns:
        (3,) the momentum the drag gave the fluid [kg m/s].

    References:
        Robinson, Ramaioli & Luding (2014), doi:10.1016/j.ijmultiphaseflow.2013.11.003.
    """
    support2 = 4.0 * h * h
    total = np.zeros(3)
    nbx, nby = bin_n[0], bin_n[1]
    count_y = 3 if (period_y <= 0.0 or nby >= 3) else nby
    for i in range(f_pos.shape[1]):
        if f_tag[i] != 0:
            continue
        x, y, z = f_pos[0, i], f_pos[1, i], f_pos[2, i]
        if _zone_index(x, y, z, zone_box, zone_profile, zone_vertices, vertical) < 0:
            continue
        cx = int(np.floor((x - bin_lo[0]) / bin_size[0]))
        cy = int(np.floor((y - bin_lo[1]) / bin_size[1]))
        phi = 0.0
        vsx = 0.0
        vsy = 0.0
        vsz = 0.0
        for pass_ in range(2):
            if pass_ == 1:
                if phi <= 0.0 or 1.0 - phi >= max_porosity:
                    break
                n_local = max(1.0 - phi, min_porosity)
                a, b = _drag_coefficients(n_local, diameter, nu, linear, quadratic)
                vsx /= phi
                vsy /= phi
                vsz /= phi
                rx, ry, rz = _drag_velocity(f_vel[0, i] - vsx, f_vel[1, i] - vsy,
                                            f_vel[2, i] - vsz, a, b, dt)
                m = f_mass[i]
                dpx = m * (vsx + rx - f_vel[0, i])
                dpy = m * (vsy + ry - f_vel[1, i])
                dpz = m * (vsz + rz - f_vel[2, i])
                f_vel[0, i] = vsx + rx
                f_vel[1, i] = vsy + ry
                f_vel[2, i] = vsz + rz
                total[0] += dpx
                total[1] += dpy
                total[2] += dpz
            for jx in range(max(cx - 1, 0), min(cx + 2, nbx)):
                for t in range(count_y):
                    if period_y > 0.0:  # fewer than 3 periodic bins: each once
                        jy = (cy - 1 + t) % nby if nby >= 3 else t
                    else:
                        jy = cy - 1 + t
                        if jy < 0 or jy >= nby:
                            continue
                    cell = jx * nby + jy
                    for q in range(bin_start[cell], bin_start[cell + 1]):
                        k = bin_stone[q]
                        ddx = x - s_pos[k, 0]
                        ddy = y - s_pos[k, 1]
                        if period_y > 0.0:
                            ddy -= period_y * np.floor(ddy / period_y + 0.5)
                        ddz = z - s_pos[k, 2]
                        r2 = ddx * ddx + ddy * ddy + ddz * ddz
                        if r2 >= support2:
                            continue
                        w = s_vol[k] * _kernel_w(np.sqrt(r2), h, norm)
                        if pass_ == 0:
                            phi += w
                            vsx += w * s_vel[k, 0]
                            vsy += w * s_vel[k, 1]
                            vsz += w * s_vel[k, 2]
                        else:
                            share = w / (phi * dt)
                            s_force[k, 0] -= share * dpx
                            s_force[k, 1] -= share * dpy
                            s_force[k, 2] -= share * dpz
    return total


def bin_stones(position: np.ndarray, support: float, x_range: tuple[float, float],
               y_range: tuple[float, float], periodic_y: bool):
    """x-y bins of stone centres (m, 3) for ``apply_drag_with_stones`` (cells >= ``support``).

    Returns:
        (bin_start, bin_stone, bin_lo (2,), bin_size (2,), bin_n (2,)).
    """
    lo = np.array([x_range[0] - support, y_range[0]])
    span = np.array([x_range[1] + support - lo[0], y_range[1] - y_range[0]])
    n = np.maximum(np.floor(span / support), 1).astype(np.int64)
    if not periodic_y:  # stones may sit a little outside the y range: room on both sides
        lo[1] -= support
        span[1] += 2.0 * support
        n[1] = max(int(span[1] // support), 1)
    size = span / n
    ix = np.clip(np.floor((position[:, 0] - lo[0]) / size[0]).astype(np.int64), 0, n[0] - 1)
    iy = np.floor((position[:, 1] - lo[1]) / size[1]).astype(np.int64)
    iy = iy % n[1] if periodic_y else np.clip(iy, 0, n[1] - 1)
    flat = ix * n[1] + iy
    order = np.argsort(flat, kind="stable").astype(np.int64)
    start = np.searchsorted(flat[order], np.arange(n[0] * n[1] + 1)).astype(np.int64)
    return start, order, lo, size, n
