"""Results are bitwise identical for 1 and 2 numba threads (gather-form kernels, stable sort)."""

import os
import subprocess
import sys

SCRIPT = r"""
import hashlib, numpy as np
from pipelines.scenario import load_scenario
from pipelines.case import build_case
scn = load_scenario("dam-break-2d", ["sph.particle_spacing_m=0.0146", "sph.delta_sph=0.1",
                                     "sph.density_diffusion='fourtakas'",
                                     "sph.particle_shifting=true"])
system = build_case(scn).system()
for _ in range(120):  # 120 steps with the shifting pass cost what 150 without it did
    system.step()
f = system.fluid
order = np.argsort(f.ids)
h = hashlib.sha256()
for arr in (f.position[:, order], f.velocity[:, order], f.density[order]):
    h.update(np.ascontiguousarray(arr).tobytes())
print(h.hexdigest(), system.time)
"""


def run_with_threads(n: int) -> str:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(n))
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env,
                         check=True, timeout=600)
    return out.stdout.strip()


def test_one_and_two_threads_identical():
    """SHA-256 of positions, velocities and densities after 120 dam-break steps (with the
    hydrostatic-consistent diffusion and particle shifting)."""
    one = run_with_threads(1)
    two = run_with_threads(2)
    assert one == two
