"""Scalar WCSPH physics: equation of state, pair terms, wall-pressure and coupling weights.

Every function is undecorated and in SI units; backends compile them for CPU (numba) and GPU
(numba-cuda). Notation inside pair terms follows SPH usage: a is the particle being updated,
b a neighbour, r_ab = x_a - x_b.

References:
    Monaghan (1994), J. Comput. Phys. 110, 399-406, doi:10.1006/jcph.1994.1034 (WCSPH, Tait EOS).
    Morris, Fox & Zhu (1997), J. Comput. Phys. 136, 214-226, doi:10.1006/jcph.1997.5776 (viscosity).
    Molteni & Colagrossi (2009), Comput. Phys. Commun. 180, 861-872,
    doi:10.1016/j.cpc.2008.12.004 (delta-SPH density diffusion).
    Adami, Hu & Adams (2012), J. Comput. Phys. 231, 7057-7075, doi:10.1016/j.jcp.2012.05.005
    (pressure of solid particles from the surrounding fluid).
    Fourtakas, Dominguez, Vacondio & Rogers (2019), Comput. Fluids 190, 346-361,
    doi:10.1016/j.compfluid.2019.06.009 (hydrostatic-consistent density diffusion).
    Sun, Colagrossi, Marrone & Zhang (2017), Comput. Methods Appl. Mech. Engrg. 315, 25-49,
    doi:10.1016/j.cma.2016.12.024 (delta-plus-SPH particle shifting).
    Lind, Xu, Stansby & Rogers (2012), J. Comput. Phys. 231, 1499-1523,
    doi:10.1016/j.jcp.2011.10.027 (free-surface detection and tangential shifting).
"""

import math


def tait_pressure(rho: float, rho0: float, b_tait: float) -> float:
    """Tait equation of state p = B [(rho/rho0)^7 - 1], B = c0^2 rho0 / 7 [Pa]."""
    ratio = rho / rho0
    r2 = ratio * ratio
    r3 = r2 * ratio
    return b_tait * (r3 * r3 * ratio - 1.0)


def tait_density(p: float, rho0: float, b_tait: float) -> float:
    """Inverse of the Tait EOS: rho = rho0 (1 + p/B)^(1/7) [kg/m^3]; p below -B is clipped."""
    base = 1.0 + p / b_tait
    if base < 1e-6:
        base = 1e-6
    return rho0 * math.pow(base, 1.0 / 7.0)


def pressure_pair_factor(p_a: float, rho_a: float, p_b: float, rho_b: float) -> float:
    """Symmetric pressure term p_a/rho_a^2 + p_b/rho_b^2 [m^5/(kg s^2)]; antisymmetric force."""
    return p_a / (rho_a * rho_a) + p_b / (rho_b * rho_b)


def morris_viscous_factor(
    mu_a: float, mu_b: float, rho_a: float, rho_b: float, r2: float, h: float
) -> float:
    """Morris (1997) laminar viscosity factor (mu_a + mu_b) / (rho_a rho_b (r^2 + 0.01 h^2)).

    The acceleration of a is sum_b m_b * factor * (r_ab . grad_a W_ab) * v_ab.
    """
    return (mu_a + mu_b) / (rho_a * rho_b * (r2 + 0.01 * h * h))


def monaghan_viscous_factor(
    v_dot_r: float, alpha: float, c0: float, h: float, rho_a: float, rho_b: float, r2: float
) -> float:
    """Monaghan (1992) artificial viscosity Pi_ab for approaching pairs (v_ab . r_ab < 0), else 0.

    Pi_ab = -alpha c0 h (v_ab . r_ab) / (rho_mean (r^2 + 0.01 h^2)); the acceleration of a gains
    -m_b Pi_ab grad_a W_ab. Off by default (alpha = 0); scenarios may use it to damp acoustic noise.

    References:
        Monaghan (1992), Annu. Rev. Astron. Astrophys. 30, 543-574,
        doi:10.1146/annurev.aa.30.090192.002551.
    """
    if v_dot_r >= 0.0:
        return 0.0
    return -alpha * c0 * h * v_dot_r / (0.5 * (rho_a + rho_b) * (r2 + 0.01 * h * h))


