"""Steady seepage through a porous zone of gravel vs the Ergun (1952) equation (issue 19, acc. 2).

The porous-zone model (``sph_core.porous``), not resolved pores: see README.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipelines.coupled_case import build_coupled_case
from pipelines.scenario import load_scenario

SCENARIO = str(Path(__file__).with_name("column.toml"))
TOL = 0.20  # README.md: the acceptance; the expected numerical error is a few per cent
RHO, MU = 1000.0, 1.0e-3
POROSITY, DIAMETER = 0.4, 0.005
ZONE = (0.1, 0.3)  # [m] along x

#: flow: (body force G [m/s^2], v_max for c0 = 10 v_max [m/s], run [s], start of the mean [s])
FLOWS = {
    "darcy": (0.00885, 0.5, 0.4, 0.25),
    "forchheimer": (4.945, 1.4, 0.3, 0.2),
}


def ergun_gradient(q: float) -> float:
    """Piezometric gradient J [Pa/m] of Ergun (1952) at the superficial velocity q [m/s]."""
    n, d = POROSITY, DIAMETER
    return (150.0 * MU * (1 - n) ** 2 / (n**3 * d**2) * q
            + 1.75 * RHO * (1 - n) / (n**3 * d) * q * q)


def darcy_share(q: float) -> float:
    """Fraction of J from the linear (Darcy) term."""
    n, d = POROSITY, DIAMETER
    return 150.0 * MU * (1 - n) ** 2 / (n**3 * d**2) * q / ergun_gradient(q)


def seepage(flow: str, spacing: float) -> tuple[float, float]:
    """(q [m/s], J [Pa/m]) of the steady flow, averaged over the end of the run."""
    force, v_max, t_end, t_mean = FLOWS[flow]
    scn = load_scenario(SCENARIO, [f"sph.particle_spacing_m={spacing}",
                                   f"coupling.body_force_m_s2=[{force}, 0.0]",
                                   f"sph.expected_max_speed_m_s={v_max}"])
    system = build_coupled_case(scn).system()
    h = scn.sph.smoothing_ratio * spacing
    samples = []
    steps = 0
    while system.time < t_end:
        system.step(dt_max=t_end - system.time)
        steps += 1
        if system.time >= t_mean and steps % 10 == 0:
            f = system.fluid
            x = f.position[0]
            zone = (x > ZONE[0]) & (x < ZONE[1])
            inner = (x > ZONE[0] + 2 * h) & (x < ZONE[1] - 2 * h)
            slope = np.polyfit(x[inner], f.pressure[inner], 1)[0]
            samples.append((f.velocity[0][zone].mean(), -slope + RHO * force))
    q, gradient = np.mean(samples, axis=0)
    return float(q), float(gradient)


def check(flow: str, spacing: float, record_validation) -> None:
    q, gradient = seepage(flow, spacing)
    reference = ergun_gradient(q)
    share = darcy_share(q)
    print(f"{flow}, dx = {spacing} m: q = {q:.5g} m/s (Darcy share {share:.2f}), "
          f"J = {gradient:.5g} Pa/m, Ergun {reference:.5g} Pa/m, "
          f"error {100 * (gradient / reference - 1):+.2f} %")
    # the flow is the regime it is meant to be
    assert share > 0.9 if flow == "darcy" else share < 0.25
    record_validation("ergun_seepage", f"J / Ergun(q), {flow}, dx = {spacing * 1e3:g} mm",
                      gradient, reference, TOL, unit="Pa/m")
    assert abs(gradient / reference - 1.0) < TOL


@pytest.mark.parametrize("flow", sorted(FLOWS))
def test_ergun_pressure_drop(flow, record_validation):
    """dx = 10 mm (10 particles across; the flow is one-dimensional)."""
    check(flow, 0.01, record_validation)


@pytest.mark.slow
@pytest.mark.parametrize("flow", sorted(FLOWS))
def test_ergun_pressure_drop_fine(flow, record_validation):
    """dx = 5 mm: the same within the tolerance (the steady balance does not depend on dx)."""
    check(flow, 0.005, record_validation)
