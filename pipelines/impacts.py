"""Scenario table ``[impact]``: secondary failure of struck structures (FEM check per impact).

A scenario names the bodies whose impacts are checked and each one's FEM mesh definition::

    [impact]
    min_peak_force_n = 1.0e4          # smaller impacts are listed, not checked
    [[impact.structure]]
    body = "building"                 # a [[body]] in the DEM (free, or fixed among free ones)
    fem = "drift_building"            # fem-check file: built-in (pipelines/structures) or path

The fem-check file (``pipelines.fem_check``) gives geometry, material, support and solver; its
mesh frame sits at the body's lower corner (``structure.base_z_m`` below it) and its size must
be the body's box. During the run ``ImpactMonitor`` samples the DEM contacts after every step
(``coupling.impact.ImpactRecorder``); each impact that ends with a peak of at least
``min_peak_force_n`` gets a quasi-static FEM check of its struck structure under the peak
force (``coupling.impact.StructureCheck``), at most ``max_checks`` per structure (after that only
impacts above the largest checked one). ``damage.json`` gets:

- ``impacts``: every impact (time, striker, with ``striker_part`` the fragment of a broken
  ``[structure]`` that struck (its rank by mass, mass and particles when the contact began, or
  a loose particle), struck, peak force vector and magnitude, impulse,
  duration, contact point, patch radius, sphere pairs, approach speed u, masses) with, for the
  linear contact law, the estimates from the run's own speed and stiffness: k = n k_n (the
  sphere pairs in contact at the peak), m the effective mass (m1 m2 / (m1 + m2); the striker's
  mass on a fixed body): ``u_sqrt_km_n`` = u sqrt(k m) (ASCE 7-16 Eq. 6.11-1) and
  ``spring_dashpot_peak_n`` (the same impact on the DEM's n spring-dashpots,
  ``pipelines.debris.dem_contact_peak_force``) and the ratios; and its FEM check under
  ``check`` (utilisation, failed volume, first period, duration / period, amplification);
- ``struck_structures``: per structure the largest utilisation and failed volume over its
  checked impacts.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipelines.config import meta
from pipelines.damage_config import structure_body_name
from pipelines.debris import debris_impact_force, dem_contact_peak_force
from pipelines.errors import ScenarioError


@dataclass(frozen=True)
class ImpactStructureConfig:
    """A struck structure: a DEM body and its FEM mesh definition."""

    body: str = field(default="", metadata=meta("struck [[body]] name"))
    fem: str = field(default="", metadata=meta(
        "FEM mesh definition: a fem-check file, built-in name (pipelines/structures) or path"))


@dataclass(frozen=True)
class ImpactConfig:
    """``[impact]``: which struck bodies get an FEM check per impact."""

    structure: list[ImpactStructureConfig] = ()  # type: ignore[assignment]
    min_peak_force_n: float = field(default=1.0e4, metadata=meta(
        "impacts below this peak are listed, not checked [N]", ge=0))
    max_checks: int = field(default=5, metadata=meta(
        "FEM checks per structure (then only impacts above the largest checked)", ge=0))
    self_weight: bool = field(default=True, metadata=meta(
        "add the structure's self-weight to the impact in the check"))


def _fem_source(scn, i: int, source: str) -> Path:
    """The fem-check file of ``impact.structure[i]``; ScenarioError naming the key if absent."""
    from pipelines.fem_check import builtin_names, resolve_source

    st = scn.impact.structure[i]
    key = f"{source}: key 'impact.structure[{i}].fem'"
    if not st.fem:
        raise ScenarioError(f"{key}: struck body '{st.body}' has no FEM mesh definition; expected "
                            f"a fem-check structure file (built-in: {', '.join(builtin_names())})")
    try:
        path = resolve_source(st.fem)
        if not path.is_absolute() and not path.exists():
            near = Path(source).parent / st.fem
            path = near if near.exists() else path
        if not path.is_file():
            raise ScenarioError(f"{st.fem}: file not found")
    except ScenarioError as exc:
        raise ScenarioError(f"{key}: {exc}") from None
    return path


def validate_impact(scn, source: str) -> None:
    """Checks of ``[impact]`` that need the bodies: names, DEM membership, FEM file and size."""
    cfg = scn.impact
    if cfg is None:
        return
    from pipelines.fem_check import load_check

    if cfg.structure and scn.dimension != 3:
        raise ScenarioError(f"{source}: key 'impact.structure': the FEM impact check needs a 3-D "
                            f"scenario (dimension = {scn.dimension})")
    bodies = {b.name: b for b in scn.body}
    free = any(b.motion == "free" for b in scn.body)
    # a [structure] that fractures builds a DEM at its hand-over, with the fixed bodies in it
    fracturing = getattr(scn, "structure", None)
    later = fracturing is not None and fracturing.fracture
    structure = structure_body_name(fracturing.kind) if fracturing is not None else None
    seen = set()
    for i, st in enumerate(cfg.structure):
        key = f"{source}: key 'impact.structure[{i}].body'"
        b = bodies.get(st.body)
        if b is None:
            raise ScenarioError(f"{key}: expected the name of a [[body]] "
                                f"({', '.join(bodies) or 'none'}), got {st.body!r}")
        if st.body in seen:
            raise ScenarioError(f"{key}: '{st.body}' is listed twice")
        seen.add(st.body)
        if st.body == structure:
            raise ScenarioError(f"{key}: '{st.body}' is the [structure] (checked by [fem]); "
                                "expected another body")
        if not (b.motion == "free" or (b.motion == "fixed" and (free or later))):
            raise ScenarioError(f"{key}: '{st.body}' is not in the DEM (expected a free body, or "
                                "a fixed one in a scenario with free bodies or a [structure] "
                                "with fracture = true)")
        if b.shape not in ("box", "hollow-box"):
            raise ScenarioError(f"{key}: '{st.body}' is a {b.shape}; expected a box or hollow-box")
        path = _fem_source(scn, i, source)
        fem = load_check(path, None, [])
        s = fem.structure
        size = np.subtract(b.upper_m, b.lower_m)
        want = np.array([s.length_x_m, s.width_y_m, s.height_z_m])
        if size.size != 3 or np.any(np.abs(size - want) > 0.5 * scn.sph.particle_spacing_m):
            raise ScenarioError(
                f"{source}: key 'impact.structure[{i}].fem': the FEM structure {path.name} is "
                f"{' x '.join(f'{v:g}' for v in want)} m; expected the size of body '{st.body}' "
                f"({' x '.join(f'{v:g}' for v in size)} m)")


def estimates(impact: dict[str, Any], cfg) -> dict[str, Any]:
    """u sqrt(k m) and the DEM spring-dashpot peak of an impact, k = n k_n (linear law only).

    ``u_sqrt_km_n``: ASCE 7-16 Eq. 6.11-1 with the run's own k = n k_n (n sphere pairs in
    contact at the peak), m = the effective mass and u = the approach speed;
    ``spring_dashpot_peak_n``: the same impact on the DEM's n pairs with their dashpots
    (``pipelines.debris.dem_contact_peak_force``: damping ratio zeta sqrt(n)).
    """
    linear = cfg is not None and cfg.contact_law == "linear"
    m = impact["effective_mass_kg"]
    u = impact["approach_speed_m_s"]
    n = impact["pairs_at_peak"]
    if not linear or m is None or u <= 0 or n < 1:
        return {"stiffness_n_m": None, "u_sqrt_km_n": None, "spring_dashpot_peak_n": None,
                "ratio_to_u_sqrt_km": None, "ratio_to_spring_dashpot": None}
    k = n * cfg.normal_stiffness_n_m
    undamped = debris_impact_force(u, k, m)
    damped = dem_contact_peak_force(u, n, cfg.normal_stiffness_n_m, m, cfg.restitution)
    peak = impact["peak_force_magnitude_n"]
    return {"stiffness_n_m": k, "u_sqrt_km_n": undamped, "spring_dashpot_peak_n": damped,
            "ratio_to_u_sqrt_km": peak / undamped, "ratio_to_spring_dashpot": peak / damped}


class ImpactMonitor:
    """Impact recording and FEM checks of the struck structures of one run."""

    def __init__(self, scn, system) -> None:
        """Set up from the scenario's ``[impact]`` table and the run's coupled system."""
        from pipelines.fem_check import load_check

        self.scn = scn
        self.cfg = scn.impact
        names = [st.body for st in self.cfg.structure]
        self.names = names
        # None until a DEM holds the struck bodies: a [structure] builds it at its hand-over
        self.recorder = None
        self._pending = None  # recorder state of a restart, applied once the DEM exists
        # dem -> (per-sphere part labels, part descriptions): splits a broken structure's
        # contacts by fragment (set by pipelines.damage.DamageMonitor from
        # pipelines.fragments; None: whole bodies)
        self.parts = None
        self._start(system)
        bodies = {b.name: b for b in scn.body}
        self._files = {}
        self._origin = {}
        for i, st in enumerate(self.cfg.structure):
            path = _fem_source(scn, i, scn.name)
            self._files[st.body] = path
            base_z = load_check(path, None, []).structure.base_z_m
            self._origin[st.body] = np.subtract(bodies[st.body].lower_m, (0.0, 0.0, base_z))
        self._checks: dict[str, Any] = {}  # body -> coupling.impact.StructureCheck (lazy)
        self.checked: dict[str, list[float]] = {n: [] for n in names}  # checked peaks [N]
        self.fem_seconds = 0.0

    @classmethod
    def for_scenario(cls, scn, system):
        """A monitor if the scenario has an ``[impact]`` table with structures, else None."""
        if getattr(scn, "impact", None) is None or not scn.impact.structure:
            return None
        st = getattr(scn, "structure", None)
        # Scenario.validate (validate_impact) refused struck bodies that no DEM will hold
        assert getattr(system, "dem", None) is not None or (st is not None and st.fracture)
        return cls(scn, system)

    def _start(self, system) -> None:
        """Start recording once the system's DEM holds every struck body.

        A run with free bodies has its DEM from the start; a ``[structure]`` with fracture builds
        one at its hand-over (``pipelines.handover_build``: the fixed bodies become fixed
        clumps in it), and recording starts with the first step after it.
        """
        from coupling.impact import ImpactRecorder

        dem = getattr(system, "dem", None)
        if self.recorder is not None or dem is None:
            return
        dem.finalize()
        if not set(self.names) <= set(dem.body_names):
            return
        self.recorder = ImpactRecorder(dem, self.names, system.time, parts=self.parts)
        if self._pending is not None:
            self.recorder.set_state(self._pending)
            self._pending = None

    def _structure(self, body: str):
        """The StructureCheck of ``body`` (gmsh mesh built on first use)."""
        if body not in self._checks:
            import dolfinx_solver  # noqa: F401  (orders MPI ahead of the dolfinx bindings)
            from mpi4py import MPI

            from coupling.impact import StructureCheck
            from fem_stage import mesh
            from pipelines.fem_check import build_inputs, load_check

            path = self._files[body]
            builder, kwargs, _, material, _, support, options = build_inputs(
                load_check(path, None, []), path)
            smesh = mesh.from_builder(builder, MPI.COMM_SELF, **kwargs)
            self._checks[body] = StructureCheck(smesh, self._origin[body], material=material,
                                                support=support, options=options,
                                                self_weight=self.cfg.self_weight)
        return self._checks[body]

    def _wants_check(self, impact) -> bool:
        done = self.checked[impact.struck]
        peak = impact.peak_force_magnitude_n
        if peak < self.cfg.min_peak_force_n or self.cfg.max_checks == 0:
            return False
        return len(done) < self.cfg.max_checks or peak > max(done)

    def _check(self, impact) -> None:
        t0 = time.perf_counter()
        out = self._structure(impact.struck).check(impact)
        out.pop("cells")
        out.pop("solution")
        out["solve_s"] = time.perf_counter() - t0
        out["fem_file"] = self._files[impact.struck].name
        impact.check = out
        self.checked[impact.struck].append(impact.peak_force_magnitude_n)
        self.fem_seconds += out["solve_s"]

    def after_step(self, system) -> None:
        """Sample the contacts; FEM-check the impacts that ended."""
        self._start(system)
        if self.recorder is None:
            return
        for impact in self.recorder.sample(system.dem, system.time):
            if self._wants_check(impact):
                self._check(impact)

    def get_state(self) -> dict[str, Any]:
        """JSON-able state for a checkpoint."""
        recorder = self.recorder.get_state() if self.recorder is not None else self._pending
        return {"recorder": recorder, "checked": self.checked}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore ``get_state`` (the recorder's part once its DEM exists)."""
        self.recorder = None
        self._pending = state["recorder"]
        self.checked = {k: list(v) for k, v in state["checked"].items()}

    def summary(self) -> dict[str, Any]:
        """The ``impacts`` and ``struck_structures`` entries of ``damage.json``.

        Impacts still in contact at the end are closed there (and checked like the others).
        """
        recorded = []
        if self.recorder is not None:
            for impact in self.recorder.close_all():
                if self._wants_check(impact):
                    self._check(impact)
            recorded = self.recorder.impacts
        coupling = self.scn.coupling
        impacts = []
        for imp in recorded:
            d = imp.to_json()
            d.update(estimates(d, coupling))
            impacts.append(d)
        structures = []
        for st in self.cfg.structure:
            mine = [d for d in impacts if d["struck"] == st.body]
            checked = [d for d in mine if d["check"] is not None]
            best = max(checked, key=lambda d: d["check"]["max_utilisation"], default=None)
            c = best["check"] if best else None
            structures.append({
                "body": st.body, "fem": self._files[st.body].name, "impacts": len(mine),
                "checked_impacts": len(checked),
                "max_utilisation": c["max_utilisation"] if c else None,
                "max_utilisation_dynamic": c["max_utilisation_dynamic"] if c else None,
                "failed_volume_m3": c["failed_volume_m3"] if c else 0.0,
                "failed_volume_fraction": c["failed_volume_fraction"] if c else 0.0,
                "failed": bool(c and c["failed_cells"] > 0),
                "governing_impact": (f"{best['striker']} at t = {best['time_s']:.4g} s"
                                     if best else None),
                "first_period_s": c["first_period_s"] if c else None,
            })
        return {"impact_checks": {
                    "min_peak_force_n": self.cfg.min_peak_force_n,
                    "max_checks": self.cfg.max_checks, "self_weight": self.cfg.self_weight,
                    "load": "peak force, uniform traction on the contact patch, quasi-static",
                    "quasi_static_when": ("the recorded force history amplifies the first mode "
                                          "by <= 1.10 (a half-sine pulse: duration >= 5 T1)"),
                    "fem_seconds": self.fem_seconds},
                "impacts": impacts, "struck_structures": structures}