def pair_acceleration(
    p_a: float, rho_a: float, p_b: float, rho_b: float, m_b: float,
    rx: float, ry: float, rz: float, r2: float, vx: float, vy: float, vz: float,
    wx: float, wy: float, wz: float, fw: float, h: float, mu: float, alpha_av: float, c0: float,
) -> tuple[float, float, float]:
    """Acceleration of a from one neighbour b: pressure + artificial viscosity + laminar viscosity.

    dv_a/dt += -m_b (p_a/rho_a^2 + p_b/rho_b^2 + Pi_ab) grad_a W_ab
               + m_b (2 mu) (r_ab . grad_a W_ab) w_ab / (rho_a rho_b (r^2 + 0.01 h^2))
    with grad_a W_ab = fw r_ab. The one definition of the SPH pair force: every pass that needs it
    (fluid-fluid and fluid-solid momentum, the fluid's force on a solid) calls this function, so
    the force on a solid particle is bitwise minus m_f times this (momentum conservation needs the
    same operands in the same order on both sides of a pair).

    Args:
        p_a, rho_a, p_b, rho_b: pressures [Pa] and densities [kg/m^3] of a and b.
        m_b: mass of b [kg] (rho_s V_s for a solid particle).
        rx, ry, rz, r2: r_ab = x_a - x_b [m] and |r_ab|^2 [m^2].
        vx, vy, vz: v_a - v_b [m/s] (artificial viscosity).
        wx, wy, wz: v_a - w_b [m/s], w_b the velocity the laminar viscosity sees (v_b, or the
            Adami no-slip wall velocity 2 v_s - v~_s of a solid).
        fw: (dW/dr)/r of the kernel at |r_ab| [1/m^(dim+2)].
        h: smoothing length [m]; mu: dynamic viscosity [Pa s] (both particles).
        alpha_av: Monaghan coefficient (0 = off); c0: sound speed [m/s].

    Returns:
        (ax, ay, az) [m/s^2].
    """
    pf = pressure_pair_factor(p_a, rho_a, p_b, rho_b)
    if alpha_av != 0.0:
        pf += monaghan_viscous_factor(
            vx * rx + vy * ry + vz * rz, alpha_av, c0, h, rho_a, rho_b, r2
        )
    fp = m_b * pf * fw
    fv = m_b * morris_viscous_factor(mu, mu, rho_a, rho_b, r2, h) * fw * r2
    return -fp * rx + fv * wx, -fp * ry + fv * wy, -fp * rz + fv * wz


def delta_sph_factor(rho_a: float, rho_b: float, r2: float, h: float) -> float:
    """Molteni-Colagrossi density diffusion 2 (rho_a - rho_b) / (r^2 + 0.01 h^2).

    The density rate of a gains delta h c0 sum_b V_b * factor * (r_ab . grad_a W_ab).
    """
    return 2.0 * (rho_a - rho_b) / (r2 + 0.01 * h * h)


