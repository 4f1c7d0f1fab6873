"""Damage scenarios through the CLI: sink, weak vs C30 caisson under the same bore, bad input.

The weak and the C30 caisson see the same 2 m reservoir bore (same particles, same steps: the
FEM check does not feed back on an intact caisson); only f_t, f_c and E differ. The bore hits the
caisson at t ~ 0.83 s at the coarse default spacing (0.2 m).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

C30 = ["--set", "structure.tensile_strength_pa=2.9e6", "--set",
       "structure.compressive_strength_pa=30.0e6", "--set", "structure.youngs_modulus_pa=32.8e9"]


def _start(out, *extra):
    args = [sys.executable, "-m", "pipelines", "run", "breakwater-fracture", "--out", str(out),
            "--quiet", "--no-pictures", "--threads", "1", "--t-end", "1.0", *extra]
    return subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


@pytest.mark.heavy(cpu_s=63)  # CPU seconds measured warm (tests/conftest.py: scheduled first)
def test_weak_caisson_fractures_c30_does_not(tmp_path):
    """Same bore: the weak caisson fails and is handed over; the C30 one stays below 1."""
    runs = {"weak": _start(tmp_path / "weak"), "c30": _start(tmp_path / "c30", *C30)}
    for name, proc in runs.items():
        out, err = proc.communicate(timeout=400)
        assert proc.returncode == 0, (name, err)
        print(name, out)
    weak = json.loads((tmp_path / "weak" / "damage.json").read_text())
    c30 = json.loads((tmp_path / "c30" / "damage.json").read_text())
    # Same bore: identical peak pressures on the caisson up to the weak one's hand-over (the raw
    # ones: the FEM load averages them over each caisson's own first period, 8.8 vs 1.5 ms).
    t_ho = weak["handover"]["time_s"]
    before = [c for c in c30["fem_checks"] if c["time_s"] <= t_ho + 1e-9]
    assert [c["peak_raw_pressure_pa"] for c in before] == pytest.approx(
        [c["peak_raw_pressure_pa"] for c in weak["fem_checks"]], rel=1e-12)
    assert c30["handover_done"] is False and 0.0 < c30["max_utilisation"] < 1.0
    assert c30["quadruples_removed"] == 0
    assert c30["failed_volume_m3"] == 0.0 and c30["fragments"] == []
    assert weak["handover_done"] is True and weak["max_utilisation"] >= 1.0
    assert 0.0 < weak["failed_volume_fraction"] < 1.0
    # Failure transfer: every failed FEM cell reached the (inset) lattice, quadruples removed
    report = weak["handover"]
    assert report["failed_cells"] >= 1 and report["failed_cells_unmapped"] == 0
    assert weak["quadruples_removed"] == report["quadruples_removed"] >= 1
    assert report["removed_volume_m3"] > 0.0
    # Hand-over: mass of the FEM caisson rho V and zero momentum (it was fixed), to round-off.
    st = weak["structure"]
    mass = 2300.0 * np.prod(np.subtract(st["upper_m"], st["lower_m"]))
    assert weak["handover"]["mass_error"] < 1e-12 and weak["handover"]["momentum_error"] < 1e-12
    frag_mass = sum(f["mass_kg"] for f in weak["fragments"]) + weak["loose_mass_kg"]
    assert frag_mass == pytest.approx(mass, rel=1e-12)
    assert weak["fragment_count"] + weak["loose_particles"] >= 1
    if weak["loose_particles"]:
        assert weak["loose_peak_speed_m_s"] >= 0.0 and len(weak["loose_center_m"]) == 3
    for f in weak["fragments"]:
        assert len(f["final_position_m"]) == 3 and f["peak_speed_m_s"] >= 0.0
        # the displacement is that of the fragment's own particles since the hand-over
        moved = np.linalg.norm(np.subtract(f["final_position_m"], f["start_position_m"]))
        assert f["displacement_m"] == pytest.approx(moved, rel=1e-12, abs=1e-15)
        assert f["volume_m3"] == pytest.approx(f["mass_kg"] / 2300.0, rel=1e-12)
    if weak["fragments"]:
        assert weak["max_fragment_displacement_m"] == max(
            f["displacement_m"] for f in weak["fragments"])
    # The C30 caisson's stress peaks at the impact; utilisation scales with 1/f_t there.
    assert c30["max_utilisation_time_s"] == pytest.approx(t_ho, abs=0.2)


def test_sink_removes_fluid_past_the_plane(cli, tmp_path):
    """A sink inside the reservoir (x = 3 m) removes exactly the particles past it, then runs on."""
    proc = cli("run", "breakwater-fixed", "--out", str(tmp_path), "--max-steps", "5", "--quiet",
               "--set", "tsunami.sink_x_m=3.0")
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "damage.json").read_text())
    info = json.loads((tmp_path / "run.json").read_text())
    # 0.2 m lattice: centres at x = 3.1 .. 3.9 (5 columns) x 8 across x 10 high
    assert data["fluid_removed_by_sink"] == 5 * 8 * 10
    assert info["particles"]["fluid"] == 20 * 8 * 10 - 400
    rows = np.genfromtxt(tmp_path / "probes.csv", delimiter=",", names=True)
    assert rows["fluid_count"][-1] == 1200


BAD = [
    (["--set", "structure.upper_m=[13.0, 1.6, 2.0]"], "expected inside the tank"),
    (["--set", "tsunami.height_m=-2.0"], "expected a value > 0"),
    (["--set", "structure.colour=1"], "unknown key 'colour'"),
    (["--set", "structure.lower_m=[6.5, 0.0, 0.6]"], "expected on the mound top"),
    (["--set", "structure.fracture_energy_j_m2=-1"],
     "key 'structure.fracture_energy_j_m2': expected a value >= 0"),
]


@pytest.mark.parametrize(("extra", "message"), BAD)
def test_bad_damage_input(cli, extra, message):
    """One line, exit code 2, naming the key."""
    proc = cli("run", "breakwater-fixed", "--max-steps", "1", "--quiet", *extra)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert message in lines[0]


def test_fragment_labels_follow_intact_quadruples():
    """Two quadruples sharing a face form one fragment; a broken one leaves its particles loose."""
    from pipelines.fragments import fragment_labels

    tets = np.array([[0, 1, 2, 3], [1, 2, 3, 4], [5, 6, 7, 8], [8, 9, 10, 11]])
    alive = np.array([1, 1, 1, 0])
    label = fragment_labels(tets, alive, 12)
    assert label.tolist() == [0, 0, 0, 0, 0, 5, 5, 5, 5, 9, 10, 11]
