"""Damage monitor of the tsunami cases: it observes the run after every step and reports.

The runner calls ``DamageMonitor.after_step(system)`` after every step (it may return a new
system: the hand-over replaces the structure's solid particles by QDEM particles) and
``finish(out_dir, system)`` at the end, which does a last FEM check and writes ``damage.json``.
The monitor holds the parts of a damage case and builds nothing itself:

- outflow sink (``pipelines.sink``): fluid past ``tsunami.sink_x_m`` is deleted;
- FEM checks of the ``[structure]`` under the averaged SPH load (``pipelines.caisson_fem``);
- hand-over: at the first check with at least ``fem.min_failed_cells`` failed cells (and
  ``structure.fracture``) the coupled system with the structure as a QDEM body comes from
  ``pipelines.handover_build``; its pieces are tracked by ``pipelines.fragments``;
- a free (DEM) body named ``caisson`` (breakwater-overturn): ``damage.json`` has its peak
  horizontal displacement ``displacement_m`` [m] and peak |tilt| ``tilt_deg`` [deg];
- drifting houses (``pipelines.drift``) and struck structures (``pipelines.impacts``).

With ``[tsunami] kind = "solitary"`` the wave comes from the body ``paddle`` (a Goring 1978
piston, ``pipelines.damage_config``); ``damage.json`` records its stroke, duration and the
celerity sqrt(g (h + H)). Probe columns and the CLI summary: ``pipelines.damage_report``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from pipelines.caisson_fem import CaissonFemMonitor, no_checks_state
from pipelines.damage_report import tsunami_report
from pipelines.drift import DriftTracker
from pipelines.errors import ScenarioError
from pipelines.fragments import FragmentTracker
from pipelines.handover_build import HandoverBuild, build_handover_system
from pipelines.impacts import ImpactMonitor
from pipelines.output import atomic_write_json
from pipelines.sink import OutflowSink


def needs_monitor(scn) -> bool:
    """True for scenarios with a ``[tsunami]``, ``[structure]`` or ``[impact]`` table."""
    return (scn.tsunami is not None or scn.structure is not None
            or getattr(scn, "impact", None) is not None)


class DamageMonitor:
    """Sink, FEM checks, hand-over and fragments of one run (see the module docstring).

    Attributes:
        sink: the ``OutflowSink`` (None without ``[tsunami]``).
        fem: the ``CaissonFemMonitor`` of the ``[structure]`` (None without one).
        handover: the hand-over's report (None before it).
        fragments: the ``FragmentTracker`` of the QDEM body (None before the hand-over).
        failed_cells: (k,) gmsh ids of the cells failed at the hand-over (None before it).
    """

    def __init__(self, scn, system) -> None:
        """Set up from the scenario and the run's (coupled) system."""
        self.scn = scn
        ts = scn.tsunami
        self.sink = None
        if ts is not None:
            self.sink = OutflowSink(ts.sink_x_m or scn.tank.upper_m[0] - 1.0)
        self.fem = CaissonFemMonitor(scn, system) if scn.structure is not None else None
        self.handover: dict[str, Any] | None = None
        self.fragments: FragmentTracker | None = None
        self.failed_cells: np.ndarray | None = None
        # a free caisson (breakwater-overturn): its displacement and tilt for damage.json
        bodies = getattr(system, "bodies", [])
        self.k_free = next((k for k, b in enumerate(bodies)
                            if b.name == "caisson" and b.motion == "dem"), None)
        self.motion = None
        # free hollow boxes (house-drift): lift-off, drift and impacts (pipelines.drift)
        self.drift = DriftTracker.for_system(scn, system)
        # struck structures: impacts and their FEM checks (pipelines.impacts)
        self.impact = ImpactMonitor.for_scenario(scn, system)
        if self.impact is not None:
            self.impact.parts = self._striker_parts
        if self.k_free is not None:
            self.x0 = system.body_centers()[self.k_free].copy()
            self.motion = {"displacement_m": 0.0, "tilt_deg": 0.0}

    # ---- every step ----------------------------------------------------------------------------
    def after_step(self, system):
        """Sink, then (every N steps) the FEM check and a possible hand-over; returns the system."""
        if self.sink is not None:
            self.sink.after_step(system)
        if self.motion is not None:
            self._track(system)
        if self.drift is not None:
            self.drift.after_step(system)
        if self.impact is not None:
            self.impact.after_step(system)
        if self.fem is not None:
            fcfg = self.scn.fem
            if self.handover is None:  # sample the load every step, check every N steps
                if system.step_count % fcfg.check_interval_steps == 0:
                    system = self._check(system)
                else:
                    self.fem.sample_load(system)
            if self.handover is not None and system.step_count % fcfg.fragment_interval_steps == 0:
                self.fragments.sample(system)
        return system

    def _track(self, system) -> dict[str, Any]:
        """Peak horizontal displacement [m] and peak |tilt| [deg] of the free caisson so far."""
        from pipelines.coupled_case import tilt_deg

        k = self.k_free
        dim = self.scn.dimension
        d = system.body_centers()[k] - self.x0
        tilt = tilt_deg(system.body_rotations()[k], dim)
        horiz = float(np.linalg.norm(d[:dim - 1]))
        m = self.motion
        m["displacement_m"] = max(m["displacement_m"], horiz)
        m["tilt_deg"] = max(m["tilt_deg"], abs(tilt))
        m["final_displacement_m"] = d.tolist()
        m["final_tilt_deg"] = tilt
        return m

    def _check(self, system):
        """One FEM check; the hand-over when it fails enough cells of a fracturing structure."""
        res, sol = self.fem.check(system)
        if (self.scn.structure.fracture and self.handover is None
                and res["failed_cells"] >= self.scn.fem.min_failed_cells):
            system = self._hand_over(system, sol, res)
        return system

    # ---- hand-over -----------------------------------------------------------------------------
    def _hand_over(self, system, sol, res):
        from coupling import handover as ho

        t0 = time.perf_counter()
        built = build_handover_system(self.scn, system, self.fem.model, ho.structure_cells(sol),
                                      ho.failed_cells(res["raw"]))
        self.adopt_handover(built)
        self.handover = {"time_s": system.time, "step": system.step_count,
                         "wall_s": time.perf_counter() - t0,
                         # the fluid's phase timers when the hand-over began, so that the time
                         # split after it can be told apart (bench/pipeline.py)
                         "phase_seconds_before": dict(system.sph.timer.seconds), **built.report}
        return built.system

    def adopt_handover(self, built: HandoverBuild) -> None:
        """Track the pieces of the QDEM body that ``build_handover_system`` built."""
        self.fragments = FragmentTracker(built.system.dem, built.dem_body, built.start_position)
        self.failed_cells = built.failed_cells

    def solid_fragment_labels(self, system, solid_ids: np.ndarray) -> np.ndarray | None:
        """Fragment label of each solid particle for the snapshots (None before a hand-over).

        Args:
            system: the coupled system after the hand-over.
            solid_ids: (ns,) ids of the solid particles in snapshot order.

        Returns:
            (ns,) int64: -1 not part of the broken structure, 0 a loose particle (no intact
            quadruple), k >= 1 the k-th heaviest fragment now (the ranking of ``damage.json``).
        """
        if self.handover is None:
            return None
        return self.fragments.solid_labels(system, system.bodies[self.fem.k_structure],
                                           solid_ids)

    def _striker_parts(self, dem):
        """Impact parts of the broken structure (``FragmentTracker.striker_parts``); before a
        hand-over, or of another DEM, every sphere is off the structure (-1)."""
        if self.fragments is None:
            return np.full(dem.n_spheres, -1, np.int64), {}
        return self.fragments.striker_parts(dem)

    # ---- checkpoints ---------------------------------------------------------------------------
    def get_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """(arrays, JSON-able meta) of everything later steps and ``finish`` depend on.

        Meta: sink count, FEM check history, the last check's probe values, peak failed volume,
        hand-over report, free-caisson peaks. Arrays: ``x0`` (3,) start of the free caisson [m];
        the FEM load average (``CaissonFemMonitor.get_arrays``);
        after a hand-over ``failed_cells`` (gmsh ids that rebuild the same QDEM body) and
        ``peak_speed`` (n,) fragment peak speed per particle [m/s]. The QDEM body's particles,
        quadruples and broken flags are the DEM state (``CoupledSystem.get_state``).
        """
        checks = self.fem.meta() if self.fem is not None else no_checks_state()
        meta = {"removed": self.sink.removed if self.sink is not None else 0,
                "checks": checks["checks"], "handover": self.handover,
                "failed_volume_m3": checks["failed_volume_m3"],
                "failed_volume_fraction": checks["failed_volume_fraction"],
                "motion": self.motion, "last": checks["last"],
                "dem_body": self.fragments.dem_body if self.fragments is not None else -1}
        if self.impact is not None:
            meta["impact"] = self.impact.get_state()
        arrays = {}
        if self.motion is not None:
            arrays["x0"] = np.array(self.x0, copy=True)
        if self.fem is not None:
            arrays.update(self.fem.get_arrays())
        if self.handover is not None:
            arrays["failed_cells"] = self.failed_cells.copy()
            arrays["peak_speed"] = self.fragments.peak_speed.copy()
        if self.drift is not None:  # house tracks (pipelines.drift)
            arrays.update({f"drift.{k}": a for k, a in self.drift.get_state().items()})
        return arrays, meta

    def set_state(self, arrays: dict[str, np.ndarray], meta: dict[str, Any], system):
        """Restore ``get_state`` into a fresh monitor; returns the system to continue with.

        After a hand-over the post-hand-over coupled system is rebuilt from the FEM mesh and the
        failed cells (its particle, coupling and DEM state are loaded by the caller next).
        """
        if self.sink is not None:
            self.sink.removed = meta["removed"]
        self.handover = meta["handover"]
        self.motion = meta["motion"]
        if "x0" in arrays:
            self.x0 = np.array(arrays["x0"], copy=True)
        if self.fem is not None:
            self.fem.set_meta(meta)
            self.fem.set_arrays(arrays)
        if self.drift is not None:
            self.drift.set_state({k[6:]: a for k, a in arrays.items() if k.startswith("drift.")})
        if self.impact is not None and "impact" in meta:
            self.impact.set_state(meta["impact"])
        if self.handover is not None:
            from coupling import handover as ho

            built = build_handover_system(self.scn, system, self.fem.model,
                                          ho.mesh_structure_cells(self.fem.model.smesh),
                                          arrays["failed_cells"])
            self.adopt_handover(built)
            system = built.system
            if int(meta["dem_body"]) != self.fragments.dem_body:
                raise ScenarioError("--restart: the hand-over rebuilt another QDEM body")
            self.fragments.peak_speed = np.array(arrays["peak_speed"], copy=True)
        return system

    # ---- the end -------------------------------------------------------------------------------
    def finish(self, out_dir: Path, system, status: str) -> dict[str, Any]:
        """Last FEM check (if intact), then ``damage.json``; returns its content."""
        if self.fem is not None and self.handover is None and (
                not self.fem.checks or self.fem.checks[-1]["step"] != system.step_count):
            system = self._check(system)
        data: dict[str, Any] = {"scenario": self.scn.name, "status": status,
                                "time_s": system.time,
                                "fluid_removed_by_sink": self.sink.removed if self.sink else 0}
        if self.scn.tsunami is not None:
            data["tsunami"] = tsunami_report(self.scn, self.sink.sink_x)
        if self.motion is not None:  # free caisson: peak displacement and |tilt| over the run
            data.update(self._track(system))
        if self.drift is not None:  # houses: lift-off, drift paths, impacts vs ASCE 7 / FEMA
            data.update(self.drift.summary(system))
        if self.impact is not None:  # struck structures: impacts and their FEM checks
            data.update(self.impact.summary())
        if self.fem is not None:
            data.update(self.fem.report())
            data.update({
                "handover_done": self.handover is not None,
                # quadruples that took the FEM failure at the hand-over (0 before it)
                "quadruples_removed": int((self.handover or {}).get("quadruples_removed", 0)),
                "handover": self.handover,
                "fem_checks": self.fem.checks,
                "fragment_count": 0,
                "fragments": [],
            })
            if self.handover is not None:
                data.update(self.fragments.report(system, self.scn.structure.density_kg_m3))
        atomic_write_json(Path(out_dir) / "damage.json", data)
        return data
