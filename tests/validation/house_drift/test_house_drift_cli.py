"""house-drift through the CLI at its coarse default: every output, damage.json house entries.

Two runs: 0.02 s (before the bore arrives: outputs, house entries at rest) and 0.95 s, past the
first house-house impact (house_a into house_b at ~0.87 s, over by 0.92 s): the impact's record,
its peak against the run's own u sqrt(k m) (README.md) and the FEM check of house_b.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipelines.debris import debris_impact_force, flotation_depth

HOUSES = ("house_a", "house_b", "house_c")
ROOT = Path(__file__).resolve().parents[3]
IMPACT_T_END = 0.95  # [s] past the end of the first house-house impact (0.92 s)
IMPACT_TOL = 0.15  # peak vs the run's own spring-dashpot estimate (README.md)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """(run directory, CLI stdout) of a 0.02 s run."""
    out = tmp_path_factory.mktemp("house_drift")
    proc = subprocess.run(
        [sys.executable, "-m", "pipelines", "run", "house-drift", "--out", str(out), "--t-end",
         "0.02", "--threads", "1"], cwd=ROOT, capture_output=True, text=True, timeout=600,
        check=False)
    assert proc.returncode == 0, proc.stderr
    return out, proc.stdout


def test_writes_every_output(run):
    """run.json, probes.csv (contact columns), particles, plots, damage.json."""
    out, stdout = run
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "completed" and info["sim_time_s"] == pytest.approx(0.02)
    for name in ("probes.csv", "particles.h5", "particles.xdmf", "damage.json",
                 "plots/drift_paths.png", "plots/contact_forces.png", "plots/particles.png",
                 "plots/height.png"):
        assert (out / name).is_file(), name
    with (out / "probes.csv").open() as f:
        header = next(csv.reader(f))
    for h in HOUSES:  # drift path, fluid force and DEM contact columns, kept apart
        for col in ("x", "y", "z", "fx", "tilt_deg", "contact_n", "wall_contact_n"):
            assert f"{h}_{col}" in header
    assert "building_contact_n" in header and "building_wall_contact_n" not in header
    assert "house_a" in stdout  # the CLI prints the house summary


def test_damage_json_houses(run):
    """Mass, flotation depth, paths and impacts of each house before the bore arrives."""
    out, _ = run
    data = json.loads((out / "damage.json").read_text())
    assert data["scenario"] == "house-drift"
    est = data["impact_estimate"]
    assert est["stiffness_n_m"] == 1.0e7 and "sqrt(k m)" in est["formula"]
    assert [h["name"] for h in data["houses"]] == list(HOUSES)
    for h in data["houses"]:
        assert h["mass_kg"] == pytest.approx(6000.0, rel=1e-12)
        assert h["plan_area_m2"] == pytest.approx(16.0)
        assert h["flotation_depth_m"] == pytest.approx(flotation_depth(6000.0, 1000.0, 16.0))
        assert h["lift_off_water_depth_m"] == pytest.approx(1.0 + 0.375)
        assert len(h["start_m"]) == 3 and len(h["final_m"]) == 3
        # 0.02 s: the bore has not reached the houses, which rest on their seat
        assert h["lifted"] is False and h["lift_off_time_s"] is None
        assert h["max_horizontal_displacement_m"] < 1e-3
        assert h["peak_contact_force_n"] == 0.0 and h["impact_ratio"] is None
        assert h["peak_wall_contact_force_n"] > 0.0  # the seat carries the house
    assert data["obstacles"] == [{"name": "building", "peak_contact_force_n": 0.0,
                                  "peak_contact_time_s": None}]
    # the study's impact column is the debris contact force (none yet), not the fluid force
    assert data["peak_impact_force_n"] == 0.0


def _impact_run(tmp_path):
    """damage.json and stdout of a run past the first house-house impact."""
    out = tmp_path / "house_drift_impact"
    proc = subprocess.run(
        [sys.executable, "-m", "pipelines", "run", "house-drift", "--out", str(out), "--t-end",
         str(IMPACT_T_END), "--threads", "1", "--no-pictures"], cwd=ROOT, capture_output=True, text=True,
        timeout=900, check=False)
    assert proc.returncode == 0, proc.stderr
    print(proc.stdout)
    return json.loads((out / "damage.json").read_text()), proc.stdout


@pytest.mark.heavy(cpu_s=60)  # CPU seconds measured warm (tests/conftest.py: scheduled first)
def test_house_house_impact_and_struck_house_check(tmp_path):
    """One run (a fixture shared by two tests would run on both xdist workers): the impact's
    record against the run's own estimate, then house_b's FEM check of it."""
    impact_run = _impact_run(tmp_path)
    _first_house_house_impact(impact_run)
    _struck_house_fem_check(impact_run)


def _first_house_house_impact(impact_run):
    """house_a strikes house_b: time, peak, impulse, duration; peak vs the run's own estimate."""
    data, stdout = impact_run
    first = min(data["impacts"], key=lambda i: i["time_s"])
    print({k: first[k] for k in ("time_s", "peak_force_magnitude_n", "impulse_magnitude_n_s",
                                 "duration_s", "pulse_duration_s", "pairs_at_peak",
                                 "approach_speed_m_s", "effective_mass_kg", "u_sqrt_km_n",
                                 "spring_dashpot_peak_n", "ratio_to_spring_dashpot",
                                 "ratio_to_u_sqrt_km")})
    assert (first["striker"], first["struck"]) == ("house_a", "house_b")
    assert 0.5 < first["time_s"] < first["end_s"] < IMPACT_T_END
    assert first["peak_force_magnitude_n"] == pytest.approx(
        float(np.linalg.norm(first["peak_force_n"])), rel=1e-12)
    assert first["impulse_magnitude_n_s"] > 0 and first["duration_s"] > 0
    # two free 6 t houses: the reduced mass; k = n k_n of the pairs in contact at the peak
    assert first["effective_mass_kg"] == pytest.approx(3000.0, rel=1e-9)
    assert first["stiffness_n_m"] == first["pairs_at_peak"] * 1.0e7
    assert first["u_sqrt_km_n"] == pytest.approx(
        debris_impact_force(first["approach_speed_m_s"], first["stiffness_n_m"], 3000.0))
    assert abs(first["ratio_to_spring_dashpot"] - 1.0) < IMPACT_TOL
    # the sampled peak (fluid steps) against the DEM's sub-step peak on house_b
    house_b = next(h for h in data["houses"] if h["name"] == "house_b")
    assert 0.9 * house_b["peak_contact_force_n"] <= first["peak_force_magnitude_n"]
    assert first["peak_force_magnitude_n"] <= house_b["peak_contact_force_n"] * (1 + 1e-12)
    assert "house_b" in stdout and "utilisation" in stdout


