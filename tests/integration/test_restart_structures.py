"""Restarts of the body and structure scenarios end bitwise where an uninterrupted run ends.

One thread, coarse cases, a few steps each. The resumed run must reproduce every array of the
final checkpoint (particles, coupling, DEM state with its contact history, damage monitor),
``probes.csv`` byte for byte and ``damage.json`` up to its wall-clock fields (``wall_s``,
``solve_s``).

- breakwater-fracture, weakened (f_t = 100 Pa fails under self-weight at the first FEM check) and
  checked every 4 steps: stopped at step 3 (before the hand-over), resumed to step 7 (the
  hand-over at step 4 happens in the resumed part), resumed again from the post-hand-over
  checkpoint (QDEM body rebuilt from the failed cells, its state loaded) to step 12.
- breakwater-overturn (free caisson resting on the DEM seat plane): killed with SIGKILL after its
  first periodic checkpoint, resumed from it to t_end.
- dam-break-cubes-3d (three free cubes): stopped and resumed; a format-1 checkpoint is refused.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from pipelines.output import load_checkpoint, save_checkpoint

ROOT = Path(__file__).resolve().parents[2]
ONE = ["--threads", "1", "--quiet", "--no-pictures"]
FRACTURE = ["--set", "structure.tensile_strength_pa=100.0", "--set", "fem.check_interval_steps=4",
            "--set", "fem.fragment_interval_steps=3", "--set", "time.probe_interval_s=0.001", *ONE]
OVERTURN = ["--t-end", "0.015", "--set", "time.checkpoint_interval_s=0.004",
            "--set", "time.probe_interval_s=0.001", *ONE]
CUBES = ["--set", "sph.particle_spacing_m=0.04", "--set", "time.probe_interval_s=0.002", *ONE]


def _without_timings(data):
    if isinstance(data, dict):
        return {k: _without_timings(v) for k, v in data.items()
                if k not in ("wall_s", "solve_s", "phase_seconds_before")}
    if isinstance(data, list):
        return [_without_timings(v) for v in data]
    return data


def assert_same_run(full: Path, part: Path) -> dict:
    """Final checkpoints equal array by array, probes.csv equal as text; returns part's meta."""
    a, meta_a = load_checkpoint(full / "checkpoint.npz")
    b, meta_b = load_checkpoint(part / "checkpoint.npz")
    assert (meta_a["steps"], meta_a["time_s"]) == (meta_b["steps"], meta_b["time_s"])
    assert sorted(a) == sorted(b)
    differ = [k for k in a if a[k].shape != b[k].shape
              or not np.array_equal(a[k], b[k], equal_nan=True)]
    assert differ == []
    # as JSON text: NaN (no FEM check yet) compares equal there
    assert (json.dumps(_without_timings(meta_a.get("damage")))
            == json.dumps(_without_timings(meta_b.get("damage"))))
    assert (full / "probes.csv").read_text() == (part / "probes.csv").read_text()
    if (full / "damage.json").exists():
        da = json.loads((full / "damage.json").read_text())
        db = json.loads((part / "damage.json").read_text())
        assert json.dumps(_without_timings(da)) == json.dumps(_without_timings(db))
    return meta_b


def test_fracture_restart_before_and_after_handover_is_bitwise(cli, tmp_path):
    """Stop before the hand-over, resume across it, stop, resume the QDEM body: bitwise."""
    full, part = tmp_path / "full", tmp_path / "part"
    ck = str(part / "checkpoint.npz")
    proc = cli("run", "breakwater-fracture", "--out", str(full), "--max-steps", "12", *FRACTURE)
    assert proc.returncode == 0, proc.stderr
    for extra in (["--max-steps", "3"], ["--max-steps", "4", "--restart", ck],
                  ["--max-steps", "5", "--restart", ck]):
        proc = cli("run", "breakwater-fracture", "--out", str(part), *extra, *FRACTURE)
        assert proc.returncode == 0, proc.stderr
        if extra[1] == "4":  # the second resume starts after the hand-over
            _, meta = load_checkpoint(part / "checkpoint.npz")
            assert meta["steps"] == 7 and meta["damage"]["handover"]["step"] == 4
    meta = assert_same_run(full, part)
    assert meta["steps"] == 12
    damage = json.loads((part / "damage.json").read_text())
    assert damage["handover_done"] is True and damage["handover"]["step"] == 4
    assert [c["step"] for c in damage["fem_checks"]] == [4]


def test_overturn_killed_run_resumes_bitwise(cli, tmp_path):
    """SIGKILL after the first periodic checkpoint; the resumed run ends bitwise."""
    full, part = tmp_path / "full", tmp_path / "part"
    proc = cli("run", "breakwater-overturn", "--out", str(full), *OVERTURN)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.Popen(
        [sys.executable, "-m", "pipelines", "run", "breakwater-overturn", "--out", str(part),
         *OVERTURN], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not (part / "checkpoint.npz").exists() and run.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.kill(run.pid, signal.SIGKILL)  # the run's own process, by its id
    run.communicate()
    assert json.loads((part / "run.json").read_text())["status"] == "running"  # killed mid-run
    _, meta = load_checkpoint(part / "checkpoint.npz")
    assert 0 < meta["steps"] and meta["time_s"] < 0.015
    proc = cli("run", "breakwater-overturn", "--out", str(part), "--restart",
               str(part / "checkpoint.npz"), *OVERTURN)
    assert proc.returncode == 0, proc.stderr
    a, _ = load_checkpoint(part / "checkpoint.npz")
    assert a["coupling.dem.hist0_count"].sum() > 0  # the seat contacts carry tangential history
    assert_same_run(full, part)


def test_free_cubes_restart_is_bitwise(cli, tmp_path):
    """Stopped and resumed free cubes end bitwise; format-1 and junk checkpoints are refused."""
    full, part = tmp_path / "full", tmp_path / "part"
    proc = cli("run", "dam-break-cubes-3d", "--out", str(full), "--max-steps", "60", *CUBES)
    assert proc.returncode == 0, proc.stderr
    for extra in (["--max-steps", "25"],
                  ["--max-steps", "35", "--restart", str(part / "checkpoint.npz")]):
        proc = cli("run", "dam-break-cubes-3d", "--out", str(part), *extra, *CUBES)
        assert proc.returncode == 0, proc.stderr
    assert_same_run(full, part)
    arrays, meta = load_checkpoint(part / "checkpoint.npz")
    del meta["format_version"]  # as written before the coupling and DEM state were saved
    save_checkpoint(tmp_path / "old.npz", arrays, meta)
    proc = cli("run", "dam-break-cubes-3d", "--out", str(part), "--restart",
               str(tmp_path / "old.npz"), *CUBES)
    assert proc.returncode == 2
    assert "checkpoint format 1" in proc.stderr
    (tmp_path / "junk.npz").write_bytes(b"not a checkpoint")
    proc = cli("run", "dam-break-cubes-3d", "--out", str(part), "--restart",
               str(tmp_path / "junk.npz"), *CUBES)
    assert proc.returncode == 2 and "not a checkpoint.npz" in proc.stderr