def fourtakas_diffusion_factor(
    rho_a: float, rho_b: float, p_b: float, g_dot_r: float, rho0: float, b_tait: float,
    r2: float, h: float,
) -> float:
    """Hydrostatic-consistent density diffusion 2 (rho_a - rho_a^H) / (r^2 + 0.01 h^2).

    The Molteni-Colagrossi term diffuses the whole density difference rho_a - rho_b, which under
    gravity includes the hydrostatic part: near a floor or a free surface it then drives a spurious
    flux that lifts particles and bends the pressure profile. Fourtakas et al. (2019) diffuse only
    the dynamic density, the difference minus its hydrostatic part. Here the hydrostatic part is
    evaluated through the Tait EOS around b's pressure: rho_a^H = T(p_b + rho0 g . r_ab), the
    density a would have in hydrostatic equilibrium with b (T = ``tait_density``, evaluated by
``hydrostatic_density``). It vanishes to
    round-off on the discrete hydrostatic start of this code (rho = T(rho0 g d)); Fourtakas et al.
    linearise it around p = 0 (their rho_ab^H = rho0 [(1 + rho0 g z_ab / B)^(1/7) - 1]), which
    differs by O((p/B)^2) and leaves a residual of order 1e-2 of the hydrostatic difference at
    p/B ~ 1e-2.

    The density rate of a gains delta h c0 sum_b V_b * factor * (r_ab . grad_a W_ab).

    Args:
        rho_a, rho_b: densities [kg/m^3]; p_b: pressure of b [Pa] (Tait of rho_b).
        g_dot_r: gravity . r_ab [m^2/s^2] (negative when a is above b).
        rho0: reference density [kg/m^3]; b_tait: Tait stiffness B [Pa].
        r2: |r_ab|^2 [m^2]; h: smoothing length [m].

    References:
        Fourtakas et al. (2019), doi:10.1016/j.compfluid.2019.06.009.
    """
    rho_hydro = hydrostatic_density(rho_b, p_b, rho0 * g_dot_r, rho0, b_tait)
    return 2.0 * (rho_a - rho_hydro) / (r2 + 0.01 * h * h)



def wall_pressure(
    sum_w: float, sum_pw: float, gx: float, gy: float, gz: float,
    sum_rx: float, sum_ry: float, sum_rz: float,
) -> float:
    """Pressure of a solid particle extrapolated from the fluid around it, clipped at 0.

    p_s = [sum_f p_f W_sf + (g - a_s) . sum_f rho_f r_sf W_sf] / sum_f W_sf (Adami et al. 2012,
    eq. 27), r_sf = x_s - x_f; the clip at 0 keeps solids from pulling fluid (no wall adhesion of
    splashes). A solid with no fluid neighbour (sum_w = 0) gets 0.

    Args:
        sum_w: sum_f W_sf [1/m^dim]; sum_pw: sum_f p_f W_sf [Pa/m^dim].
        gx, gy, gz: g - a_s, gravity minus the solid particle's acceleration [m/s^2].
        sum_rx, sum_ry, sum_rz: sum_f rho_f r_sf W_sf [kg/m^(2+dim)].

    References:
        Adami, Hu & Adams (2012), doi:10.1016/j.jcp.2012.05.005.
    """
    p = 0.0
    if sum_w > 0.0:
        p = (sum_pw + gx * sum_rx + gy * sum_ry + gz * sum_rz) / sum_w
        if p < 0.0:
            p = 0.0
    return p


def no_slip_wall_velocity(v_s: float, sum_vw: float, sum_w: float) -> float:
    """One component of the velocity the viscous term sees on a solid particle: 2 v_s - v~_s.

    v~_s = sum_f v_f W_sf / sum_f W_sf is the fluid velocity smoothed onto the solid particle, so
    the mean of the fluid and wall velocities across the wall is v_s (Adami et al. 2012, eq. 22).

    Args:
        v_s: the solid particle's velocity [m/s]; sum_vw: sum_f v_f W_sf [m/s per m^dim];
        sum_w: sum_f W_sf > 0 [1/m^dim].

    References:
        Adami, Hu & Adams (2012), doi:10.1016/j.jcp.2012.05.005.
    """
    return 2.0 * v_s - sum_vw / sum_w

#: Binomial coefficients of (1 + x)^(1/7) to x^5 (``hydrostatic_density``).
_SEVENTH_ROOT_SERIES = (1.0 / 7.0, -3.0 / 49.0, 13.0 / 343.0, -65.0 / 2401.0, 351.0 / 16807.0)


