"""Stability pair: a caisson on free DEM stones stays under the low bore, moves under the high one.

Issue 19, item 4 and acceptance 3 (README.md). ``breakwater-mound-safe`` (H = 1.2 m) and
``breakwater-mound-unsafe`` (H = 4 m) differ only in ``tsunami.height_m``; the heights were chosen
from the pre-run estimate (``pipelines.caisson_stability.hydrostatic_estimate``, the scenario
files). Each run's verdict is read from its own ``stability.json`` (the MLIT safety factors
formed from the run's loads at every probe row). ``breakwater-mound-fixed`` (today's model: the
caisson on a fixed block with a seat plane, the unsafe bore) is run beside them and reported.
``slow``: three coupled runs of 2.5 s on two cores.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
#: issue 19, acceptance 3: the safe case stays put
SAFE_SLIDE_M, SAFE_TILT_DEG, SAFE_SF = 1.0e-3, 0.05, 1.2
#: the unsafe case moves measurably: 10 times the safe bounds
MOVED_SLIDE_M, MOVED_TILT_DEG = 1.0e-2, 0.5


def _start(name: str, out: Path) -> subprocess.Popen:
    args = [sys.executable, "-m", "pipelines", "run", name, "--out", str(out), "--quiet",
            "--no-pictures", "--threads", "1"]
    return subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


@pytest.mark.slow
def test_safe_caisson_stays_unsafe_one_moves(tmp_path, record_validation):
    names = ("breakwater-mound-safe", "breakwater-mound-unsafe", "breakwater-mound-fixed")
    procs = {n: _start(n, tmp_path / n) for n in names[:2]}
    res = {}
    for name, proc in procs.items():
        _, err = proc.communicate(timeout=3600)
        assert proc.returncode == 0, (name, err[-2000:])
        res[name] = json.loads((tmp_path / name / "stability.json").read_text())
    fixed = _start(names[2], tmp_path / names[2])
    _, err = fixed.communicate(timeout=3600)
    assert fixed.returncode == 0, err[-2000:]
    res[names[2]] = json.loads((tmp_path / names[2] / "stability.json").read_text())
    keys = ("slide_max_m", "tilt_max_deg", "settle_max_m", "P_max_n", "U_min_n", "U_max_n",
            "sf_sliding_min", "sf_overturning_min", "motion_start_s",
            "sf_sliding_at_motion_start", "sf_sliding_min_before_motion",
            "sf_overturning_min_before_motion", "stones_moved_max", "stones_moved_m3_final",
            "scour_max_m")
    for name, r in res.items():
        print(name, {k: r.get(k) for k in keys})
    safe, unsafe = res[names[0]], res[names[1]]
    record_validation("breakwater_mound", "safe: peak slide [m]", safe["slide_max_m"], 0.0,
                      SAFE_SLIDE_M, error="value", unit="m")
    record_validation("breakwater_mound", "safe: peak tilt [deg]", safe["tilt_max_deg"], 0.0,
                      SAFE_TILT_DEG, error="value", unit="deg")
    assert safe["slide_max_m"] < SAFE_SLIDE_M and safe["tilt_max_deg"] < SAFE_TILT_DEG
    for key in ("sf_sliding_min", "sf_overturning_min"):  # None: no load at all
        assert safe[key] is None or safe[key] > SAFE_SF, (key, safe[key])
    # the unsafe one moves, and its own report says SF < 1 when the motion starts
    assert unsafe["motion_start_s"] is not None
    assert unsafe["slide_max_m"] > MOVED_SLIDE_M or unsafe["tilt_max_deg"] > MOVED_TILT_DEG
    onset = min(x for x in (unsafe["sf_sliding_min_before_motion"],
                            unsafe["sf_overturning_min_before_motion"]) if x is not None)
    record_validation("breakwater_mound", "unsafe: min SF in 0.1 s before the motion", onset,
                      1.0, 1.0, error="absolute")
    assert onset < 1.0
