"""The FEM check loads the caisson with the moving average of its wetted pressures, not one step.

A stand-in system holds the breakwater-fracture caisson's solid particles (no fluid, no stepping)
with a prescribed pressure on the seaward face; ``DamageMonitor.after_step`` samples it every step
and runs the FEM check every 13 steps (about the default window, the caisson's first natural
period 8.8 ms, at the case's step of 0.67 ms). Fracture is off, so a failed check only reports.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from pipelines.coupled_case import build_coupled_case
from pipelines.caisson_fem import caisson_first_period_s
from pipelines.damage import DamageMonitor
from pipelines.scenario import load_scenario
from sph_core.backends import cpu as sph_cpu

DT = 0.67e-3  # the case's SPH step at dx = 0.2 m [s]
EVERY = 13  # steps between FEM checks
P0 = 1.0e4  # seaward pressure [Pa]: utilisation 0.17 (1.7 P0: 0.45; 5 P0: 2.1)


def _setup(*overrides):
    scn = load_scenario("breakwater-fracture", ["structure.fracture=false",
                                                f"fem.check_interval_steps={EVERY}", *overrides])
    case = build_coupled_case(scn)
    solids = case.solids
    system = SimpleNamespace(solids=solids, bodies=case.bodies, time=0.0, step_count=0,
                             fluid=SimpleNamespace(position=np.zeros((3, 0))), kernels=sph_cpu,
                             backend="cpu")
    system.host = lambda family, name: getattr(getattr(system, family), name)

    def body_particle_values(k, name):  # CoupledSystem's: body k's particles in id order
        first, count = case.bodies[k].first_id, case.bodies[k].count
        ids = system.solids.ids
        rows = np.flatnonzero((ids >= first) & (ids < first + count))
        return getattr(system.solids, name)[..., rows[np.argsort(ids[rows])]]

    system.body_particle_values = body_particle_values
    k = next(i for i, b in enumerate(case.bodies) if b.name == "caisson")
    b = case.bodies[k]
    mine = (solids.ids >= b.first_id) & (solids.ids < b.first_id + b.count)
    seaward = mine & (solids.position[0] < scn.structure.lower_m[0] + scn.sph.particle_spacing_m)
    return DamageMonitor(scn, system), system, seaward


def _steps(monitor, system, seaward, pressures):
    """One step per pressure value on the seaward face; the monitor samples and checks."""
    maps = {}
    for p in pressures:
        system.step_count += 1
        system.time = system.step_count * DT
        system.solids.pressure[:] = 0.0
        system.solids.pressure[seaward] = p
        monitor.after_step(system)
        if system.step_count % EVERY == 0:
            maps[system.step_count] = monitor.fem.last["raw"]["failed"].copy()
    return maps


def test_default_window_is_the_first_natural_period():
    monitor, _, _ = _setup()
    assert monitor.fem.load_window_s == pytest.approx(8.77e-3, rel=1e-3)
    assert monitor.fem.load_window_s == pytest.approx(
        caisson_first_period_s(0.8, 2.0, 1.0e9, 0.2, 2300.0), rel=1e-12)
    assert 12 < monitor.fem.load_window_s / DT < 14


def test_one_step_spike_leaves_the_failure_map_held_load_changes_it():
    """10 P0 in the check's own step: same map as under P0; 10 P0 held for the window: failure."""
    monitor, system, seaward = _setup()
    maps = _steps(monitor, system, seaward, [P0] * (2 * EVERY - 1) + [10 * P0])
    assert not maps[EVERY].any()
    np.testing.assert_array_equal(maps[2 * EVERY], maps[EVERY])
    last = monitor.fem.checks[-1]
    assert last["peak_raw_pressure_pa"] == 10 * P0
    window = monitor.fem.load_window_s
    assert last["peak_pressure_pa"] == pytest.approx(P0 * (1 + 9 * DT / window))
    maps = _steps(monitor, system, seaward, [10 * P0] * EVERY)  # held for 13 steps >= the window
    assert monitor.fem.checks[-1]["peak_pressure_pa"] == pytest.approx(10 * P0)
    assert maps[3 * EVERY].sum() > 0
    # without the window (shorter than a step) the same single spike fails the caisson
    raw, system, seaward = _setup("fem.load_window_s=1e-9")
    maps = _steps(raw, system, seaward, [P0] * (EVERY - 1) + [10 * P0])
    assert maps[EVERY].sum() > 0


def test_load_history_survives_get_state():
    """A monitor restored from ``get_state`` continues the load average bitwise."""
    monitor, system, seaward = _setup()
    _steps(monitor, system, seaward, [P0 * (1 + 0.1 * k) for k in range(EVERY - 3)])
    arrays, meta = monitor.get_state()
    # the wetted particles: seaward, landward and top faces; the samples within the window
    assert arrays["load_ids"].size > seaward.sum()
    assert arrays["load_value"].shape == (arrays["load_time"].size, arrays["load_ids"].size)
    fresh, _, _ = _setup()
    fresh.set_state({k: a.copy() for k, a in arrays.items()}, meta, system)
    state = system.step_count, system.time
    _steps(monitor, system, seaward, [3 * P0] * 3)
    system.step_count, system.time = state
    _steps(fresh, system, seaward, [3 * P0] * 3)
    assert fresh.fem.checks[-1]["peak_pressure_pa"] == monitor.fem.checks[-1]["peak_pressure_pa"]
    np.testing.assert_array_equal(fresh.fem.last["raw"]["index"],
                                  monitor.fem.last["raw"]["index"])