def hydrostatic_density(rho_b: float, p_b: float, dp: float, rho0: float, b_tait: float) -> float:
    """Tait density at the pressure p_b + dp: T(p_b + dp) = rho_b (1 + dp / (B + p_b))^(1/7).

    Across one kernel support x = dp / (B + p_b) is about 7 g 2h / c0^2 (below 0.02 for the
    scenarios here), so the root is its binomial series to x^5 (truncation below 2e-2 x^6, i.e.
    1e-12 at x = 0.02), a few multiplications instead of a ``pow`` per pair; beyond |x| = 0.05
    (near cavitation, p_b -> -B) it falls back to the EOS itself.

    Args:
        rho_b: density [kg/m^3] at the pressure p_b [Pa] (rho_b = T(p_b)).
        dp: the pressure difference [Pa]; rho0: reference density [kg/m^3]; b_tait: B [Pa].
    """
    x = dp / (b_tait + p_b)
    if x > 0.05 or x < -0.05:
        return tait_density(p_b + dp, rho0, b_tait)
    c1, c2, c3, c4, c5 = _SEVENTH_ROOT_SERIES
    return rho_b * (1.0 + x * (c1 + x * (c2 + x * (c3 + x * (c4 + x * c5)))))


#: Sun et al. (2017) anti-clustering term of the shifting law: 1 + R (W_ab / W(dx))^n.
SHIFT_TENSILE_R = 0.2
SHIFT_TENSILE_N = 4
#: Free-surface treatment: a particle whose kernel-gradient divergence of position
#: div r = -sum_b V_b r_ab . grad_a W_ab (= dim in the bulk) is below this fraction of dim has a
#: truncated kernel (the free surface or the layers within about h of it) and shifts only along
#: the surface. Lind et al. (2012) flag the surface itself at div r < 1.5 in 2-D (0.75 dim); 0.95
#: also catches the layers beneath it, whose concentration gradient points at the surface too
#: (Sun et al. 2017 treat that near-surface band tangentially for the same reason).
SHIFT_SURFACE_DIV_FRACTION = 0.95
#: Largest shift per step, in smoothing lengths (a safety cap; the law gives ~0.01 h).
SHIFT_MAX_PER_STEP_H = 0.1


def shifting_pair_weight(w: float, w_dx: float) -> float:
    """Anti-clustering weight 1 + R (W_ab / W(dx))^n of the shifting sum (R = 0.2, n = 4).

    Args:
        w: kernel value W(|r_ab|) [1/m^dim]; w_dx: W at the particle spacing [1/m^dim].

    References:
        Sun et al. (2017), doi:10.1016/j.cma.2016.12.024, eq. (8) (after Monaghan 2000).
    """
    q = w / w_dx
    q2 = q * q
    return 1.0 + SHIFT_TENSILE_R * q2 * q2


