"""seawall-collapse through the CLI: the chain of destruction and its C30 negative control.

The chain (README.md): the bore's load breaks the block seawall in the FEM (utilisation >= 1) ->
the hand-over removes the quadruples of the failed cells -> the QDEM wall goes on failing and
breaks up -> the flow carries the debris -> it strikes the house -> the house's FEM check takes
the impact. Every link has its own assertion, so cutting any one fails the test. The same
scenario with C30/37 strength throughout (f_t, f_c of its joints and of its blocks, i.e. a
monolithic C30/37 wall; same E and density) must stay intact: no hand-over, no fragment, no
impact.

``make test`` runs the default scenario as ``make run`` does (dx = 0.2 m) to t = 1.45 s, past the
first impacts on the house (from 1.32 s), and its C30 control to 0.6 s, past the bore's peak on
the wall (0.43 s): one thread each, in parallel, about 80 s. ``make validate`` (``slow``) runs
both to the scenario's 2 s, where the debris' centre of mass has also drifted by the wall's
height. The links without the flow are in ``tests/integration/test_handover_obstacles.py``.

``test_restart_across_handover_and_impacts`` stops a run after the hand-over and resumes it: the
house clump and the impact recorder (started at the hand-over) come back from the checkpoint.

``test_fragments_of_issue_14`` is issue 14's acceptance 2 on the fragments (at least 3 of at
least 5 % of the wall's mass, one displaced by the wall's height): the blockwork wall
(``[structure.joints]``) breaks along its joints into its blocks.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = "seawall-collapse"
# C30/37 joints and blocks (EN 1992-1-1 Table 3.1: f_ctm, f_ck): no weak plane left
C30 = ["--set", "structure.tensile_strength_pa=2.9e6", "--set",
       "structure.compressive_strength_pa=30.0e6",
       "--set", "structure.joints.unit_tensile_strength_pa=2.9e6", "--set",
       "structure.joints.unit_compressive_strength_pa=30.0e6"]
MIN_FRAGMENTS = 3  # acceptance 2 of issue 14
MIN_MASS_FRACTION = 0.05


def _start(out: Path, *extra: str) -> subprocess.Popen:
    args = [sys.executable, "-m", "pipelines", "run", SCENARIO, "--out", str(out), "--quiet",
            "--threads", "1", *extra]
    return subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _run_pair(tmp: Path, masonry_end: list[str], c30_end: list[str]) -> dict:
    """damage.json of the masonry wall and of the C30 one, run in parallel (one thread each)."""
    procs = {"masonry": _start(tmp / "masonry", *masonry_end),
             "c30": _start(tmp / "c30", *C30, *c30_end)}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=1800)
        assert proc.returncode == 0, (name, err)
        print(name, out)
    return {n: json.loads((tmp / n / "damage.json").read_text()) for n in procs}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Both runs to the scenario's end (2 s)."""
    return _run_pair(tmp_path_factory.mktemp("seawall"), [], [])


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    """The masonry wall past its first impacts on the house, the C30 one past the bore's peak."""
    return _run_pair(tmp_path_factory.mktemp("seawall_short"), ["--set", "time.t_end_s=1.45"],
                     ["--set", "time.t_end_s=0.6"])


def _wall(data: dict) -> tuple[np.ndarray, float, float]:
    """(centre (3,) [m], height [m], mass rho V [kg]) of the scenario's wall."""
    st = data["structure"]
    lo, hi = np.array(st["lower_m"]), np.array(st["upper_m"])
    return 0.5 * (lo + hi), float(hi[2] - lo[2]), 1900.0 * float(np.prod(hi - lo))


def check_chain(data: dict, centre_of_mass_drift: bool) -> None:
    """FEM failure -> quadruples removed -> break-up -> drift -> impact -> house FEM check; the
    drift of the debris' centre of mass by the wall's height only with ``centre_of_mass_drift``
    (the fragments' own drift is ``check_fragments``)."""
    centre, height, mass = _wall(data)
    st = data["structure"]
    # 1. FEM failure at the base, handed over: the failed cells' quadruples removed
    assert data["max_utilisation"] >= 1.0 and data["handover_done"] is True
    report = data["handover"]
    assert report["failed_cells"] >= 1 and report["failed_cells_unmapped"] == 0
    assert data["max_utilisation_at_m"][2] < st["lower_m"][2] + 0.25 * height  # at the base
    assert data["quadruples_removed"] == report["quadruples_removed"] >= 1
    # mass conserved through the hand-over and into the pieces, to round-off
    assert report["mass_error"] < 1e-12 and report["momentum_error"] < 1e-12
    pieces = [(f["mass_kg"], f["final_position_m"]) for f in data["fragments"]]
    if data["loose_particles"]:
        pieces.append((data["loose_mass_kg"], data["loose_center_m"]))
    m = np.array([p[0] for p in pieces])
    assert m.sum() == pytest.approx(mass, rel=1e-12)
    # 2. the wall broke up: no bonded piece holds more than half of it
    assert max((f["mass_kg"] for f in data["fragments"]), default=0.0) < 0.5 * mass
    # 3. drift: the debris' centre of mass moved downstream by at least the wall's height
    com = (m[:, None] * np.array([p[1] for p in pieces])).sum(axis=0) / m.sum()
    if centre_of_mass_drift:
        assert com[0] - centre[0] >= height
    # 4. impacts of the wall's pieces on the house, after the hand-over, checked by its FEM
    hits = [i for i in data["impacts"] if i["struck"] == "house" and i["striker"] == "wall"]
    assert hits, data["impacts"]
    assert all(i["start_s"] >= report["time_s"] for i in hits)
    checked = [i for i in hits if i["check"] is not None]
    assert checked
    peak = max(checked, key=lambda i: i["peak_force_magnitude_n"])
    assert peak["peak_force_magnitude_n"] > 0.0 and peak["impulse_magnitude_n_s"] > 0.0
    assert peak["check"]["max_utilisation"] > 0.0
    assert peak["check"]["fem_file"] == "seawall_house.toml"
    house = next(s for s in data["struck_structures"] if s["body"] == "house")
    assert house["checked_impacts"] >= 1 and house["max_utilisation"] > 0.0


