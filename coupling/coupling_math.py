"""Scalar SPH-DEM coupling physics: rigid-body point velocity, prescribed motion, drag coefficient.

Prescribed motions: a sine-modulated wall velocity, and the Goring (1978) piston wavemaker of a
solitary wave (``goring_paddle_motion``).

Undecorated functions in SI units; ``coupling.backends.cpu`` compiles the ones used per particle.

The interaction itself (DESIGN.md section 4) is evaluated by ``sph_core`` so that the fluid and the
solid side of every pair use bitwise the same operands:

* predictor v'_f = v_f^n + (g + pressure + viscous terms) dt,
* velocity correction f_sf = alpha(r) (v_s - v'_f) / dt, applied as
  v_f^{n+1} = v'_f + sum_s alpha(r_fs) V_s W_fs (v_s - v'_f) (the summed weight capped at 1, and
  divided out, so that the particle adopts the weighted solid velocity, when it is within dx/2
  of a solid particle), with
  the opposite impulse m_f alpha V_s W_fs (v'_f - v_s) on the solid particle s,
* alpha(r) = 1 for r <= dx/2 (the fluid particle is inside the solid particle's own volume),
  1 - 3 s^2 + 2 s^3 with s = (r - dx/2) / (dx/2) for dx/2 < r < dx (C1 smoothstep), and 0 for
  r >= dx, the rest distance of fluid beside a wall: the correction acts only on fluid that
  penetrates a solid, so laminar no-slip flow is governed by the viscous term alone
  (``sph_core.fluid_math.solid_contact_weight``).

References:
    Sakaguchi & Nishiura, velocity-correction SPH-DEM interaction (the source talk's method).
    Adami, Hu & Adams (2012), J. Comput. Phys. 231, 7057-7075, doi:10.1016/j.jcp.2012.05.005.
    Goring, D. G. (1978), PhD thesis, Caltech, doi:10.7907/NHM1-E560 (solitary-wave paddle).
"""

import math


def rigid_point_velocity(
    vx: float, vy: float, vz: float, wx: float, wy: float, wz: float,
    rx: float, ry: float, rz: float,
) -> tuple[float, float, float]:
    """Velocity v_g + omega x r of a point of a rigid body [m/s].

    Args:
        vx, vy, vz: centre-of-mass velocity v_g [m/s].
        wx, wy, wz: angular velocity omega [rad/s] (space frame).
        rx, ry, rz: offset r_gs of the point from the centre of mass [m].
    """
    return (vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx)


def moment(
    rx: float, ry: float, rz: float, fx: float, fy: float, fz: float,
) -> tuple[float, float, float]:
    """Moment r x f [N m] of the force f [N] applied at r [m] from the reference point."""
    return ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx

def prescribed_velocity(mean: float, amplitude: float, period: float, t: float) -> float:
    """One component of a prescribed wall velocity v(t) = mean + amplitude sin(2 pi t / period).

    Args:
        mean: constant part [m/s]; amplitude: oscillating part [m/s]; period: [s] (<= 0: none).
        t: time [s].
    """
    if period <= 0.0:
        return mean
    return mean + amplitude * math.sin(2.0 * math.pi * t / period)


def prescribed_displacement(mean: float, amplitude: float, period: float, t: float) -> float:
    """Exact integral of ``prescribed_velocity`` from 0 to t [m] (no drift of a piston)."""
    if period <= 0.0:
        return mean * t
    omega = 2.0 * math.pi / period
    return mean * t + amplitude * (1.0 - math.cos(omega * t)) / omega


def prescribed_acceleration(amplitude: float, period: float, t: float) -> float:
    """Time derivative of ``prescribed_velocity`` [m/s^2]."""
    if period <= 0.0:
        return 0.0
    omega = 2.0 * math.pi / period
    return amplitude * omega * math.cos(omega * t)


def drag_coefficient(force: float, rho: float, speed: float, frontal: float) -> float:
    """C_d = F / (rho U^2 A / 2) [-].

    Args:
        force: drag force [N] (2-D: per unit depth [N/m]).
        rho: fluid density [kg/m^3]; speed: reference velocity U [m/s].
        frontal: frontal area A [m^2] (2-D: diameter D [m]; 3-D sphere: pi D^2/4).
    """
    return force / (0.5 * rho * speed * speed * frontal)


