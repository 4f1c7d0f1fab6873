"""Solitary-wave paddle: the trajectory solves dX/dt = c eta(X, t) / (h + eta).

Goring (1978) with Boussinesq's wave and Guizien & Barthelemy (2002) with Rayleigh's: the same law
with each theory's wave number (``coupling_math.solitary_wave_number``).
"""

import math

import numpy as np
import pytest

from coupling import coupling_math as cm

G = 9.81
# (H, h) [m], H/h = 0.02 .. 0.6, with either theory
CASES = [(H, h, theory) for H, h in ((0.06, 0.3), (0.2, 1.0), (0.01, 0.5), (0.3, 0.5))
         for theory in cm.SOLITARY_THEORIES]
CASE_KEYS = ("height", "depth", "theory")


def motion(height, depth, t, theory):
    return np.array([cm.goring_paddle_motion(height, depth, G, float(s), theory) for s in t]).T


@pytest.mark.parametrize(CASE_KEYS, CASES)
def test_velocity_is_depth_averaged_fluid_velocity_under_the_wave(height, depth, theory):
    """dX/dt = c eta(X, t) / (h + eta) with eta the theory's wave whose crest passes X(T/2)."""
    k, c = cm.solitary_wave_constants(height, depth, G, theory)
    period = cm.goring_duration(height, depth, G, theory)
    t = np.linspace(0.01, 0.99, 97) * period
    x, v, _ = motion(height, depth, t, theory)
    crest = 0.5 * cm.goring_stroke(height, depth, theory) + c * (t - 0.5 * period)
    eta = height / np.cosh(k * (x - crest)) ** 2
    assert np.allclose(v, c * eta / (depth + eta), rtol=1e-10, atol=1e-13)


@pytest.mark.parametrize(CASE_KEYS, CASES)
def test_displacement_velocity_acceleration_are_consistent(height, depth, theory):
    period = cm.goring_duration(height, depth, G, theory)
    t = np.linspace(0.0, period, 40001)
    x, v, a = motion(height, depth, t, theory)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    assert np.abs(integral - x).max() < 1e-6 * cm.goring_stroke(height, depth, theory)
    eps = 1e-6 * period
    for s in (0.2 * period, 0.45 * period, 0.7 * period):
        fd = (cm.goring_paddle_motion(height, depth, G, s + eps, theory)[1]
              - cm.goring_paddle_motion(height, depth, G, s - eps, theory)[1]) / (2 * eps)
        assert cm.goring_paddle_motion(height, depth, G, s, theory)[2] == pytest.approx(
            fd, rel=1e-6)


@pytest.mark.parametrize(CASE_KEYS, CASES)
def test_starts_at_rest_and_stops_after_the_stroke(height, depth, theory):
    def at(t):
        return cm.goring_paddle_motion(height, depth, G, t, theory)

    period = cm.goring_duration(height, depth, G, theory)
    stroke = cm.goring_stroke(height, depth, theory)
    k, c = cm.solitary_wave_constants(height, depth, G, theory)
    assert at(-1.0) == (0.0, 0.0, 0.0)
    assert at(0.0)[:2] == (pytest.approx(0.0, abs=1e-15), 0.0)
    x_end, v_end, a_end = at(period + 1.0)
    assert x_end == pytest.approx(stroke, rel=1e-14) and v_end == a_end == 0.0
    # stroke ~ 2 H / (k h): the wave volume 2 H / k per unit width pushed in over the depth h;
    # Rayleigh's wave is sqrt(1 + H/h) wider, so it pushes that much more water
    wider = math.sqrt(1 + height / depth) if theory == "rayleigh" else 1.0
    assert stroke == pytest.approx(2 * height / (k * depth), rel=1.5e-3)
    assert stroke == pytest.approx(math.sqrt(16 * height / (3 * depth)) * depth * wider,
                                   rel=1.5e-3)
    # just inside the stroke the speed is 0.2-0.33 % of the peak c a / (1 + a): essentially at rest
    a = height / depth
    v0 = at(1e-9 * period)[1]
    assert v0 < 3.4e-3 * c * a / (1 + a)
    peak = at(0.5 * period)
    assert peak[0] == pytest.approx(0.5 * stroke, rel=1e-12)
    assert peak[1] == pytest.approx(c * a / (1 + a), rel=1e-12)
    assert peak[2] == pytest.approx(0.0, abs=1e-9 * c * c * k)


@pytest.mark.parametrize("theory", cm.SOLITARY_THEORIES)
def test_phase_inverts_the_time_relation_for_extreme_arguments(theory):
    height, depth = 0.3, 0.5
    k, c = cm.solitary_wave_constants(height, depth, G, theory)
    a = height / depth
    period = cm.goring_duration(height, depth, G, theory)
    for frac in np.concatenate([np.linspace(0.0, 1.0, 41), [1e-12, 1 - 1e-12]]):
        t = frac * period
        th = cm.goring_phase(height, depth, G, t, theory)
        assert -cm.GORING_HALF_PHASE <= th <= cm.GORING_HALF_PHASE
        lhs = k * c * (t - 0.5 * period)
        assert th + a * math.tanh(th) == pytest.approx(lhs, abs=1e-12 * (1 + abs(lhs)))


def test_boussinesq_elevation():
    height, depth = 0.06, 0.3
    k, c = cm.solitary_wave_constants(height, depth, G)
    assert c == pytest.approx(math.sqrt(G * 0.36))
    assert k == pytest.approx(math.sqrt(3 * 0.06 / (4 * 0.3**3)))
    assert cm.solitary_wave_elevation(height, depth, G, 0.0) == height
    assert cm.solitary_wave_elevation(height, depth, G, 1 / k) == pytest.approx(
        height / math.cosh(1.0) ** 2)


def test_rayleigh_wave_number():
    """Rayleigh (1876): k = sqrt(3 H / (4 h^2 (h + H))), between Boussinesq's and Fenton's (1972)
    third-order Euler value k h = sqrt(3 eps / 4) (1 - 5 eps / 8 + 71 eps^2 / 128) at eps = 0.3."""
    height, depth = 0.075, 0.25
    k_b = cm.solitary_wave_number(height, depth, "boussinesq")
    k_r = cm.solitary_wave_number(height, depth, "rayleigh")
    assert k_r == pytest.approx(math.sqrt(3 * height / (4 * depth**2 * (depth + height))))
    assert k_b / k_r == pytest.approx(math.sqrt(1.3))
    eps = height / depth
    k_fenton = math.sqrt(0.75 * eps) * (1 - 5 * eps / 8 + 71 * eps**2 / 128) / depth
    assert abs(k_r - k_fenton) < 0.05 * k_fenton < abs(k_b - k_fenton)
    assert cm.solitary_wave_elevation(height, depth, G, 1 / k_r, "rayleigh") == pytest.approx(
        height / math.cosh(1.0) ** 2)
    with pytest.raises(ValueError, match="kdv"):
        cm.solitary_wave_number(height, depth, "kdv")