def check_c30(runs: dict) -> None:
    """The C30 wall under the same bore: below failure, no hand-over, no fragment, no impact."""
    data = runs["c30"]
    assert data["handover_done"] is False and 0.0 < data["max_utilisation"] < 1.0
    assert data["quadruples_removed"] == 0 and data["failed_volume_m3"] == 0.0
    assert data["fragments"] == [] and data["fragment_count"] == 0
    assert data["impacts"] == []
    house = next(s for s in data["struck_structures"] if s["body"] == "house")
    assert house["impacts"] == 0 and house["max_utilisation"] is None
    # the same bore up to the masonry wall's hand-over (the FEM does not feed back before it)
    t_ho = runs["masonry"]["handover"]["time_s"]
    before = [c for c in data["fem_checks"] if c["time_s"] <= t_ho + 1e-9]
    assert [c["peak_raw_pressure_pa"] for c in before] == pytest.approx(
        [c["peak_raw_pressure_pa"] for c in runs["masonry"]["fem_checks"]], rel=1e-12)


def check_fragments(data: dict) -> None:
    """At least 3 fragments of at least 5 % of the mass each; one moved by the wall's height."""
    _, height, _ = _wall(data)
    report = data["handover"]  # the joints' and the blocks' quadruples, recorded
    assert report["joint_elements"] > 0 and report["unit_elements"] > 0
    assert report["joint_elements"] + report["unit_elements"] == report["quadruples"]
    big = [f for f in data["fragments"] if f["mass_fraction"] >= MIN_MASS_FRACTION]
    assert len(big) >= MIN_FRAGMENTS, [f["mass_fraction"] for f in data["fragments"]]
    assert max(f["displacement_m"] for f in big) >= height


@pytest.mark.heavy(cpu_s=70)  # CPU seconds of its two runs (tests/conftest.py: scheduled first)
def test_chain_to_the_first_impacts_and_the_c30_control(short_runs):
    """make test: every link of the chain and issue 14's fragments by t = 1.45 s; the C30 wall
    intact past the bore's peak (one test: its two runs are one fixture, one xdist worker)."""
    check_chain(short_runs["masonry"], centre_of_mass_drift=False)
    check_fragments(short_runs["masonry"])
    check_c30(short_runs)


@pytest.mark.slow
def test_chain_of_destruction(runs):
    check_chain(runs["masonry"], centre_of_mass_drift=True)


@pytest.mark.slow
def test_c30_wall_stays_intact(runs):
    check_c30(runs)


@pytest.mark.slow
def test_fragments_of_issue_14(runs):
    check_fragments(runs["masonry"])


@pytest.mark.slow
def test_restart_across_handover_and_impacts(tmp_path):
    """A run resumed after the hand-over (house clump rebuilt, impact recorder started anew from
    the checkpoint) records the same impacts and FEM checks as the run without a stop."""
    common = ["--set", "time.t_end_s=1.4"]  # past the first impacts (from t = 1.314 s)
    whole = _start(tmp_path / "whole", *common)
    first = _start(tmp_path / "resumed", *common, "--max-steps", "1400")  # t = 0.75 s
    for proc in (first, whole):
        _, err = proc.communicate(timeout=1800)
        assert proc.returncode == 0, err
    part = json.loads((tmp_path / "resumed" / "damage.json").read_text())
    assert part["handover_done"] is True and part["impacts"] == []
    rest = _start(tmp_path / "resumed", *common, "--restart",
                  str(tmp_path / "resumed" / "checkpoint.npz"))
    _, err = rest.communicate(timeout=1800)
    assert rest.returncode == 0, err
    a, b = (json.loads((tmp_path / n / "damage.json").read_text()) for n in ("whole", "resumed"))
    for data in (a, b):  # the FEM solve's wall time is not state
        for i in data["impacts"]:
            if i["check"] is not None:
                i["check"].pop("solve_s")
    assert a["impacts"] and a["impacts"] == b["impacts"]  # bitwise (one thread)
    assert a["struck_structures"] == b["struck_structures"]
    assert a["loose_center_m"] == b["loose_center_m"]