def fringe_smooth_step(x: float) -> float:
    """C-infinity step S(x) of the fringe profile: 0 for x <= 0, 1 for x >= 1 [-].

    S(x) = 1 / (1 + exp(1/(x - 1) + 1/x)) on 0 < x < 1 (Nordstrom, Nordin & Henningson 1999,
    eq. 2.4): every derivative vanishes at both ends, so the forcing switches on without a kink.

    Args:
        x: position inside the ramp in units of the ramp width [-].

    References:
        Nordstrom, Nordin & Henningson (1999), SIAM J. Sci. Comput. 20(4), 1365-1393,
        doi:10.1137/S1064827596310251.
    """
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return 1.0 / (1.0 + math.exp(1.0 / (x - 1.0) + 1.0 / x))


def fringe_rate(
    x: float, start: float, length: float, rise: float, rate_max: float, box_len: float,
    periodic: int,
) -> float:
    """Relaxation rate lambda(x) of a fringe zone along one axis [1/s].

    lambda(x) = lambda_max [S(s / rise) - S((s - length) / rise + 1)], s = x - start (taken
    modulo the box length on a periodic axis, so the band may straddle the seam), and 0 outside
    0 <= s <= length (Nordstrom et al. 1999, eq. 2.3 with equal rise and fall widths).

    Args:
        x: coordinate of the particle along the fringe axis [m].
        start: upstream edge of the band [m]; length: its width [m] (> 2 rise).
        rise: width of each smooth ramp [m] (> 0).
        rate_max: lambda_max = 1 / tau_f [1/s].
        box_len: box length along the axis [m]; periodic: 1 if the axis is periodic.

    References:
        Nordstrom, Nordin & Henningson (1999), SIAM J. Sci. Comput. 20(4), 1365-1393,
        doi:10.1137/S1064827596310251.
    """
    s = x - start
    if periodic:
        s = s % box_len
    if s < 0.0 or s > length:
        return 0.0
    # S(s / rise) - S((s - length) / rise + 1), S written out (``fringe_smooth_step``) because
    # the compiled shells cannot call an undecorated function
    rate = 0.0
    for ramp in range(2):
        arg = s / rise if ramp == 0 else (s - length) / rise + 1.0
        sign = 1.0 if ramp == 0 else -1.0
        if arg >= 1.0:
            rate += sign
        elif arg > 0.0:
            rate += sign / (1.0 + math.exp(1.0 / (arg - 1.0) + 1.0 / arg))
    return rate_max * rate


def fringe_relaxed_velocity(v: float, target: float, rate: float, dt: float) -> float:
    """Velocity after dt of dv/dt = rate (target - v), integrated exactly [m/s].

    v + (1 - exp(-rate dt)) (target - v): stable for any rate dt, and the full target is reached
    only as rate dt -> infinity (no overshoot).

    Args:
        v: velocity component before the relaxation [m/s]; target: the free-stream value [m/s].
        rate: lambda(x) from ``fringe_rate`` [1/s]; dt: time step [s].
    """
    return v + (1.0 - math.exp(-rate * dt)) * (target - v)


#: Half phase range theta_0 of the truncated Goring stroke: the paddle moves while
#: -theta_0 <= theta <= theta_0; sech^2(3.8) = 2.0e-3, so it starts and stops at 0.2-0.33 % of
#: its peak speed (H/h = 0-0.6) and covers tanh(3.8) = 0.999 of the ideal stroke (Goring 1978,
#: section 3.3).
GORING_HALF_PHASE = 3.8


#: Solitary-wave theories the piston can follow (``solitary_wave_number``).
SOLITARY_THEORIES = ("boussinesq", "rayleigh")