def shift_displacement(
    sx: float, sy: float, sz: float, gx: float, gy: float, gz: float, div_r: float,
    dim: float, coeff: float, max_shift: float,
) -> tuple[float, float, float]:
    """Particle shift dr = -coeff * S, tangential only where the kernel is cut by a free surface.

    S = sum_b V_b [1 + R (W_ab/W(dx))^n] grad_a W_ab (Sun et al. 2017, eq. 8) is the
    concentration gradient with the anti-clustering weight; coeff = A h U dt [m^2] (A = 4 is
    Sun et al.'s CFL Ma (2h)^2 written per step). Where div r < 0.95 dim the normal
    n = -G/|G| (G = sum_b V_b grad_a W_ab points into the fluid) is removed: dr <- dr - (dr.n) n
    (Lind et al. 2012, eq. 17, applied to the surface band). The magnitude is capped at max_shift.
    Masses are untouched, so the shift conserves mass exactly; a uniform lattice has S = 0.

    Args:
        sx, sy, sz: S [1/m]; gx, gy, gz: G [1/m]; div_r: div r [-]; dim: 2 or 3.
        coeff: A h U dt [m^2]; max_shift: cap on |dr| [m].

    Returns:
        (dx, dy, dz) [m].

    References:
        Sun et al. (2017), doi:10.1016/j.cma.2016.12.024; Lind et al. (2012),
        doi:10.1016/j.jcp.2011.10.027.
    """
    dx = -coeff * sx
    dy = -coeff * sy
    dz = -coeff * sz
    if div_r < SHIFT_SURFACE_DIV_FRACTION * dim:
        g2 = gx * gx + gy * gy + gz * gz
        if g2 <= 0.0:
            return 0.0, 0.0, 0.0  # an isolated particle: no surface direction, no shift
        dn = (dx * gx + dy * gy + dz * gz) / g2
        dx -= dn * gx
        dy -= dn * gy
        dz -= dn * gz
    d2 = dx * dx + dy * dy + dz * dz
    if d2 > max_shift * max_shift:
        scale = max_shift / math.sqrt(d2)
        dx *= scale
        dy *= scale
        dz *= scale
    return dx, dy, dz


def shift_taylor_weight(
    volume_b: float, fw: float, rx: float, ry: float, rz: float, dx: float, dy: float, dz: float,
) -> float:
    """Weight of neighbour b in the first-order re-interpolation of a field onto a shifted particle.

    A shift moves particle a by dr_a but leaves its density and velocity those of its old
    position. Re-interpolated to first order (the Taylor-series correction of the hydrodynamic
    variables after a shift, Xu, Stansby & Laurence 2009 and Lind et al. 2012), a field f becomes
    f_a + dr_a . (grad f)_a, with the difference-form SPH gradient
    (grad f)_a = sum_b V_b (f_b - f_a) grad_a W_ab (zero for a uniform field, first order in
    the interior; one-sided, i.e. shorter, where the kernel is cut). Hence

        f_a <- f_a + sum_b c_ab (f_b - f_a),   c_ab = V_b fw (r_ab . dr_a)

    with grad_a W_ab = fw r_ab. It is, to first order, the convective change dr_a . grad f
    that an arbitrary Lagrangian-Eulerian particle motion brings (Sun et al. 2019 add the
    corresponding ALE terms, with the shifting velocity dr_a / dt, to the continuity and momentum
    equations); applied to the density it keeps a shifted particle on the hydrostatic profile
    instead of carrying its old density to a new depth.

    Args:
        volume_b: V_b = m_b / rho_b [m^3]; fw: (dW/dr)/r at |r_ab| [1/m^(dim+2)].
        rx, ry, rz: r_ab = x_a - x_b [m]; dx, dy, dz: the shift dr_a [m].

    Returns:
        c_ab [-].

    References:
        Xu, Stansby & Laurence (2009), J. Comput. Phys. 228, 6703-6725,
        doi:10.1016/j.jcp.2009.05.032.
        Lind, Xu, Stansby & Rogers (2012), doi:10.1016/j.jcp.2011.10.027.
        Sun, Colagrossi, Marrone, Antuono & Zhang (2019), Comput. Methods Appl. Mech. Engrg. 348,
        912-934, doi:10.1016/j.cma.2019.01.045 (the consistent ALE terms of delta-plus-SPH).
    """
    return volume_b * fw * (rx * dx + ry * dy + rz * dz)


def solid_contact_weight(r: float, spacing: float) -> float:
    """Velocity-correction weight alpha(r) between a fluid particle and a solid particle.

    alpha = 1 when the fluid particle is inside the solid particle's own volume (r <= spacing/2)
    and 0 once it is a full spacing away (the rest distance of a fluid particle beside a wall),
    with a C1 smoothstep between, so the correction acts only on fluid that penetrates a solid.

    Args:
        r: fluid-solid distance [m].
        spacing: particle spacing [m].
    """
    s = (r - 0.5 * spacing) / (0.5 * spacing)
    if s <= 0.0:
        return 1.0
    if s >= 1.0:
        return 0.0
    return 1.0 - s * s * (3.0 - 2.0 * s)


