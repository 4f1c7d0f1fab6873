"""1 vs 2 threads give bitwise identical DEM results (issue 3, acceptance 6)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

CASE = Path(__file__).with_name("determinism_case.py")
ROOT = CASE.parents[3]


def _run(threads: int) -> str:
    # The tree under test first on the path (a script's own folder is sys.path[0], not the root).
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads), PYTHONPATH=path)
    out = subprocess.run(
        [sys.executable,
            str(CASE)], env=env, capture_output=True, text=True, check=True, timeout=600
    )
    return out.stdout.strip()


def test_one_and_two_threads_bitwise_identical():
    one = _run(1)
    two = _run(2)
    digest, alive, steps = one.split()
    # The case must really exercise fracture (some, not all quadruples removed) and many steps.
    assert 0 < int(alive) < 768
    assert int(steps) > 1000
    assert one == two
