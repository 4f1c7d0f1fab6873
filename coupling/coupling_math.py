"""Scalar SPH-DEM coupling physics: rigid-body point velocity, prescribed motion, drag coefficient.

Undecorated functions in SI units; ``coupling.backends.cpu`` compiles the ones used per particle.

The interaction itself (DESIGN.md section 4) is evaluated by ``sph_core`` so that the fluid and the
solid side of every pair use bitwise the same operands:

* predictor v'_f = v_f^n + (g + pressure + viscous terms) dt,
* velocity correction f_sf = alpha(r) (v_s - v'_f) / dt, applied as
  v_f^{n+1} = v'_f + sum_s alpha(r_fs) V_s W_fs (v_s - v'_f) (the summed weight capped at 1), with
  the opposite impulse m_f alpha V_s W_fs (v'_f - v_s) on the solid particle s,
* alpha(r) = 1 for r <= dx/2 (the fluid particle is inside the solid particle's own volume),
  1 - 3 s^2 + 2 s^3 with s = (r - dx/2) / (dx/2) for dx/2 < r < dx (C1 smoothstep), and 0 for
  r >= dx, the rest distance of fluid beside a wall: the correction acts only on fluid that
  penetrates a solid, so laminar no-slip flow is governed by the viscous term alone
  (``sph_core.fluid_math.solid_contact_weight``).

References:
    Sakaguchi & Nishiura, velocity-correction SPH-DEM interaction (the source talk's method).
    Adami, Hu & Adams (2012), J. Comput. Phys. 231, 7057-7075, doi:10.1016/j.jcp.2012.05.005.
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