def solitary_wave_number(height: float, depth: float, theory: str = "boussinesq") -> float:
    """Wave number k [1/m] of the first-order solitary wave eta = H sech^2(k (x - c t)).

    - "boussinesq" (Boussinesq 1872; Goring's 1978 paddle): k = sqrt(3 H / (4 h^3));
    - "rayleigh" (Rayleigh 1876; the paddle of Guizien & Barthelemy 2002):
      k = sqrt(3 H / (4 h^2 (h + H))), wider by sqrt(1 + H/h). The exact (Euler) solitary wave is
      wider than Boussinesq's too (Fenton 1972: k h = sqrt(3 H/(4 h)) (1 - 5 H/(8 h) + ...)), so
      a Boussinesq paddle pushes a wave too narrow for its height at large H/h, which sheds height
      into a trailing tail as it adjusts; with Rayleigh's profile "very little loss of amplitude in
      the initial stage of the propagation" (Guizien & Barthelemy 2002, H/h = 0.05-0.5).

    References:
        Boussinesq, J. (1872), J. Math. Pures Appl. 17, 55-108.
        Rayleigh, Lord (1876), Phil. Mag. 1, 257-279, doi:10.1080/14786447608639037.
        Guizien, K. & Barthelemy, E. (2002), J. Hydraul. Res. 40(3), 321-331,
        doi:10.1080/00221680209499946.
        Fenton, J. (1972), J. Fluid Mech. 53, 257-271, doi:10.1017/S002211207200014X.
    """
    if theory == "rayleigh":
        return math.sqrt(3.0 * height / (4.0 * depth * depth * (depth + height)))
    if theory == "boussinesq":
        return math.sqrt(3.0 * height / (4.0 * depth**3))
    raise ValueError(f"solitary wave theory: expected one of {SOLITARY_THEORIES}, got {theory!r}")


def solitary_wave_constants(height: float, depth: float, gravity: float,
                            theory: str = "boussinesq") -> tuple[float, float]:
    """Wave number k [1/m] (``solitary_wave_number``) and celerity c [m/s] of a solitary wave.

    eta(x, t) = H sech^2(k (x - c t)) with c = sqrt(g (h + H)) in both first-order theories.

    Args:
        height: wave height H above the still water [m] (> 0).
        depth: still-water depth h [m] (> 0).
        gravity: g [m/s^2].
        theory: one of ``SOLITARY_THEORIES``.

    References:
        Goring, D. G. (1978), Tsunamis - the propagation of long waves onto a shelf, PhD thesis,
        California Institute of Technology, doi:10.7907/NHM1-E560, eq. 3.14-3.15.
    """
    return solitary_wave_number(height, depth, theory), math.sqrt(gravity * (depth + height))


def solitary_wave_elevation(height: float, depth: float, gravity: float, s: float,
                            theory: str = "boussinesq") -> float:
    """Surface elevation eta = H sech^2(k s) at a distance s = x - x_crest [m]."""
    return height / math.cosh(solitary_wave_number(height, depth, theory) * s) ** 2


def goring_stroke(height: float, depth: float, theory: str = "boussinesq") -> float:
    """Paddle stroke of the truncated Goring motion, S = (2 H / (k h)) tanh(theta_0) [m].

    The untruncated stroke 2 H / (k h) is the volume of the wave per unit width,
    int eta dx = 2 H / k, divided by the depth h: the paddle pushes that water in.
    """
    k = solitary_wave_number(height, depth, theory)
    return 2.0 * height / (k * depth) * math.tanh(GORING_HALF_PHASE)


def goring_duration(height: float, depth: float, gravity: float,
                    theory: str = "boussinesq") -> float:
    """Duration T of the truncated Goring stroke, 2 (theta_0 + (H/h) tanh theta_0) / (k c) [s]."""
    k, c = solitary_wave_constants(height, depth, gravity, theory)
    return 2.0 * (GORING_HALF_PHASE + height / depth * math.tanh(GORING_HALF_PHASE)) / (k * c)


