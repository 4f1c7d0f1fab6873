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

GAUGES = ("g1", "g2", "g3", "g4")  # 11.6 h .. 21.6 h in front of the paddle, in the free wave
# eta is the reading minus the still level just in front of the wave: its mean over PRE_WAVE_S
# ending when the wave's front reaches the gauge, k c (t_crest - t) = FRONT (sech^2(4.1) = 1.1e-3,
# eta/H < 1e-3 before). Not the reading at t = 0: the SPH still water's surface reading rises by
# 0.05 dx over the first 1.5 s (the free-surface rows rearranging; README), and the wave runs on
# that level.
FRONT = 4.1
PRE_WAVE_S = 0.2
T_END_S = 4.95  # the crest passes g4 at 4.26 s; the profile window ends 2/(k c) = 0.67 s later

# Relative to H (heights, loss, profile RMS) and to c (celerity); README.md says why each bound is
# what it is. "loss_10_depths" (crest height at g1 minus at g4, 10 depths further) and the
# celerity's 1 % are issue 16's targets; the same bounds hold at h/dx = 10 (the built-in spacing)
# and h/dx = 20 (slow), which must in addition change the crest less from g1 to g4 than h/dx = 10.
TOLERANCE = {"height_first": 0.06, "height_all": 0.20, "celerity": 0.01, "profile": 0.08,
             "loss_10_depths": 0.02}


def crest(t: np.ndarray, eta: np.ndarray) -> tuple[float, float]:
    """Time [s] and height [m] of the crest: vertex of the parabola through 9 samples at the max."""
    i = int(np.argmax(eta))
    sl = slice(max(i - 4, 0), i + 5)
    p2, p1, p0 = np.polyfit(t[sl] - t[i], eta[sl], 2)
    return float(t[i] - p1 / (2 * p2)), float(p0 - p1 * p1 / (4 * p2))


def profile_error(t: np.ndarray, eta: np.ndarray, t_crest: float, height: float, depth: float,
                  gravity: float, theory: str) -> float:
    """RMS of eta - H sech^2(k c (t - t_crest)) over |t - t_crest| <= 2 / (k c), over H [-].

    The window is where sech^2 >= 0.07, the body of the wave; the target wave (H, k, c of the
    scenario and its wave theory) centred on the measured crest, so timing is left to the
    celerity check.
    """
    k, c = cm.solitary_wave_constants(height, depth, gravity, theory)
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
    k, c = cm.solitary_wave_constants(height, depth, g, ts.wave_theory)
    out = {"x": [], "t": [], "eta": [], "profile": [], "level_rise": [], "scenario": scn}
    assert [p.name for p in scn.probe][:len(GAUGES)] == list(GAUGES)
    for name in GAUGES:
        probe = next(p for p in scn.probe if p.name == name)
        level = rows[:, 1 + names.index(name)]
        tc, top = crest(t, level)
        t_front = tc - FRONT / (k * c)
        still = level[(t > t_front - PRE_WAVE_S) & (t <= t_front)].mean()
        eta = level - still
        out["x"].append(probe.position_m[0])
        out["t"].append(tc)
        out["eta"].append(top - still)
        out["level_rise"].append(still - level[0])
        out["profile"].append(profile_error(t, eta, tc, height, depth, g, ts.wave_theory))
    out["celerity"] = float(np.polyfit(out["t"], out["x"], 1)[0])
    out["c"] = c
    out["loss_10_depths"] = (out["eta"][0] - out["eta"][-1]) / height  # g1 -> g4: 2.5 m = 10 h
    out["paddle_x"] = rows[:, 1 + names.index("paddle_x")]
    out["leaks"] = int(runner.system.leaks().sum())
    return out


