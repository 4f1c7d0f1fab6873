"""Same bore: a light free caisson (sliding SF < 1) slides, a heavy one (SF > 1.2) stays.

Issue 6, scenario 2 and acceptance 3. Both runs are the built-in ``breakwater-overturn`` (2 m
reservoir bore, free rigid caisson on the mound crest, Coulomb mu = 0.6); only the caisson density
differs. The sliding safety factor of each run is formed from that run's own probes.csv (README).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
G = 9.81                      # m/s^2 (sph.gravity_m_s2 of the scenario)
LIGHT, HEAVY = 500.0, 4000.0  # caisson densities [kg/m^3]
T_END = "1.2"                 # the bore reaches the caisson at t ~ 0.83 s, peak load at ~1.03 s


def _start(out: Path, density: float) -> subprocess.Popen:
    args = [sys.executable, "-m", "pipelines", "run", "breakwater-overturn", "--out", str(out),
            "--quiet", "--no-pictures", "--threads", "1", "--t-end", T_END,
            "--set", f"body.caisson.density_kg_m3={density}",
            "--set", "time.probe_interval_s=0.005", "--set", "time.output_interval_s=1.0"]
    return subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _sliding(out: Path, density: float) -> dict:
    """SF = mu (W - U) / P at the peak horizontal fluid force P of the run (README)."""
    rows = np.genfromtxt(out / "probes.csv", delimiter=",", names=True)
    scn = json.loads((out / "run.json").read_text())["scenario"]
    body = next(b for b in scn["body"] if b["name"] == "caisson")
    mu = scn["coupling"]["friction"]
    volume = float(np.prod(np.subtract(body["upper_m"], body["lower_m"])))
    weight = density * G * volume                       # W [N]
    i = int(np.argmax(np.abs(rows["caisson_fx"])))
    peak = abs(float(rows["caisson_fx"][i]))            # P [N]
    uplift = float(rows["caisson_fz"][i])               # U [N], + up (overflow load: < 0)
    x = rows["caisson_x"] - rows["caisson_x"][0]
    return {"W": weight, "P": peak, "U": uplift, "t_P": float(rows["time_s"][i]),
            "SF": mu * (weight - uplift) / peak, "disp": float(np.abs(x).max()),
            "tilt": float(np.abs(rows["caisson_tilt_deg"]).max()),
            "damage": json.loads((out / "damage.json").read_text())}


@pytest.mark.heavy(cpu_s=86)  # CPU seconds measured warm (tests/conftest.py: scheduled first)
def test_light_caisson_slides_heavy_one_stays(tmp_path):
    """Light: SF < 1 and it slides > 3 cm; heavy: SF > 1.2 and it moves < 1 cm (same bore)."""
    runs = {"light": _start(tmp_path / "light", LIGHT), "heavy": _start(tmp_path / "heavy", HEAVY)}
    for name, proc in runs.items():
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, (name, err)
    light = _sliding(tmp_path / "light", LIGHT)
    heavy = _sliding(tmp_path / "heavy", HEAVY)
    for name, r in (("light", light), ("heavy", heavy)):
        print(f"{name}: W {r['W']:.0f} N, P {r['P']:.0f} N at t = {r['t_P']:.3f} s, "
              f"U {r['U']:.0f} N, SF {r['SF']:.3f}, displacement {r['disp']:.4f} m, "
              f"tilt {r['tilt']:.4f} deg")
        # damage.json carries the same peak displacement (every step, so >= the sampled one)
        assert r["damage"]["displacement_m"] >= r["disp"] - 1e-9
    # Same bore: the load up to the light caisson's first slip is the same in both runs.
    assert light["P"] > 0.5 * heavy["P"]
    assert light["SF"] < 1.0 and light["disp"] > 0.03    # slides by a few cm
    assert heavy["SF"] > 1.2 and heavy["disp"] < 0.01     # stays (< 1 cm)


def test_body_density_override_by_name():
    """``--set body.caisson.density_kg_m3=...`` picks the [[body]] table named caisson."""
    from pipelines.errors import ScenarioError
    from pipelines.scenario import load_scenario

    scn = load_scenario("breakwater-overturn", ["body.caisson.density_kg_m3=500.0"])
    assert scn.body[0].density_kg_m3 == 500.0 and scn.body[0].motion == "free"
    assert scn.coupling.seat_planes_m == (0.4,) and scn.coupling.friction == 0.6
    with pytest.raises(ScenarioError, match="no 'body' table named 'house'"):
        load_scenario("breakwater-overturn", ["body.house.density_kg_m3=500.0"])