def _struck_house_fem_check(impact_run):
    """house_b's FEM check of the impact: utilisation, failed volume, period, amplification."""
    data, _ = impact_run
    first = min(data["impacts"], key=lambda i: i["time_s"])
    c = first["check"]
    print({k: c[k] for k in ("max_utilisation", "max_utilisation_dynamic", "failed_volume_m3",
                             "first_period_s", "duration_over_period", "pulse_over_period",
                             "dynamic_amplification", "patch_radius_m")})
    assert c["fem_file"] == "drift_house.toml"
    assert 0.0 < c["max_utilisation"] and c["failed_volume_m3"] >= 0.0
    assert c["failed_volume_m3"] == 0.0 or c["failed_cells"] > 0
    assert 0.0 < c["first_period_s"] < first["duration_s"]
    assert c["dynamic_amplification"] > 0 and c["max_utilisation_dynamic"] > 0
    np.testing.assert_allclose(c["resultant_n"], first["peak_force_body_n"],
                               atol=1e-9 * first["peak_force_magnitude_n"])
    struck = {s["body"]: s for s in data["struck_structures"]}
    assert set(struck) == {"house_b", "house_c", "building"}
    b = struck["house_b"]
    checked = [i["check"]["max_utilisation"] for i in data["impacts"]
               if i["struck"] == "house_b" and i["check"]]
    assert b["max_utilisation"] == max(checked) and b["checked_impacts"] == len(checked)
    assert struck["building"]["impacts"] == 0 and struck["building"]["max_utilisation"] is None
