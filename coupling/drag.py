"""Drag of a fixed body in a periodic box: the run loop, the mean drag coefficient, references.

Case (``cylinder-drag-2d``, ``sphere-drag-3d``): a fixed cylinder or sphere of solid particles in a
box periodic on every axis. A fringe band upstream of the body (``coupling.FringeSpec``,
Nordstrom, Nordin & Henningson 1999) relaxes the fluid velocity to the free stream U, so the body
sees a uniform inflow rather than the wake of its streamwise periodic image; ``CoupledSystem``
also holds the mean fluid velocity at U by a body-force feedback (the two agree: the mean velocity
of an incompressible periodic flow is its flux per cross-section, which the fringe sets to U). The
fluid starts at U everywhere and nu = U D / Re. The drag F_x is the body's force column; its time
mean over a window after the start-up (``run_drag``'s ``average_from``; ``pipelines.drag_study``
uses the last two thirds) gives C_d = 2 F_x / (rho U^2 D) per unit length (2-D) or
2 F_x / (rho U^2 pi D^2 / 4) (3-D).

The lateral periodic images remain: for the symmetric steady flow, a lateral pitch W is a channel
of width W with slip walls, so the measured C_d carries the confinement of a closed tunnel of
blockage D/W (``blockage_corrected_cd``).

References:
    Dennis & Chang (1970), J. Fluid Mech. 42(3), 471-489, doi:10.1017/S0022112070001428
        (steady cylinder drag, Re 5-100).
    Clift, Grace & Weber (1978), Bubbles, Drops, and Particles, Academic Press (the Clift-Gauvin
        sphere-drag correlation 24/Re (1 + 0.15 Re^0.687) + 0.42 / (1 + 42500 Re^-1.16)).
    Nordstrom, Nordin & Henningson (1999), SIAM J. Sci. Comput. 20(4), 1365-1393,
        doi:10.1137/S1064827596310251 (the fringe region technique).
    Allen & Vincenti (1944), NACA Report 782 (wall interference in a two-dimensional tunnel).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from coupling.coupling_math import drag_coefficient

REFERENCE = Path(__file__).resolve().parents[1] / "pipelines" / "reference"


def reference_cylinder() -> tuple[np.ndarray, np.ndarray]:
    """(Re, C_d) of Dennis & Chang (1970) from ``cylinder_drag_dennis_chang_1970.csv``."""
    return _table(REFERENCE / "cylinder_drag_dennis_chang_1970.csv", "Cd")


def reference_sphere() -> tuple[np.ndarray, np.ndarray]:
    """(Re, C_d) of the Clift-Gauvin correlation from ``sphere_drag_correlations.csv``."""
    return _table(REFERENCE / "sphere_drag_correlations.csv", "CliftGauvin")


def clift_gauvin(re: float) -> float:
    """Clift-Gauvin sphere drag coefficient (Clift, Grace & Weber 1978) [-]."""
    return 24.0 / re * (1.0 + 0.15 * re**0.687) + 0.42 / (1.0 + 42500.0 * re**-1.16)


def _table(path: Path, column: str) -> tuple[np.ndarray, np.ndarray]:
    rows = [r for r in path.read_text().splitlines() if r and not r.startswith("#")]
    reader = csv.DictReader(rows)
    data = [(float(r["Re"]), float(r[column])) for r in reader]
    re, cd = (np.array(x) for x in zip(*data, strict=True))
    return re, cd


def reference_at(re: float, dim: int) -> float:
    """Reference C_d at ``re``: log-log interpolation of the tables (3-D: the correlation)."""
    if dim == 3:
        return clift_gauvin(re)
    table_re, table_cd = reference_cylinder()
    return float(np.exp(np.interp(math.log(re), np.log(table_re), np.log(table_cd))))


def blockage_corrected_cd(cd: float, diameter: float, width: float) -> float:
    """C_d of a 2-D cylinder corrected for the blockage of a channel of width W [-].

    C_d,u = C_d (1 - 2 eps), eps = eps_s + eps_w: solid blockage eps_s = (pi^2 / 12) (D/W)^2
    (Glauert's image doublets, a circular cylinder) and wake blockage eps_w = C_d D / (4 W), the
    dynamic pressure at the body being q (1 + eps)^2 (Allen & Vincenti 1944). A potential-flow
    estimate: at Re = 10-40 the viscous confinement has the same sign and is not bounded by it.

    Args:
        cd: measured drag coefficient [-].
        diameter: D [m]; width: lateral period (channel width) W [m].

    References:
        Allen & Vincenti (1944), Wall interference in a two-dimensional-flow wind tunnel, with
        consideration of the effect of compressibility, NACA Report 782.
    """
    ratio = diameter / width
    eps = math.pi**2 / 12.0 * ratio**2 + 0.25 * cd * ratio
    return cd * (1.0 - 2.0 * eps)


def run_drag(system, body: int, diameter: float, speed: float, rho: float, t_end: float,
             average_from: float, log=None, pressure_share: bool = False,
             body_fraction: float = 1.0) -> dict:
    """Advance ``system`` to ``t_end`` and return the time-mean drag coefficient.

    Args:
        system: a ``CoupledSystem`` holding the mean velocity U along x.
        body: index of the fixed body.
        diameter: D [m].
        speed: U [m/s].
        rho: rho0 [kg/m^3].
        t_end: end time [s].
        average_from: start of the averaging window [s].
        log: optional callable(t, c_d of the last window) for progress.
        pressure_share: also average the pressure part of the drag
            (``FluidSystem.solid_pressure_forces``, one more solid-force pass per step).
        body_fraction: part of the body inside the domain (1/4 for a sphere cut by two symmetry
            planes through its axis): its force is that part's, so the frontal area is scaled.

    Returns:
        {"cd": C_d of the window-mean force, "mean_velocity": mean fluid U_x at the end [m/s],
        "steps": n}, with "pressure_share" (pressure part / drag over the window) if asked.
    """
    dim = system.params.dim
    frontal = (diameter if dim == 2 else math.pi * diameter**2 / 4.0) * body_fraction
    impulse = 0.0
    pressure_impulse = 0.0
    window = 0.0
    mass = float(system.host("fluid", "mass").sum())
    next_log = average_from
    while system.time < t_end - 1e-12:
        dt = system.step(dt_max=t_end - system.time)
        if system.time > average_from:
            impulse += system.body_force[body, 0] * dt
            if pressure_share:
                forces = system.sph.solid_pressure_forces()
                mine = system.host("solids", "tag") == body  # in the order of ``forces``
                pressure_impulse += forces[0, mine].sum() * dt
            window += dt
        if log is not None and system.time >= next_log:
            log(system.time, drag_coefficient(impulse / max(window, 1e-300), rho, speed, frontal))
            next_log += 0.1 * (t_end - average_from)
    mean_u = float(system.total_momentum()[0] / mass)
    out = {
        "cd": drag_coefficient(impulse / window, rho, speed, frontal),
        "mean_velocity": mean_u,
        "steps": system.step_count,
    }
    if pressure_share:
        out["pressure_share"] = pressure_impulse / impulse
    return out
