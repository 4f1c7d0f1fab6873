"""A coupled run (free body, DEM contact planes, no-slip kick) is identical with 1 and 2 threads."""

import os
import subprocess
import sys

SCRIPT = r"""
import hashlib, numpy as np
from pipelines.scenario import load_scenario
from pipelines.coupled_case import build_coupled_case
scn = load_scenario("floating-box-2d", ["sph.particle_spacing_m=0.02"])
system = build_coupled_case(scn).system()
for _ in range(60):
    system.step()
f = system.fluid
order = np.argsort(f.ids)
h = hashlib.sha256()
for arr in (f.position[:, order], f.velocity[:, order], f.density[order],
            system.dem.body_position, system.dem.body_velocity, system.dem.body_omega,
            system.body_force):
    h.update(np.ascontiguousarray(arr).tobytes())
print(h.hexdigest(), system.time)
"""


def run_with_threads(n: int) -> str:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(n))
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env,
                         check=True, timeout=600)
    return out.stdout.strip()


def test_coupled_one_and_two_threads_identical():
    one = run_with_threads(1)
    two = run_with_threads(2)
    print(one, two)
    assert one == two
