"""``tsunami fem-check`` under ``mpiexec -n 2`` gives the same report as 1 rank."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
PY = Path(sys.executable)
MPIEXEC = PY.parent / "mpiexec"


def _run(out, n):
    cmd = [str(PY), "-m", "pipelines", "fem-check", "weak-caisson", "--out", str(out)]
    if n > 1:
        cmd = [str(MPIEXEC), "-n", str(n), *cmd]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads((out / "fem_report.json").read_text())


@pytest.mark.mpi
@pytest.mark.skipif(not MPIEXEC.exists(), reason="mpiexec not in the venv")
def test_two_ranks_same_report(tmp_path):
    one = _run(tmp_path / "n1", 1)
    two = _run(tmp_path / "n2", 2)
    assert one["mpi_size"] == 1 and two["mpi_size"] == 2
    f1, f2 = one["failure"], two["failure"]
    rel = abs(f1["max_index"] / f2["max_index"] - 1)
    print(f"MPI: max index 1 rank {f1['max_index']:.15g}, 2 ranks {f2['max_index']:.15g} (rel {rel:.1e}); "
          f"failed cells {f1['failed_cell_count']} vs {f2['failed_cell_count']}")
    assert rel < 1e-9
    assert f1["failed_cells"] == f2["failed_cells"]
    assert f1["utilisation_max_cell"] == f2["utilisation_max_cell"]
    for key in ("sliding_sf", "overturning_sf"):
        assert abs(one["stability"][key] / two["stability"][key] - 1) < 1e-10
    assert (tmp_path / "n2" / "plots" / "failure.png").is_file()
    assert (tmp_path / "n2" / "fields.xdmf").is_file()
    assert json.loads((tmp_path / "n2" / "run.json").read_text())["mpi_size"] == 2
