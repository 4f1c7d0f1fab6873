"""``tsunami run --backend cuda`` on a machine without GPU and without the simulator: exit 2."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.cuda


def _env_without_simulator() -> dict:
    env = dict(os.environ)
    env.pop("NUMBA_ENABLE_CUDASIM", None)
    return env


def test_backend_cuda_without_gpu_exits_2_with_one_line(tmp_path):
    """One clear line on stderr, exit code 2, nothing built."""
    env = _env_without_simulator()
    probe = subprocess.run(
        [sys.executable, "-c", "from numba import cuda; print(cuda.is_available())"],
        capture_output=True, text=True, env=env, check=False,
    )
    if probe.stdout.strip() == "True":
        pytest.skip("a real GPU is present")
    proc = subprocess.run(
        [sys.executable, "-m", "pipelines", "run", "dam-break-2d", "--backend", "cuda",
         "--max-steps", "1", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, cwd=ROOT, env=env, timeout=300, check=False,
    )
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "--backend cuda" in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "run").exists()


def test_cpu_path_never_imports_numba_cuda():
    """Building and stepping a CPU FluidSystem through the pipeline leaves numba.cuda unimported."""
    code = (
        "import sys\n"
        "from pipelines.case import build_case\n"
        "from pipelines.scenario import load_scenario\n"
        "import pipelines.runner, dem_stage.system\n"
        "scn = load_scenario('dam-break-2d', ['sph.particle_spacing_m=0.02'])\n"
        "build_case(scn).system().step()\n"
        "print('numba.cuda' in sys.modules)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                          env=_env_without_simulator(), timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "False"
