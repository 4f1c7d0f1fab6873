"""[[porous_zone]] tables (pipelines.porous_tables): coefficients and shapes reach the zones."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.mound import profile_vertices, resolve_crest_x
from pipelines.porous_tables import porous_zones
from pipelines.scenario import load_scenario
from sph_core import fluid_math


def test_box_zone_coefficients_from_the_table():
    """Ergun's a, b of the table's n, D and the scenario's viscosity; van Gent's by key."""
    zone = ("porous_zone=[{lower_m=[0.1, 0.0], upper_m=[0.3, 0.1], porosity=0.45, "
            "stone_diameter_m=0.02}, {lower_m=[0.3, 0.0], upper_m=[0.4, 0.1], porosity=0.4, "
            "stone_diameter_m=0.02, linear_coefficient=1000, quadratic_coefficient=1.1}]")
    scn = load_scenario("hydrostatic-2d", [zone, "sph.kinematic_viscosity_m2_s=1.3e-6"])
    zones = porous_zones(scn)
    n, d, nu = 0.45, 0.02, 1.3e-6
    assert zones.coef[0, 0] == pytest.approx(150 * nu * (1 - n) ** 2 / (n**3 * d**2), rel=1e-14)
    assert zones.coef[0, 1] == pytest.approx(1.75 * (1 - n) / (n**3 * d), rel=1e-14)
    assert tuple(zones.coef[1]) == fluid_math.porous_drag_coefficients(0.4, d, nu, 1000, 1.1)
    pts = np.array([[0.2, 0.05, 0.0], [0.35, 0.05, 0.0], [0.2, 0.15, 0.0]]).T
    assert list(zones.membership(pts)) == [0, 1, -1]


def test_mound_zone_takes_the_mound_cross_section():
    """shape = "mound": the [structure.mound] trapezoid with berms, from the tank floor over the
    flume's width, D = the mound's median stone size."""
    sets = ["structure.mound.crest_width_m=2.0", "structure.mound.berm_height_m=0.15",
            "structure.mound.seaward_berm_m=0.5", 'porous_zone=[{shape="mound", porosity=0.42}]']
    scn = load_scenario("breakwater-fracture", sets)
    cfg = scn.structure.mound
    zones = porous_zones(scn)
    ver = profile_vertices(cfg, resolve_crest_x(cfg, scn.structure))
    floor = scn.tank.lower_m[2]
    k = zones.vertices[0]
    assert np.allclose(zones.profile[0, :k], np.column_stack([ver[:, 0], floor + ver[:, 1]]))
    d50 = 0.5 * sum(cfg.size_range)
    assert zones.coef[0, 1] == pytest.approx(1.75 * 0.58 / (0.42**3 * d50), rel=1e-14)
    y = 0.5 * (scn.tank.lower_m[1] + scn.tank.upper_m[1])
    x_berm = 0.5 * (ver[1, 0] + ver[2, 0])  # on the seaward berm, 0.15 high
    pts = np.array([[x_berm, y, floor + 0.14], [x_berm, y, floor + 0.16],
                    [resolve_crest_x(cfg, scn.structure), y, floor + cfg.crest_height_m - 0.01],
                    [ver[0, 0] - 0.01, y, floor + 0.01]]).T
    assert list(zones.membership(pts)) == [0, -1, 0, -1]
