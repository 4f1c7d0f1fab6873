"""Cylinder drag vs Reynolds number in a periodic array (issue 5, acceptance 2).

Fast check (in make test, coarse D/dx = 8, 6 D/U): the body-force feedback holds the mean
velocity, and C_d falls with Re as the viscous share of the drag shrinks; writes
plots/drag_vs_re.png. The 10 % comparison with Dennis & Chang (1970) at the
scenario's resolution (D/dx = 10, 30 D/U) is the ``slow`` test; README.md has the measured values.
"""

import math

import pytest

from coupling.drag import reference_at, run_drag
from pipelines.coupled_case import build_coupled_case, round_body_diameter
from pipelines.plots import plot_drag_vs_re
from pipelines.scenario import load_scenario

TOL = 0.10  # relative C_d error, issue 5 acceptance 2
FAST = ["sph.particle_spacing_m=1.25e-3"]


def measure(re, overrides, t_end_units):
    """C_d of one run of t_end_units D/U, averaged over its second half."""
    scn = load_scenario("cylinder-drag-2d", [f"coupling.reynolds_number={re}", *overrides])
    system = build_coupled_case(scn).system()
    d = round_body_diameter(scn)
    u = scn.coupling.hold_mean_velocity_m_s[0]
    k = [b.name for b in system.bodies].index("cylinder")
    t_end = t_end_units * d / u
    return run_drag(system, k, d, u, scn.sph.rho0_kg_m3, t_end, 0.5 * t_end)


def test_held_velocity_and_drag_trend(tmp_path):
    """Mean velocity held at U; C_d(Re 10) / C_d(Re 40) near Dennis & Chang's 1.87."""
    results = {re: measure(re, FAST, 6.0) for re in (10.0, 40.0)}
    table = tmp_path / "cylinder_drag.csv"
    table.write_text("Re,Cd\n" + "".join(f"{re},{r['cd']}\n" for re, r in results.items()))
    png = plot_drag_vs_re(table, tmp_path / "plots" / "drag_vs_re.png", "cylinder")
    assert png.stat().st_size > 0
    for re, r in results.items():
        print(f"Re {re:g}: C_d {r['cd']:.3f} (reference {reference_at(re, 2):.3f}, not "
              f"compared at this resolution), mean U {r['mean_velocity']:.6f} m/s")
        assert r["mean_velocity"] == pytest.approx(0.01, rel=1e-3)
        assert math.isfinite(r["cd"]) and r["cd"] > 0
    # C_d(10) / C_d(40) is 1.87 in Dennis & Chang; a drag independent of Re would give 1
    ratio = results[10.0]["cd"] / results[40.0]["cd"]
    assert 1.4 < ratio < 2.4


@pytest.mark.slow
@pytest.mark.parametrize("re", [10.0, 20.0, 40.0])
def test_cylinder_drag_matches_dennis_chang(re):
    """C_d within 10 % of Dennis & Chang (1970) at D/dx = 10, pitch 8 D, 30 D/U."""
    r = measure(re, [], 30.0)
    ref = reference_at(re, 2)
    err = r["cd"] / ref - 1.0
    print(f"Re {re:g}: C_d {r['cd']:.3f} vs Dennis & Chang {ref:.3f}: {100 * err:+.1f} %")
    assert abs(err) < TOL
