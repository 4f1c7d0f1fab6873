"""CPU/CUDA parity of whole ``CoupledSystem.step`` calls (float64 to 1e-12).

The same tiny 2-D tank is built through ``pipelines.coupled_case`` on both backends: fluid, fixed
tank walls (tag -1), a free floating box (a rigid DEM clump) and a prescribed oscillating paddle.
A few coupled steps cover the SPH step with moving solids, the per-body load reduction with the
device body centres, the scatter to the DEM spheres, the DEM advance and the solid-kinematics
update, and the host read-back of the outputs. Compared by persistent id (the cell sort reorders
the slots).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from sph_cases import by_id, relative_difference

from pipelines.coupled_case import build_coupled_case
from pipelines.scenario import load_scenario
from tests.conftest import ROOT

pytestmark = pytest.mark.cuda

TOL = 1e-12
STEPS = 3  # the second is a Shepard step (shepard_interval = 2)

CASE = """
name = "coupled-parity"
dimension = 2
[tank]
lower_m = [0.0, 0.0]
upper_m = [0.2, 0.16]
[[fluid]]
lower_m = [0.0, 0.0]
upper_m = [0.2, 0.1]
[[body]]
name = "box"
lower_m = [0.06, 0.06]
upper_m = [0.12, 0.12]
motion = "free"
density_kg_m3 = 600.0
velocity_m_s = [0.1, -0.05]
[[body]]
name = "paddle"
lower_m = [0.16, 0.02]
upper_m = [0.18, 0.08]
motion = "prescribed"
velocity_m_s = [-0.05, 0.0]
amplitude_m_s = [0.02, 0.01]
period_s = 0.05
[coupling]
tank_planes = true
youngs_modulus_pa = 3.0e7  # two DEM sub-steps per fluid step (1e8: three; each costs seconds here)
[sph]
particle_spacing_m = 0.02
expected_max_speed_m_s = 1.0
kinematic_viscosity_m2_s = 1.0e-4
artificial_viscosity = 0.05
delta_sph = 0.1
shepard_interval = 2
"""


@pytest.fixture(scope="module")
def systems(tmp_path_factory):
    """(cpu, gpu) coupled systems after STEPS steps, and the dt of every step of each."""
    path = tmp_path_factory.mktemp("coupled") / "coupled-parity.toml"
    path.write_text(CASE)
    case = build_coupled_case(load_scenario(str(path)))
    cpu = case.system(backend="cpu", wall_forces=True)
    gpu = case.system(backend="cuda", wall_forces=True)
    dts = [(cpu.step(), gpu.step()) for _ in range(STEPS)]
    return cpu, gpu, dts


def test_coupled_steps_agree(systems):
    """Fluid and solid particles, body loads and DEM body state agree after a few steps."""
    cpu, gpu, dts = systems
    for dt_c, dt_g in dts:
        assert abs(dt_c - dt_g) <= TOL * dt_c
    diffs = {}
    for family, names in (("fluid", ("position", "velocity", "density")),
                          ("solids", ("position", "velocity", "acceleration", "pressure"))):
        for name in names:
            diffs[f"{family}.{name}"] = (by_id(cpu, family, name), by_id(gpu, family, name))
    diffs["solid_force"] = (cpu.sph.solid_force[:, np.argsort(cpu.solids.ids)],
                            gpu.kernels.to_host(gpu.sph.solid_force)[
                                :, np.argsort(gpu.host("solids", "ids"))])
    for name in ("body_force", "body_torque"):
        diffs[name] = (getattr(cpu, name), getattr(gpu, name))
    for name in ("body_centers", "body_velocities", "body_rotations", "wall_force"):
        diffs[name] = (getattr(cpu, name)(), getattr(gpu, name)())
    for name in ("body_position", "body_velocity", "body_quaternion", "body_omega", "position",
                 "velocity"):
        diffs[f"dem.{name}"] = (cpu.dem.host(name), gpu.dem.host(name))
    report = {}
    for name, (a, b) in diffs.items():
        assert np.shape(a) == np.shape(b), name
        report[name] = relative_difference(a, b)
    print("relative differences:", {k: f"{v:.1e}" for k, v in report.items()})
    for name, d in report.items():
        assert d <= TOL, (name, d)
    # the case exercises what it claims: loads on both bodies, a turning box, a moving paddle
    assert np.all(np.abs(cpu.body_force[:, :2]).max(axis=1) > 0)
    assert abs(cpu.dem.body_omega[0, 2]) > 0
    assert abs(cpu.body_vel[1, 0]) > 0
    assert np.abs(cpu.wall_force()).max() > 0


def test_coupled_outputs_agree(systems):
    """Health check, leak count and momentum read back from the device match the CPU."""
    cpu, gpu, _ = systems
    assert cpu.check_health() is None and gpu.check_health() is None
    np.testing.assert_array_equal(cpu.leaks(margin=0.0), gpu.leaks(margin=0.0))
    assert relative_difference(cpu.total_momentum(), gpu.total_momentum()) <= 1e-10
    assert gpu.backend == "cuda" and gpu.dem.backend == "cuda"


def test_coupled_cpu_path_never_imports_numba_cuda():
    """A coupled CPU step (bodies, DEM) leaves numba.cuda unimported."""
    code = (
        "import sys\n"
        "from pipelines.coupled_case import build_coupled_case\n"
        "from pipelines.scenario import load_scenario\n"
        "scn = load_scenario('floating-box-2d', ['sph.particle_spacing_m=0.04'])\n"
        "build_coupled_case(scn).system().step()\n"
        "print('numba.cuda' in sys.modules)\n"
    )
    env = dict(os.environ)
    env.pop("NUMBA_ENABLE_CUDASIM", None)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                          env=env, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "False"
