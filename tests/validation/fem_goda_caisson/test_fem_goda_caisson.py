"""Sliding and overturning SF of a caisson under Goda wave pressure vs a hand calculation (1e-6)."""

import math

import pytest
from mpi4py import MPI

from fem_stage import geometry, loads, mesh, results, solver

B, LY, HC, ZB = 16.0, 10.0, 18.0, -14.0  # caisson width (flow), length, height, base elevation
H, T, h, d = 8.0, 12.0, 18.0, 12.0  # Goda: H_max, period, depth, depth above armour
RHO_W, RHO_C, G, MU = 1030.0, 2300.0, 9.81, 0.6


def hand_calculation():
    """Goda (2000) sec. 4.2 written out for beta = 0, lambda = 1, h_b = h."""
    L = G * T**2 / (2 * math.pi)  # deep-water start; fixed-point on the dispersion relation
    for _ in range(200):
        L = G * T**2 / (2 * math.pi) * math.tanh(2 * math.pi * h / L)
    h_prime = 0.0 - ZB  # 14 m
    h_c = ZB + HC  # 4 m crest above SWL
    a1 = 0.6 + 0.5 * ((4 * math.pi * h / L) / math.sinh(4 * math.pi * h / L)) ** 2
    a2 = min((h - d) / (3 * h) * (H / d) ** 2, 2 * d / H)
    a3 = 1 - h_prime / h * (1 - 1 / math.cosh(2 * math.pi * h / L))
    eta = 0.75 * 2 * H  # 12 m > h_c
    p1 = 0.5 * 2 * (a1 + a2) * RHO_W * G * H
    p3 = a3 * p1
    p4 = p1 * (1 - h_c / eta)
    pu = 0.5 * 2 * a1 * a3 * RHO_W * G * H
    # horizontal force (per metre) and moment about the heel (base level): two trapezoids
    P1, P2 = 0.5 * (p3 + p1) * h_prime, 0.5 * (p1 + p4) * h_c
    arm1 = h_prime * (p3 + 2 * p1) / (3 * (p3 + p1))  # centroid height above base of trapezoid 1
    arm2 = h_prime + h_c * (p1 + 2 * p4) / (3 * (p1 + p4))
    P = (P1 + P2) * LY
    MP = (P1 * arm1 + P2 * arm2) * LY
    U = 0.5 * pu * B * LY
    MU_ = U * 2 * B / 3
    W = (RHO_C * HC - RHO_W * h_prime) * G * B * LY  # weight less buoyancy below SWL
    Wt = W * B / 2
    return {"sliding_sf": MU * (W - U) / P, "overturning_sf": (Wt - MU_) / MP, "P": P, "U": U,
            "W": W, "MP": MP, "MU": MU_}


@pytest.fixture(scope="module")
def goda():
    return loads.Goda(wave_height_m=H, wave_period_s=T, water_depth_m=h, depth_above_armour_m=d)


@pytest.mark.parametrize("with_mound", [False, True])
def test_goda_safety_factors(goda, with_mound):
    cut = goda.kink_levels_z(ZB, ZB + HC)
    if with_mound:
        sm = mesh.from_builder(geometry.build_caisson_breakwater, MPI.COMM_WORLD, length_x_m=B, width_y_m=LY,
                               height_z_m=HC, base_z_m=ZB, mesh_size_m=4.0, cut_levels_z=cut)
    else:
        sm = mesh.from_builder(geometry.build_caisson, MPI.COMM_WORLD, length_x_m=B, width_y_m=LY,
                               height_z_m=HC, base_z_m=ZB, mesh_size_m=4.0, cut_levels_z=cut)
    sol = solver.solve(sm, loads=[goda])
    st = results.stability(sol, friction=MU, water_density_kg_m3=RHO_W)
    ref = hand_calculation()
    rel = {
        "P": st["horizontal_n"] / ref["P"] - 1, "U": st["uplift_n"] / ref["U"] - 1,
        "W": st["weight_n"] / ref["W"] - 1, "M_P": st["horizontal_moment_nm"] / ref["MP"] - 1,
        "M_U": st["uplift_moment_nm"] / ref["MU"] - 1,
        "SF_s": st["sliding_sf"] / ref["sliding_sf"] - 1,
        "SF_o": st["overturning_sf"] / ref["overturning_sf"] - 1,
    }
    print(f"Goda caisson (mound={with_mound}): SF_s {st['sliding_sf']:.8f} (hand {ref['sliding_sf']:.8f}), "
          f"SF_o {st['overturning_sf']:.8f} (hand {ref['overturning_sf']:.8f}); rel errors "
          + ", ".join(f"{k} {v:.1e}" for k, v in rel.items()))
    for v in rel.values():
        assert abs(v) < 1e-6
