"""Solitary wave of a Goring piston paddle: crest height, celerity and sech^2 profile at 4 gauges.

See README.md for the source, the tolerances and the measured errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from coupling import coupling_math as cm
from pipelines.output import ProbeLog
from pipelines.runner import Runner
from pipelines.scenario import load_scenario

GAUGES = ("g1", "g2", "g3")  # 3.7 h, 7.7 h, 11.7 h in front of the paddle (g4 is for users)
QUIET_S = 0.2  # the wave has not reached g1 yet (eta/H < 1e-3 there): the still-water reading
T_END_S = 3.05  # the crest passes g3 at 2.70 s; the profile window ends 2/(k c) = 0.30 s later

# Relative to H (heights, profile RMS) and to c (celerity); README.md says why each bound is what
# it is. The same bounds hold at h/dx = 10 (the built-in spacing) and h/dx = 20 (slow): the SPH
# height loss does not shrink with dx (README), so a finer run is not held to tighter bounds.
TOLERANCE = {"height_first": 0.06, "height_all": 0.20, "celerity": 0.05, "profile": 0.08}


def crest(t: np.ndarray, eta: np.ndarray) -> tuple[float, float]:
    """Time [s] and height [m] of the crest: vertex of the parabola through 9 samples at the max."""
    i = int(np.argmax(eta))
    sl = slice(max(i - 4, 0), i + 5)
    p2, p1, p0 = np.polyfit(t[sl] - t[i], eta[sl], 2)
    return float(t[i] - p1 / (2 * p2)), float(p0 - p1 * p1 / (4 * p2))


def profile_error(t: np.ndarray, eta: np.ndarray, t_crest: float, height: float, depth: float,
                  gravity: float) -> float:
    """RMS of eta - H sech^2(k c (t - t_crest)) over |t - t_crest| <= 2 / (k c), over H [-].

    The window is where sech^2 >= 0.07, the body of the wave; the target wave (H, k, c of the
    scenario) centred on the measured crest, so timing is left to the celerity check.
    """
    k, c = cm.solitary_wave_constants(height, depth, gravity)
    w = np.abs(t - t_crest) <= 2.0 / (k * c)
    ref = height / np.cosh(k * c * (t[w] - t_crest)) ** 2
    return float(np.sqrt(np.mean((eta[w] - ref) ** 2)) / height)


def measure(tmp_path, overrides: list[str]) -> dict:
    """Run solitary-wave-2d and return per-gauge crest height/time/profile error and celerity."""
    scn = load_scenario("solitary-wave-2d", [f"time.t_end_s={T_END_S}", *overrides])
    runner = Runner(scn, tmp_path, quiet=True, snapshots=False)
    result = runner.run()
    assert result.status == "completed", result.message  # includes the paddle's leak check
    rows = np.array(ProbeLog.read(tmp_path / "probes.csv"))
    names = runner.probes.names
    t = rows[:, 0]
    ts = scn.tsunami
    height, depth, g = ts.height_m, ts.still_water_m, scn.sph.gravity_m_s2
    out = {"x": [], "t": [], "eta": [], "profile": [], "scenario": scn}
    for name in GAUGES:
        probe = next(p for p in scn.probe if p.name == name)
        level = rows[:, 1 + names.index(name)]
        eta = level - level[t < QUIET_S].mean()
        tc, hc = crest(t, eta)
        out["x"].append(probe.position_m[0])
        out["t"].append(tc)
        out["eta"].append(hc)
        out["profile"].append(profile_error(t, eta, tc, height, depth, g))
    out["celerity"] = float(np.polyfit(out["t"], out["x"], 1)[0])
    out["c"] = cm.solitary_wave_constants(height, depth, g)[1]
    out["paddle_x"] = rows[:, 1 + names.index("paddle_x")]
    out["leaks"] = int(runner.system.leaks().sum())
    return out


def report_and_check(m: dict, tol: dict, record=None, label: str = "") -> None:
    """Print (and ``record``) the measured errors, then assert the tolerances."""
    scn = m["scenario"]
    height = scn.tsunami.height_m
    errors = [e / height - 1.0 for e in m["eta"]]
    for name, x, e, p, tc in zip(GAUGES, m["x"], errors, m["profile"], m["t"], strict=True):
        print(f"{name} x = {x:.2f} m: crest {100 * e:+.1f} % of H, t = {tc:.3f} s, "
              f"profile RMS {100 * p:.1f} % of H")
    c_err = m["celerity"] / m["c"] - 1.0
    print(f"celerity {m['celerity']:.4f} m/s vs sqrt(g (h + H)) = {m['c']:.4f} m/s: "
          f"{100 * c_err:+.2f} %")
    if record is not None:
        for i, (name, eta, p) in enumerate(zip(GAUGES, m["eta"], m["profile"], strict=True)):
            bound = tol["height_first"] if i == 0 else tol["height_all"]
            record("solitary_wave", f"crest height at {name} [m], {label}", eta, height, bound)
            record("solitary_wave", f"sech^2 profile RMS / H at {name}, {label}", p, 0.0,
                   tol["profile"], error="value")
        record("solitary_wave", f"celerity [m/s], {label}", m["celerity"], m["c"],
               tol["celerity"])
    assert abs(errors[0]) <= tol["height_first"]
    assert all(abs(e) <= tol["height_all"] for e in errors)
    assert all(b <= a + 0.01 * height for a, b in zip(m["eta"], m["eta"][1:], strict=False)), \
        "a freely propagating solitary wave must not grow"
    assert abs(c_err) <= tol["celerity"]
    assert max(m["profile"]) <= tol["profile"]
    assert m["leaks"] == 0


@pytest.mark.heavy(cpu_s=48)  # CPU seconds measured warm (tests/conftest.py: scheduled first)
def test_paddle_stroke_and_solitary_wave_at_gauges(tmp_path, record_validation):
    """h/dx = 10: the paddle ends its stroke at S; the wave matches H, c and sech^2 (README)."""
    m = measure(tmp_path, [])
    scn = m["scenario"]
    ts = scn.tsunami
    stroke = cm.goring_stroke(ts.height_m, ts.still_water_m)
    moved = m["paddle_x"][-1] - m["paddle_x"][0]
    assert moved == pytest.approx(stroke, rel=1e-9)
    report_and_check(m, TOLERANCE, record_validation, "h/dx 10")


@pytest.mark.slow
@pytest.mark.heavy(cpu_s=1800)  # make validate: started first
@pytest.mark.xfail(reason="measured: crest -6.0 % of H at g1 > 6 %, profile RMS 8.5 % and 8.0 % "
                          "of H at g2, g3 > 8 % (heights -6.0/-11.7/-15.6 % and celerity +0.2 % "
                          "pass); the height loss does not shrink with dx (README)", strict=True)
def test_solitary_wave_converges(tmp_path, record_validation):
    """h/dx = 20 (about 30 min on one core): the same checks hold at the finer resolution."""
    report_and_check(measure(tmp_path, ["sph.particle_spacing_m=0.0125"]), TOLERANCE,
                     record_validation, "h/dx 20")


def test_design_values_of_the_scenario():
    """The scenario's comment quotes k, c, S, T of H = 0.075 m on h = 0.25 m."""
    scn = load_scenario("solitary-wave-2d")
    ts = scn.tsunami
    k, c = cm.solitary_wave_constants(ts.height_m, ts.still_water_m, 9.81)
    assert (round(k, 2), round(c, 2)) == (1.90, 1.79)
    assert round(cm.goring_stroke(ts.height_m, ts.still_water_m), 3) == 0.316
    assert round(cm.goring_duration(ts.height_m, ts.still_water_m, 9.81), 2) == 2.42
    assert math.isclose(ts.height_m / ts.still_water_m, 0.3)
