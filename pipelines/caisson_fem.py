"""FEM checks of a damage case's structure (``[structure]``: a caisson or a seawall).

``CaissonFem`` is the gmsh/dolfinx model of the structure; ``CaissonFemMonitor`` feeds it the SPH
load and keeps the check history. The pressures of the structure's wetted solid particles (Adami
et al. 2012 extrapolation, within dx of the seaward, landward and top faces), sampled after every
step and averaged over the last ``fem.load_window_s`` (``MovingAverage``, default the first natural
period ``caisson_first_period_s``; see "Load window" below), are interpolated onto the wetted
facets of a gmsh caisson (``fem_stage.point_pressure.PointPressureLoad``); the FEM solves
self-weight + that pressure with the base fixed on the mound and rollers (u_y = 0) on the two
periodic side faces (a slice of a long breakwater) and returns the per-cell failure index (max of
Rankine and Mohr-Coulomb with tension cut-off; utilisation = index).

Load window (design note). One step's SPH pressure is not a load a structure feels: the wall
pressure carries acoustic noise of period ~ 2 h / c0 (a millisecond or less in these cases), and
a single step can read several times the flow's pressure. A structure responds to load content
below about its first natural frequency, so the FEM sees the causal moving average over the
first natural period T1: a load held for T1 or longer arrives in full, a pulse of duration
t_d < T1 at t_d / T1 of its height (a one-step spike of 10x the pressure over a 13-step window:
+0.7x). This stays a quasi-static check of an averaged load: the dynamic amplification of a
suddenly applied load (up to 2) and the impulse response of a short pulse (2 pi I / T1 for an
impulse I, against I / T1 here) are not modelled. T1 comes from a closed form of the FEM's
own support (base fixed, ``caisson_first_period_s``); a caisson rocking on its rubble mound has
a longer period, i.e. more averaging. ``fem.load_window_s`` sets the window directly.

References:
    MLIT (2011), Technical Standards and Commentaries for Port and Harbour Facilities in Japan.
    Adami, S., Hu, X. Y., Adams, N. A. (2012), doi:10.1016/j.jcp.2012.05.005.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from pipelines.damage_config import structure_body_name
from pipelines.probes import MovingAverage


def caisson_first_period_s(height_m: float, length_m: float, youngs_modulus_pa: float,
                           poisson_ratio: float, density_kg_m3: float) -> float:
    """First natural period [s] of a block fixed at its base, swaying along its length.

    The block is a cantilever of height H with a cross-section of length L along the sway (x)
    (the periodic width does not enter). Its shear-beam and Euler-Bernoulli bending fundamental
    modes combine by Dunkerley's rule 1/w1^2 = 1/w_s^2 + 1/w_b^2, i.e. T1^2 = T_s^2 + T_b^2, with

        T_s = 4 H / sqrt(kappa G / rho),  G = E / (2 (1 + nu)),  kappa = 5/6 (rectangle),
        T_b = 2 pi H^2 / (1.8751^2 L) sqrt(12 rho / E)   (I / A = L^2 / 12).

    Dunkerley's rule gives the fundamental frequency from below (the period from above) of a beam
    that both shears and bends (Timoshenko). The breakwater-fracture caisson (H = 0.8 m, L = 2 m,
    E = 1 GPa, nu = 0.2, rho = 2300 kg/m^3): T_s = 8.2 ms, T_b = 3.0 ms, T1 = 8.8 ms.

    Args:
        height_m: H [m]. length_m: L [m]. youngs_modulus_pa: E [Pa]. poisson_ratio: nu [-].
        density_kg_m3: rho [kg/m^3].

    References:
        Blevins, R. D. (1979), Formulas for Natural Frequency and Mode Shape, Van Nostrand
        Reinhold (cantilever and shear-beam modes).
        Dunkerley, S. (1894), On the whirling and vibration of shafts, Phil. Trans. R. Soc. A
        185, 279-360, doi:10.1098/rsta.1894.0006.
    """
    shear_speed = math.sqrt(5.0 / 6.0 * youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio))
                            / density_kg_m3)
    t_shear = 4.0 * height_m / shear_speed
    t_bend = (2.0 * math.pi * height_m**2 / (1.875104**2 * length_m)
              * math.sqrt(12.0 * density_kg_m3 / youngs_modulus_pa))
    return math.hypot(t_shear, t_bend)


def no_checks_state() -> dict[str, Any]:
    """The check history of a run without FEM checks (or before the first): checkpoint meta."""
    return {"checks": [], "failed_volume_m3": 0.0, "failed_volume_fraction": 0.0,
            "last": {"max_utilisation": math.nan, "at_m": [math.nan] * 3,
                     "failed_volume_fraction": 0.0}}


class CaissonFemMonitor:
    """Load average, FEM checks and their history for the run's structure (module docstring).

    Attributes:
        structure_name: the structure's body (``caisson`` or ``wall``), the last of the system's.
        model: the ``CaissonFem``. load_window_s: the averaging window [s].
        checks: one dict per check (time, step, utilisation and where, failed cells, pressures).
        last: the last check's result (its ``raw`` per-cell results included).
        failed_volume_m3, failed_volume_fraction: the peaks over the checks.
    """

    def __init__(self, scn, system) -> None:
        """Set up from the scenario and the run's (coupled) system (structure = last body)."""
        st = scn.structure
        self.scn = scn
        self.dx = scn.sph.particle_spacing_m
        self.structure_name = structure_body_name(st.kind)
        # the last body (Scenario.validate -> validate_damage checks it before the build)
        self.k_structure = len(system.bodies) - 1
        assert system.bodies[self.k_structure].name == self.structure_name
        self.model = CaissonFem(scn)
        self.load_window_s = scn.fem.load_window_s or caisson_first_period_s(
            st.upper_m[2] - st.lower_m[2], st.upper_m[0] - st.lower_m[0],
            st.youngs_modulus_pa, st.poisson_ratio, st.density_kg_m3)
        self.load_average = MovingAverage(self.load_window_s)
        self._load_ids = np.zeros(0, dtype=np.int64)  # solid ids of the averaged pressures
        self.set_meta(no_checks_state())

    def _wetted(self, system) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ids (n,), positions (n, 3) [m] and pressures (n,) [Pa] of the wetted caisson particles.

        In id order, so that the rows of successive samples are the same particles.
        """
        # the structure's own particles in id order (on a GPU only they come back every step)
        b = system.bodies[self.k_structure]
        ids = np.arange(b.first_id, b.first_id + b.count, dtype=np.int64)
        x = system.body_particle_values(self.k_structure, "position")
        pressure = system.body_particle_values(self.k_structure, "pressure")
        lo, hi = self.scn.structure.lower_m, self.scn.structure.upper_m
        near = np.minimum(np.minimum(x[0] - lo[0], hi[0] - x[0]), hi[2] - x[2]) < self.dx
        return ids[near], np.ascontiguousarray(x[:, near].T), pressure[near]

    def sample_load(self, system) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Add this step's wetted pressures to the load average: (points, raw, averaged load).

        Sampled again at the same time (the closing check), the sample is replaced, not added.
        """
        ids, pts, raw = self._wetted(system)
        if not np.array_equal(ids, self._load_ids):  # other particles: the history is not theirs
            self.load_average.clear()
            self._load_ids = ids
        return pts, raw, self.load_average.push(system.time, raw)

    def check(self, system) -> tuple[dict[str, Any], Any]:
        """Sample, solve the FEM under the averaged load, record it: (result, FEM solution)."""
        pts, raw, prs = self.sample_load(system)
        res, sol = self.model.check(pts, prs)
        res["time_s"] = system.time
        res["step"] = system.step_count
        res["peak_raw_pressure_pa"] = float(raw.max()) if raw.size else 0.0
        self.checks.append({k: res[k] for k in ("time_s", "step", "max_utilisation", "at_m",
                                                 "failed_volume_fraction", "failed_cells",
                                                 "peak_pressure_pa", "peak_raw_pressure_pa",
                                                 "solve_s")})
        self.last = res
        self.failed_volume_m3 = max(self.failed_volume_m3, res["failed_volume_m3"])
        self.failed_volume_fraction = max(self.failed_volume_fraction,
                                          res["failed_volume_fraction"])
        return res, sol

    # ---- checkpoints ---------------------------------------------------------------------------
    def meta(self) -> dict[str, Any]:
        """JSON-able check history (``no_checks_state``'s keys; ``last`` without ``raw``)."""
        return {"checks": self.checks, "failed_volume_m3": self.failed_volume_m3,
                "failed_volume_fraction": self.failed_volume_fraction,
                "last": {k: self.last[k] for k in ("max_utilisation", "at_m",
                                                   "failed_volume_fraction")}}

    def set_meta(self, meta: dict[str, Any]) -> None:
        """Restore ``meta``."""
        self.checks = meta["checks"]
        self.failed_volume_m3 = meta["failed_volume_m3"]
        self.failed_volume_fraction = meta["failed_volume_fraction"]
        self.last = dict(meta["last"])

    def get_arrays(self) -> dict[str, np.ndarray]:
        """The load average: ``load_ids`` (n,) wetted particle ids, ``load_time`` (m,) [s] and
        ``load_value`` (m, n) [Pa], the samples still in the window."""
        arrays = {"load_ids": self._load_ids.copy()}
        arrays.update({f"load_{k}": a for k, a in self.load_average.get_state().items()})
        return arrays

    def set_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore ``get_arrays`` (nothing when ``load_ids`` is absent)."""
        if "load_ids" in arrays:
            self._load_ids = np.array(arrays["load_ids"], copy=True)
            self.load_average.set_state({"time": arrays["load_time"],
                                         "value": arrays["load_value"]})

    def report(self) -> dict[str, Any]:
        """The structure and its peak check for ``damage.json``."""
        st = self.scn.structure
        best = max(self.checks, key=lambda c: c["max_utilisation"])
        return {
            "structure": {"lower_m": list(st.lower_m), "upper_m": list(st.upper_m),
                          "tensile_strength_pa": st.tensile_strength_pa,
                          "compressive_strength_pa": st.compressive_strength_pa,
                          "fracture_energy_j_m2": st.fracture_energy_j_m2,
                          "volume_m3": self.model.volume_m3, "fem_cells": self.model.n_cells,
                          "load_window_s": self.load_window_s},
            "max_utilisation": best["max_utilisation"],
            "max_utilisation_at_m": best["at_m"],
            "max_utilisation_time_s": best["time_s"],
            "peak_pressure_pa": max(c["peak_pressure_pa"] for c in self.checks),
            "failed_volume_m3": self.failed_volume_m3,
            "failed_volume_fraction": self.failed_volume_fraction,
        }


class CaissonFem:
    """The gmsh/dolfinx caisson of the scenario's ``[structure]`` (FEM frame: base corner at 0)."""

    def __init__(self, scn) -> None:
        import dolfinx_solver  # noqa: F401  (orders MPI ahead of the dolfinx bindings)
        from mpi4py import MPI

        from fem_stage import geometry, materials, mesh

        st = scn.structure
        lo, hi = np.array(st.lower_m, float), np.array(st.upper_m, float)
        self.offset = tuple(lo)
        self.radius = scn.fem.support_radius_factor * scn.sph.particle_spacing_m
        self.material = materials.Material(
            youngs_modulus_pa=st.youngs_modulus_pa, poisson_ratio=st.poisson_ratio,
            density_kg_m3=st.density_kg_m3, compressive_strength_pa=st.compressive_strength_pa,
            tensile_strength_pa=st.tensile_strength_pa)
        size = hi - lo
        self.smesh = mesh.from_builder(
            geometry.build_caisson, MPI.COMM_SELF, length_x_m=float(size[0]),
            width_y_m=float(size[1]), height_z_m=float(size[2]), mesh_size_m=scn.fem.mesh_size_m)
        self.volume_m3 = float(np.prod(size))
        self.n_cells = int(self.smesh.structure_cells().size)

    def check(self, points: np.ndarray, pressure: np.ndarray) -> tuple[dict, Any]:
        """Failure map under the SPH pressure at (n, 3) flume points [m], (n,) [Pa]."""
        from fem_stage import results, solver
        from fem_stage.point_pressure import PointPressureLoad

        t0 = time.perf_counter()
        load = PointPressureLoad(points - np.array(self.offset), pressure, self.radius,
                                 name="sph")
        sol = solver.solve(self.smesh, loads=[load], material=self.material,
                           support=solver.Support(group="base"), rollers=[("side", 1)])
        res = results.cell_results(sol)
        i = int(np.argmax(res["index"]))
        failed = res["failed"]
        vol = float(res["volume"].sum())
        out = {
            "max_utilisation": float(res["index"][i]),
            "at_m": (res["centroid"][i] + np.array(self.offset)).tolist(),
            "failed_cells": int(failed.sum()),
            "failed_volume_m3": float(res["volume"][failed].sum()),
            "failed_volume_fraction": float(res["volume"][failed].sum()) / vol,
            "peak_pressure_pa": float(pressure.max()) if pressure.size else 0.0,  # of the load
            "solve_s": time.perf_counter() - t0,
            "raw": res,
        }
        return out, sol