def report_and_check(m: dict, tol: dict, record=None, label: str = "") -> None:
    """Print (and ``record``) the measured errors, then assert the tolerances."""
    scn = m["scenario"]
    height = scn.tsunami.height_m
    errors = [e / height - 1.0 for e in m["eta"]]
    for name, x, e, p, tc, rise in zip(GAUGES, m["x"], errors, m["profile"], m["t"],
                                       m["level_rise"], strict=True):
        print(f"{name} x = {x:.2f} m: crest {100 * e:+.1f} % of H, t = {tc:.3f} s, "
              f"profile RMS {100 * p:.1f} % of H, still level in front of the wave "
              f"{1000 * rise:+.2f} mm above the reading at t = 0")
    c_err = m["celerity"] / m["c"] - 1.0
    print(f"celerity {m['celerity']:.4f} m/s vs sqrt(g (h + H)) = {m['c']:.4f} m/s: "
          f"{100 * c_err:+.2f} %")
    print(f"crest height lost from g1 to g4 (10 depths): {100 * m['loss_10_depths']:+.2f} % of H")
    if record is not None:
        for i, (name, eta, p) in enumerate(zip(GAUGES, m["eta"], m["profile"], strict=True)):
            bound = tol["height_first"] if i == 0 else tol["height_all"]
            record("solitary_wave", f"crest height at {name} [m], {label}", eta, height, bound)
            record("solitary_wave", f"sech^2 profile RMS / H at {name}, {label}", p, 0.0,
                   tol["profile"], error="value")
        record("solitary_wave", f"celerity [m/s], {label}", m["celerity"], m["c"],
               tol["celerity"])
        record("solitary_wave", f"crest height lost g1 -> g4 (10 h) / H, {label}",
               m["loss_10_depths"], 0.0, tol["loss_10_depths"], error="value")
    assert abs(errors[0]) <= tol["height_first"]
    assert all(abs(e) <= tol["height_all"] for e in errors)
    assert all(b <= a + 0.01 * height for a, b in zip(m["eta"], m["eta"][1:], strict=False)), \
        "a freely propagating solitary wave must not grow"
    assert abs(c_err) <= tol["celerity"]
    assert m["loss_10_depths"] <= tol["loss_10_depths"]
    assert max(m["profile"]) <= tol["profile"]
    assert m["leaks"] == 0


@pytest.mark.heavy(cpu_s=50)  # CPU seconds measured warm (tests/conftest.py: scheduled first)
def test_paddle_stroke_and_solitary_wave_at_gauges(tmp_path, record_validation):
    """h/dx = 10: the paddle ends its stroke at S; the wave matches H and sech^2, loses at most
    2 % of H over 10 depths and keeps its celerity within 1 % of sqrt(g (h + H)) (issue 16)."""
    m = measure(tmp_path, [])
    ts = m["scenario"].tsunami
    stroke = cm.goring_stroke(ts.height_m, ts.still_water_m, ts.wave_theory)
    moved = m["paddle_x"][-1] - m["paddle_x"][0]
    assert moved == pytest.approx(stroke, rel=1e-9)
    report_and_check(m, TOLERANCE, record_validation, "h/dx 10")


@pytest.mark.slow
@pytest.mark.heavy(cpu_s=300)  # make validate: started first
def test_solitary_wave_converges(tmp_path, record_validation):
    """h/dx = 20 (about 5 min on one core): the same checks hold, and the crest changes less over
    the 10 depths from g1 to g4 than at h/dx = 10 (issue 16: convergent)."""
    coarse = measure(tmp_path / "h_dx_10", [])
    fine = measure(tmp_path / "h_dx_20", ["sph.particle_spacing_m=0.0125"])
    report_and_check(fine, TOLERANCE, record_validation, "h/dx 20")
    print(f"crest change g1 -> g4: {100 * coarse['loss_10_depths']:+.2f} % of H at h/dx = 10, "
          f"{100 * fine['loss_10_depths']:+.2f} % at h/dx = 20")
    record_validation("solitary_wave", "|g1 -> g4 crest change| h/dx 20 over h/dx 10",
                      abs(fine["loss_10_depths"]) / abs(coarse["loss_10_depths"]), 0.0, 1.0,
                      error="value")
    assert abs(fine["loss_10_depths"]) < abs(coarse["loss_10_depths"])


def test_design_values_of_the_scenario():
    """The scenario's comment quotes k, c, S, T of Rayleigh's H = 0.075 m on h = 0.25 m."""
    scn = load_scenario("solitary-wave-2d")
    ts = scn.tsunami
    assert ts.wave_theory == "rayleigh"
    k, c = cm.solitary_wave_constants(ts.height_m, ts.still_water_m, 9.81, ts.wave_theory)
    assert (round(k, 2), round(c, 2)) == (1.66, 1.79)
    assert round(cm.goring_stroke(ts.height_m, ts.still_water_m, ts.wave_theory), 3) == 0.360
    assert round(cm.goring_duration(ts.height_m, ts.still_water_m, 9.81, ts.wave_theory), 2) \
        == 2.76
    assert math.isclose(ts.height_m / ts.still_water_m, 0.3)