def summary_lines(data: dict[str, Any]) -> list[str]:
    """Human summary of the ``impacts`` and ``struck_structures`` of ``damage.json`` (CLI)."""
    out = []
    impacts = sorted(data.get("impacts", []), key=lambda i: i["time_s"])
    if impacts:
        i = impacts[0]
        line = (f"  impacts : {len(impacts)}; first {i['striker']} -> {i['struck']} at t = "
                f"{i['time_s']:.3f} s, {i['peak_force_magnitude_n'] / 1e3:.0f} kN")
        if i.get("spring_dashpot_peak_n"):
            line += (f" ({i['ratio_to_spring_dashpot']:.2f} x the spring-dashpot of its "
                     f"{i['pairs_at_peak']} pairs at u = {i['approach_speed_m_s']:.2f} m/s)")
        out.append(line)
    for s in data.get("struck_structures", []):
        if s["max_utilisation"] is None:
            out.append(f"  {s['body']:8s}: {s['impacts']} impact(s), none checked")
            continue
        out.append(f"  {s['body']:8s}: {s['impacts']} impact(s); FEM {s['fem']}: utilisation "
                   f"{s['max_utilisation']:.3g} (dynamic {s['max_utilisation_dynamic']:.3g}), "
                   f"failed volume {s['failed_volume_m3']:.3g} m^3 ({s['governing_impact']})")
    return out
