"""Design-load formulas, input checks and the scattered-point interpolation (no mesh needed)."""

import math

import numpy as np
import pytest

from fem_stage import loads
from fem_stage.errors import InputError
from fem_stage.materials import Material
from fem_stage.point_pressure import PointPressureLoad, interpolate_points

GEO = loads.Geometry(seaward_x_m=0.0, heel_x_m=10.0, base_z_m=0.0, top_z_m=10.0)


def test_wavelength_satisfies_dispersion():
    for T, h in ((12.0, 18.0), (5.0, 100.0), (20.0, 3.0)):
        L = loads.wavelength_m(T, h)
        assert abs(L - 9.81 * T**2 / (2 * math.pi) * math.tanh(2 * math.pi * h / L)) < 1e-9 * L


def test_mlit_profile_and_top_check():
    term = loads.Mlit(inundation_depth_m=2.0, coefficient=3.0).terms(GEO)[0]
    z = np.array([0.0, 3.0, 6.0, 7.0])
    p = term.evaluate(np.c_[np.zeros(4), np.zeros(4), z])
    np.testing.assert_allclose(p, 1030 * 9.81 * np.maximum(6.0 - z, 0.0), rtol=1e-14)
    with pytest.raises(InputError, match="above the structure top"):
        loads.Mlit(inundation_depth_m=11.0).terms(GEO)
    with pytest.raises(InputError, match="coefficient"):
        loads.Mlit(coefficient=2.5)


def test_tanimoto_values():
    front, uplift = loads.Tanimoto(incident_amplitude_m=1.0, still_water_z_m=4.0).terms(GEO)
    p1 = 2.2 * 1030 * 9.81
    assert front.values == (p1, p1, 0.0) and front.knots == (0.0, 4.0, 7.0)
    assert uplift.values == (p1, 0.0)


def test_material_rejects_incompressible():
    with pytest.raises(InputError, match="poisson_ratio"):
        Material(poisson_ratio=0.5)


def test_point_interpolation_reproduces_linear_field_in_3d_and_on_a_plane():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 1, size=(3000, 3))
    f = lambda x: 1e5 + 2e4 * x[:, 0] - 3e4 * x[:, 1] + 5e3 * x[:, 2]  # noqa: E731
    q = rng.uniform(0.2, 0.8, size=(50, 3))
    np.testing.assert_allclose(interpolate_points(pts, f(pts), q, 0.15), f(q), rtol=1e-9)
    plane = pts.copy()
    plane[:, 0] = 0.0  # samples on the face x = 0, field varies in y and z only
    g = lambda x: 1e5 - 3e4 * x[:, 1] + 5e3 * x[:, 2]  # noqa: E731
    q[:, 0] = 0.0
    np.testing.assert_allclose(interpolate_points(plane, g(plane), q, 0.15), g(q), rtol=1e-9)


def test_point_interpolation_is_zero_outside_support():
    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    out = interpolate_points(pts, [1.0, 2.0], [[5.0, 0, 0], [0.05, 0, 0]], 0.5)
    assert out[0] == 0.0 and abs(out[1] - 1.5) < 1e-12


def test_point_load_rejects_bad_shapes():
    with pytest.raises(InputError, match="shape"):
        PointPressureLoad(np.zeros((3, 2)), np.zeros(3), 0.1)
    with pytest.raises(InputError, match="above the structure top"):
        PointPressureLoad(np.array([[0, 0, 20.0]]), np.ones(1), 0.1).check(GEO)