# ---- porous zones: Darcy-Forchheimer drag of stones below the fluid resolution ---------------
#: Ergun (1952) constants of the packed-bed law (spheres, D the particle diameter).
ERGUN_LINEAR = 150.0
ERGUN_QUADRATIC = 1.75


def porous_drag_coefficients(
    porosity: float, diameter: float, nu: float, linear: float, quadratic: float
) -> tuple[float, float]:
    """Darcy-Forchheimer coefficients per unit mass of water, (a [1/s], b [1/m]), of a packed bed.

    The Ergun (1952) law for the pressure gradient along a steady, uniform flow through a bed of
    porosity n and grain (stone) diameter D, in the superficial (Darcy, filter) velocity q,

        -dp/dx = A mu (1-n)^2 / (n^3 D^2) q + B rho (1-n) / (n^3 D) q |q|,

    per unit mass: -(1/rho) dp/dx = a q + b |q| q with

        a = A nu (1-n)^2 / (n^3 D^2),    b = B (1-n) / (n^3 D).

    Ergun: A = 150, B = 1.75. van Gent (1995) writes the hydraulic gradient of rubble in the same
    form (I = a' q + b' |q| q, a' = a / g, b' = b / g) with alpha = A about 1000 and beta = B about
    1.1 for stationary flow and D the nominal diameter D_n50 = (M50 / rho_s)^(1/3).

    Args:
        porosity: n in (0, 1) [-]; diameter: D > 0 [m]; nu: kinematic viscosity [m^2/s].
        linear, quadratic: A (alpha) and B (beta) [-].

    References:
        Ergun (1952), Chem. Eng. Prog. 48, 89-94.
        van Gent (1995), Coastal Eng., doi:10.1016/0378-3839(95)00031-5.
    """
    solid = 1.0 - porosity
    n3 = porosity * porosity * porosity
    return (linear * nu * solid * solid / (n3 * diameter * diameter),
            quadratic * solid / (n3 * diameter))


def porous_zone_index(x0, x1, x2, zone_box, zone_profile, zone_vertices, vertical: int) -> int:
    """Index of the first porous zone that contains the point (x0, x1, x2), or -1.

    A zone k is the box zone_box[k] = (lo_0, lo_1, lo_2, hi_0, hi_1, hi_2) (half open,
    lo <= x < hi) cut, when zone_vertices[k] = m > 0, below the piecewise-linear top surface
    through the m vertices zone_profile[k, j] = (x_0, top) (x_0 non-decreasing, top the absolute
    coordinate along the ``vertical`` axis): a trapezoid, or a mound with berms. Where zones
    overlap the first one counts.

    Args:
        x0, x1, x2: position [m]; zone_box: (nz, 6) [m]; zone_profile: (nz, K, 2) [m];
        zone_vertices: (nz,) int64 vertex count (0 = a box); vertical: 1 (2-D) or 2 (3-D).
    """
    for k in range(zone_box.shape[0]):
        if (x0 < zone_box[k, 0] or x0 >= zone_box[k, 3] or x1 < zone_box[k, 1]
                or x1 >= zone_box[k, 4] or x2 < zone_box[k, 2] or x2 >= zone_box[k, 5]):
            continue
        m = zone_vertices[k]
        if m == 0:
            return k
        height = x1 if vertical == 1 else x2
        for j in range(m - 1):
            xa = zone_profile[k, j, 0]
            xb = zone_profile[k, j + 1, 0]
            if xb > xa and xa <= x0 <= xb:
                ya = zone_profile[k, j, 1]
                top = ya + (zone_profile[k, j + 1, 1] - ya) * (x0 - xa) / (xb - xa)
                if height < top:
                    return k
                break
    return -1


