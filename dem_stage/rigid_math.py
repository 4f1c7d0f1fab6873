"""Rigid-body rotation: unit quaternions and the NO_SQUISH free-rotor splitting.

Quaternions are ``(q0, q1, q2, q3)`` with q0 the scalar part; ``q`` maps body-frame (principal-axis)
vectors to the space frame, ``v_space = q v_body q*``. The rotational state is the conjugate
quaternion momentum ``p = 2 S(q) (0, L_body)``; a free step is the symmetric splitting ``R3(h/2)
R2(h/2) R1(h) R2(h/2) R3(h/2)`` where each ``Rk`` is the exact flow of the free rotor about
principal axis k. Every sub-flow is exact, so the scheme is symplectic, time-reversible, keeps |q| =
1 up to round-off, and conserves the space-frame angular momentum.

References:
    Miller, T. F., Eleftheriou, M., Pattnaik, P., Ndirango, A., Newns, D., Martyna, G. J. (2002).
    Symplectic quaternion scheme for biophysical molecular dynamics. J. Chem. Phys. 116, 8649-8659,
    doi:10.1063/1.1473654.
"""

from __future__ import annotations

import math


def quat_rotate(q0: float, q1: float, q2: float, q3: float, x: float, y: float, z: float):
    """Rotate a body-frame vector to the space frame, ``q v q*`` [same unit as v]."""
    # t = 2 q_vec x v; v' = v + q0 t + q_vec x t  (Rodrigues form of q v q*)
    tx = 2.0 * (q2 * z - q3 * y)
    ty = 2.0 * (q3 * x - q1 * z)
    tz = 2.0 * (q1 * y - q2 * x)
    return (
        x + q0 * tx + (q2 * tz - q3 * ty),
        y + q0 * ty + (q3 * tx - q1 * tz),
        z + q0 * tz + (q1 * ty - q2 * tx),
    )


def quat_rotate_inverse(q0: float, q1: float, q2: float, q3: float, x: float, y: float, z: float):
    """Rotate a space-frame vector to the body frame, ``q* v q`` (quat_rotate with -q_vec)."""
    # Written out (no call to quat_rotate) so that the numba shells can inline every math function
    # on its own.
    tx = 2.0 * (-q2 * z + q3 * y)
    ty = 2.0 * (-q3 * x + q1 * z)
    tz = 2.0 * (-q1 * y + q2 * x)
    return (
        x + q0 * tx + (-q2 * tz + q3 * ty),
        y + q0 * ty + (-q3 * tx + q1 * tz),
        z + q0 * tz + (-q1 * ty + q2 * tx),
    )


def quat_multiply(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product ``a b``."""
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


def permute_axis(k: int, q0: float, q1: float, q2: float, q3: float):
    """``P_k q = q (0, e_k)`` of Miller et al. (2002), k = 1, 2, 3."""
    if k == 1:
        return -q1, q0, q3, -q2
    if k == 2:
        return -q2, -q3, q0, q1
    return -q3, q2, -q1, q0


def free_rotor_substep(k: int, h: float, inertia_k: float, q, p):
    """Exact free rotation about principal axis k over time h (one NO_SQUISH sub-flow).

    ``zeta = h (p . P_k q) / (4 I_k)``, ``q <- cos(zeta) q + sin(zeta) P_k q``, same for p.

    Args:
        k: principal axis 1, 2 or 3.
        h: time step [s].
        inertia_k: principal moment I_k [kg m^2].
        q: quaternion tuple (4,).
        p: conjugate quaternion momentum tuple (4,) [kg m^2/s].

    Returns:
        ``(q, p)`` after the sub-flow.
    """
    # P_k written out for each axis (see permute_axis).
    if k == 1:
        pq = (-q[1], q[0], q[3], -q[2])
        pp = (-p[1], p[0], p[3], -p[2])
    elif k == 2:
        pq = (-q[2], -q[3], q[0], q[1])
        pp = (-p[2], -p[3], p[0], p[1])
    else:
        pq = (-q[3], q[2], -q[1], q[0])
        pp = (-p[3], p[2], -p[1], p[0])
    zeta = h * (p[0] * pq[0] + p[1] * pq[1] + p[2] * pq[2] + p[3] * pq[3]) / (4.0 * inertia_k)
    c = math.cos(zeta)
    s = math.sin(zeta)
    q_new = (c * q[0] + s * pq[0], c * q[1] + s * pq[1], c * q[2] + s * pq[2], c * q[3] + s * pq[3])
    p_new = (c * p[0] + s * pp[0], c * p[1] + s * pp[1], c * p[2] + s * pp[2], c * p[3] + s * pp[3])
    return q_new, p_new


def body_angular_momentum(q, p):
    """Body-frame angular momentum ``L_k = (P_k q) . p / 2`` [kg m^2/s]."""
    lx = 0.5 * (-q[1] * p[0] + q[0] * p[1] + q[3] * p[2] - q[2] * p[3])
    ly = 0.5 * (-q[2] * p[0] - q[3] * p[1] + q[0] * p[2] + q[1] * p[3])
    lz = 0.5 * (-q[3] * p[0] + q[2] * p[1] - q[1] * p[2] + q[0] * p[3])
    return lx, ly, lz


def momentum_from_body_torque(q, tx: float, ty: float, tz: float):
    """``2 S(q) (0, tau_body) = 2 sum_k tau_k P_k q``: rate of the quaternion momentum."""
    return (
        2.0 * (-tx * q[1] - ty * q[2] - tz * q[3]),
        2.0 * (tx * q[0] - ty * q[3] + tz * q[2]),
        2.0 * (tx * q[3] + ty * q[0] - tz * q[1]),
        2.0 * (-tx * q[2] + ty * q[1] + tz * q[0]),
    )


def rotation_quaternion(wx: float, wy: float, wz: float, h: float):
    """Quaternion of the rotation by the angle ``|w| h`` about the axis w (space frame)."""
    norm = math.sqrt(wx * wx + wy * wy + wz * wz)
    if norm == 0.0:
        return 1.0, 0.0, 0.0, 0.0
    half = 0.5 * norm * h
    s = math.sin(half) / norm
    return math.cos(half), wx * s, wy * s, wz * s