def goring_phase(height: float, depth: float, gravity: float, t: float,
                 theory: str = "boussinesq") -> float:
    """Phase theta(t) = k (c t' - X) of the Goring paddle, t' = t - T/2 (crest at the paddle).

    Goring's paddle follows the depth-averaged fluid velocity under the wave,
    dX/dt = c eta(X, t) / (h + eta(X, t)), eta = H sech^2(theta). With dtheta/dt = k (c - dX/dt)
    = k c / (1 + a sech^2 theta), a = H / h, the ODE integrates in closed form:

        k c t' = theta + a tanh(theta),        X = (a / k) tanh(theta) + const.

    The first relation is inverted here by Newton's method with a bisection safeguard: f(theta) =
    theta + a tanh(theta) - k c t' is increasing (1 <= f' <= 1 + a) and its root lies within
    [tau - a, tau + a], tau = k c t'; |f| < 1e-14 (1 + |tau|) in a handful of iterations.

    Args:
        height: wave height H [m].
        depth: still-water depth h [m].
        gravity: g [m/s^2].
        t: time since the start of the stroke [s] (the paddle moves for 0 <= t <= T).
        theory: the wave's theory (``solitary_wave_number``); the ODE and its solution are the
            same for both, only k differs.

    Returns:
        theta [-], clipped to [-theta_0, theta_0] outside the stroke.

    References:
        Goring (1978), doi:10.7907/NHM1-E560, section 3.3 (eq. 3.23-3.26).
    """
    k, c = solitary_wave_constants(height, depth, gravity, theory)
    a = height / depth
    th0 = GORING_HALF_PHASE
    tau = k * c * t - (th0 + a * math.tanh(th0))
    if tau <= -(th0 + a * math.tanh(th0)):
        return -th0
    if tau >= th0 + a * math.tanh(th0):
        return th0
    lo, hi = tau - a, tau + a
    theta = tau / (1.0 + a)
    for _ in range(60):
        f = theta + a * math.tanh(theta) - tau
        if abs(f) < 1e-14 * (1.0 + abs(tau)):
            break
        if f > 0.0:
            hi = theta
        else:
            lo = theta
        step = theta - f / (1.0 + a / math.cosh(theta) ** 2)
        theta = step if lo < step < hi else 0.5 * (lo + hi)
    return theta


def goring_paddle_motion(
    height: float, depth: float, gravity: float, t: float, theory: str = "boussinesq",
) -> tuple[float, float, float]:
    """Displacement X(t) [m], velocity [m/s] and acceleration [m/s^2] of a solitary-wave piston.

    Goring's (1978) trajectory, truncated to -theta_0 <= theta <= theta_0 (``goring_phase``) and
    shifted so that the paddle is at X = 0 when it starts, t = 0, and holds at X = S (the stroke,
    ``goring_stroke``) after t = T (``goring_duration``):

        X = (a / k) (tanh(theta) + tanh(theta_0)),
        dX/dt = c a s / (1 + a s),                       s = sech^2(theta), a = H / h,
        d2X/dt2 = -2 a k c^2 s tanh(theta) / (1 + a s)^3.

    The crest of the generated wave leaves the paddle at t = T/2, X = S/2, and then runs at
    c = sqrt(g (h + H)). Outside [0, T] the paddle is at rest; the speed jumps at t = 0 and T
    are c a sech^2(theta_0) / (1 + a sech^2(theta_0)), 0.2 % (H/h -> 0) to 0.33 % (H/h = 0.6)
    of the peak c a / (1 + a).

    Args:
        height: wave height H [m] (0 < H/h <= 0.6 in the project's validation).
        depth: still-water depth h [m] (> 0).
        gravity: g [m/s^2].
        t: time since the start of the stroke [s].
        theory: "boussinesq" (Goring's wave) or "rayleigh" (Guizien & Barthelemy's): the same
            law dX/dt = c eta / (h + eta) with that theory's k (``solitary_wave_number``).

    References:
        Goring (1978), doi:10.7907/NHM1-E560, section 3.3.
        Guizien, K. & Barthelemy, E. (2002), J. Hydraul. Res. 40(3), 321-331,
        doi:10.1080/00221680209499946 (the Rayleigh-profile paddle; Goring's loses amplitude
        in the first depths of travel).
    """
    k, c = solitary_wave_constants(height, depth, gravity, theory)
    a = height / depth
    th0 = GORING_HALF_PHASE
    theta = goring_phase(height, depth, gravity, t, theory)
    x = a / k * (math.tanh(theta) + math.tanh(th0))
    if t <= 0.0 or t >= goring_duration(height, depth, gravity, theory):
        return x, 0.0, 0.0
    s = 1.0 / math.cosh(theta) ** 2
    v = c * a * s / (1.0 + a * s)
    acc = -2.0 * a * k * c * c * s * math.tanh(theta) / (1.0 + a * s) ** 3
    return x, v, acc