def porous_drag_velocity(
    vx: float, vy: float, vz: float, a: float, b: float, dt: float
) -> tuple[float, float, float]:
    """Velocity after one step of the Darcy-Forchheimer drag dv/dt = -(a + b |v|) v, implicit.

    Backward Euler for the drag alone: v_new (1 + a dt + b dt |v_new|) = v*, v* the velocity
    after the kick. v_new is parallel to v*, and its speed w solves b dt w^2 + (1 + a dt) w = |v*|:

        v_new = s v*,   s = 2 / (c + sqrt(c^2 + 4 b dt |v*|)),   c = 1 + a dt

    (the root in a form without cancellation; s = 1/c at b = 0). For every a, b, dt >= 0,
    0 < s <= 1 and w grows with |v*|: the update never reverses or amplifies a velocity
    (unconditionally stable and monotone), and a steady state of kick + drag satisfies
    a v + b |v| v = the kick's acceleration exactly, whatever the time step.

    Args:
        vx, vy, vz: v* [m/s]; a: linear coefficient [1/s]; b: quadratic coefficient [1/m];
        dt: time step [s].

    Returns:
        v_new (3 components) [m/s].
    """
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 1.0 + a * dt
    s = 2.0 / (c + math.sqrt(c * c + 4.0 * b * dt * speed))
    return vx * s, vy * s, vz * s


#: ``SphParameters.wall_correction``: the velocity correction with the solids adopts the whole
#: relative velocity ("full"), its normal part ("normal"), or the normal part of an approach
#: only ("approach"); the codes are what the kernels take (``correction_pair_velocity``)
WALL_CORRECTION = {"full": 0, "normal": 1, "approach": 2}


def correction_pair_velocity(
    w: float, ux: float, uy: float, uz: float, rx: float, ry: float, rz: float, r: float,
    mode: int,
) -> tuple[float, float, float]:
    """Velocity change of a fluid particle from one solid particle in the velocity correction.

    With u = v_s - v'_f (solid minus predicted fluid velocity) and e = r_fs / |r_fs| (from the
    solid particle to the fluid particle), weight w = alpha(r) V_s W_fs:

    - mode 0, full: w u, the fluid adopts the solid's velocity (Sakaguchi & Nishiura's method,
      DESIGN.md section 4): near a wall it also takes the tangential velocity away, a friction
      confined to fluid within one spacing of the solid particles, i.e. to a band that shrinks
      with dx;
    - mode 1, normal: w (u . e) e, the normal part only (a free-slip correction; the tangential
      stress of a wall is then the viscous term's, no-slip through ``wall_no_slip``);
    - mode 2, approach: w max(u . e, 0) e, the normal part of an approach only (u . e > 0 is
      the fluid moving into the solid particle): only what would penetrate is corrected.

    The solid side applies minus the same change times the fluid mass (momentum balances).

    Args:
        w: pair weight alpha V_s W_fs [-] (the cap of the summed weight, and its division within
            dx/2 of a solid particle, are applied outside).
        ux, uy, uz: u = v_s - v'_f [m/s].
        rx, ry, rz: r_fs = x_f - x_s [m]; r: |r_fs| > 0 [m].
        mode: 0, 1 or 2 (``WALL_CORRECTION``).

    Returns:
        (dvx, dvy, dvz) [m/s] before the cap factor.

    References:
        Nishiura, Sakaguchi & Aikawa (2017), doi:10.3390/ma10060615 (the velocity correction).
    """
    if mode == 0:
        return w * ux, w * uy, w * uz
    if r <= 0.0:
        return 0.0, 0.0, 0.0  # on top of the solid particle: no normal to project on
    un = (ux * rx + uy * ry + uz * rz) / r  # > 0: the fluid approaches the solid particle
    if mode == 2 and un < 0.0:
        return 0.0, 0.0, 0.0
    c = w * un / r
    return c * rx, c * ry, c * rz
