"""Momentum of fluid + free body (+ impulse taken by the fixed walls) is conserved to round-off."""

import numpy as np

from pipelines.coupled_case import build_coupled_case
from pipelines.scenario import load_scenario

CASE = """
name = "momentum-box"
dimension = 2
[tank]
lower_m = [0.0, 0.0]
upper_m = [0.4, 0.3]
open_top = false
[[fluid]]
lower_m = [0.0, 0.0]
upper_m = [0.4, 0.3]
[[body]]
name = "box"
lower_m = [0.14, 0.1]
upper_m = [0.26, 0.18]
motion = "free"
density_kg_m3 = 700.0
velocity_m_s = [0.3, 0.1]
[coupling]
tank_planes = false
[sph]
particle_spacing_m = 0.02
gravity_m_s2 = 0.0
expected_max_speed_m_s = 1.0
kinematic_viscosity_m2_s = 1.0e-4
artificial_viscosity = 0.05
"""


def test_fluid_body_wall_momentum_conserved(tmp_path):
    path = tmp_path / "momentum.toml"
    path.write_text(CASE)
    system = build_coupled_case(load_scenario(str(path))).system(wall_forces=True)
    p0 = system.total_momentum().copy()
    scale = abs(system.dem.body_mass[0]) * 0.3
    wall_impulse = np.zeros(3)
    body_impulse = np.zeros(3)
    drift = 0.0
    for _ in range(150):
        dt = system.step()
        wall_impulse += dt * system.wall_force()
        body_impulse += dt * system.body_force[0]
        drift = max(drift, float(np.abs(system.total_momentum() + wall_impulse - p0).max()))
    print(f"momentum drift {drift:.3e} kg m/s per m (body momentum {scale:.3e}); "
          f"fluid impulse on the body {body_impulse}")
    assert np.linalg.norm(body_impulse) > 1e-3 * scale  # the fluid really acted on the body
    assert drift < 1e-12 * scale * 150
