"""Energy budget and crest diagnostics of ``solitary-wave-2d`` (issue 16 item 5).

Runs the scenario (any ``--set`` overrides) and, at every probe sample, writes one row of
``energy.csv`` in the run directory:

- ``kinetic``: sum 1/2 m |v|^2 [J/m] (2-D: per metre of flume width);
- ``potential``: sum m g z, less its value at t = 0 [J/m];
- ``elastic``: sum m e(rho), e = int_rho0^rho p / r^2 dr the Tait EOS's stored energy per mass,
  e = B [(rho^6 - rho0^6) / (6 rho0^7) + 1/rho - 1/rho0], less its value at t = 0 [J/m];
- ``paddle_work``: int F_x U dt, F_x the fluid's force on the paddle (pressure, viscous and
  velocity-correction terms, ``CoupledSystem.body_force``), U the paddle's velocity, accumulated
  every step [J/m]; negative: the paddle does -paddle_work on the fluid, and the fluid's loss is
  ``-paddle_work - (kinetic + potential + elastic)`` (a fixed wall does no work in the
  continuum; what the SPH floor exchanges is ``floor_work``);
- ``x_crest``, ``z_crest``: the fluid particle highest above the floor ahead of the paddle [m];
- ``floor_work``: int sum_s F_s,x u_b(x_s) dt over the floor's wall particles s, F_s,x the
  horizontal force of the fluid on s (pressure, artificial viscosity and velocity correction; on a
  flat, frictionless floor it vanishes) and u_b the horizontal velocity of the fluid row next to
  the floor interpolated to x_s, accumulated every step [J/m]: approximately the energy the fluid
  loses through the fixed floor's pair forces (negative: the floor gives energy; vertical
  components are left out);
- ``floor_work_p`` (with ``--pressure-split``, else 0): the same with the pressure part of F_s,x
  alone (``FluidSystem.solid_pressure_forces``, one more neighbour pass per step) [J/m];
- per gauge ``g*_top``: the highest fluid particle centre within dx/2 of the gauge plus dx/2 [m],
  next to the gauge reading (half-volume-fraction line) of ``probes.csv``;
- ``v_rms``: RMS fluid speed [m/s] and ``rho_noise``: RMS of rho / rho_hydrostatic(z) - 1 [-]
  (the still-water state's acoustic noise, meaningful before the wave arrives);
- ``ke_noise``, ``ee_noise`` (every 10th sample, else empty): the particle-scale noise, kinetic
  sum 1/2 m |v - <v>|^2 and elastic sum m c0^2 (rho - <rho>)^2 / (2 rho0^2) [J/m], <.> the
  Shepard-normalised Wendland C2 average over the kernel support 2h (it reproduces the wave's
  smooth fields to O(h^2 / L^2), L = 1/k the wave's length scale, here 2e-3).

Usage::

    PYTHONPATH=. python bench/solitary_energy.py OUT_DIR [--set key=value ...]

Measured numbers: BENCHMARKS.md, "solitary_wave: where the crest height goes".
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from pipelines.runner import Runner
from pipelines.scenario import load_scenario


def elastic_energy_per_mass(rho: np.ndarray, rho0: float, b_tait: float) -> np.ndarray:
    """Stored energy per mass of the Tait EOS, int_rho0^rho p(r) / r^2 dr [J/kg]."""
    return b_tait * ((rho**6 - rho0**6) / (6.0 * rho0**7) + 1.0 / rho - 1.0 / rho0)


class EnergyProbes:
    """Wraps the run's ProbeSet: samples it, then appends one row of diagnostics to a CSV."""

    def __init__(self, inner, runner: Runner, path: Path, pressure_split: bool = False) -> None:
        self.inner, self.runner = inner, runner
        self.names = inner.names
        scn = runner.scenario
        self.depth = scn.tsunami.still_water_m
        self.gauges = [(p.name, p.position_m[0]) for p in scn.probe if p.kind == "height"]
        self.dx = scn.sph.particle_spacing_m
        self.work = 0.0
        self.ref = None
        self.count = 0
        self.file = open(path, "w", newline="")  # noqa: SIM115 (closed by close())
        self.writer = csv.writer(self.file)
        self.writer.writerow(["t", "kinetic", "potential", "elastic", "paddle_work", "x_crest",
                              "z_crest", "v_rms", "rho_noise",
                              "ke_noise", "ee_noise", "floor_work", "floor_work_p",
                              *[f"{g}_top" for g, _ in self.gauges]])
        sysm = runner.system
        inner_step = sysm.step
        sysm.sph.track_wall_forces = True  # an output only: the fluid's step does not change
        self.floor_work = self.floor_work_p = 0.0
        lower = runner.case.tank_lower

        def step(dt_max=None):
            u = float(sysm.body_vel[0, 0])
            dt = inner_step(dt_max)
            self.work += float(sysm.body_force[0, 0]) * u * dt
            floor, u_b = self._floor_row(sysm, lower)
            force = sysm.sph.kernels.to_host(sysm.sph.solid_force)[0, floor]
            self.floor_work += float(np.dot(force, u_b)) * dt
            if pressure_split:  # re-sorts both families: take positions and masks again
                force_p = sysm.sph.solid_pressure_forces()[0]
                floor, u_b = self._floor_row(sysm, lower)
                self.floor_work_p += float(np.dot(force_p[floor], u_b)) * dt
            return dt

        sysm.step = step

    def sample(self, sysm) -> list[float]:
        values = self.inner.sample(sysm)
        p = sysm.params
        x = sysm.host("fluid", "position")
        v = sysm.host("fluid", "velocity")
        rho = sysm.host("fluid", "density")
        m = sysm.host("fluid", "mass")
        g = -p.gravity[1]
        z = x[1] - self.runner.case.tank_lower[1]
        ke = 0.5 * m * (v[0] ** 2 + v[1] ** 2)
        pe = m * g * z
        ee = m * elastic_energy_per_mass(rho, p.rho0, p.b_tait)
        if self.ref is None:
            self.ref = (pe.sum(), ee.sum())
        paddle_x = float(sysm.body_disp[0, 0])
        ahead = x[0] > paddle_x + 0.5
        i = np.flatnonzero(ahead)[np.argmax(z[ahead])]
        xc = float(x[0, i])
        hyd = p.rho0 * (1.0 + p.rho0 * g * np.maximum(self.depth - z, 0.0) / p.b_tait) ** (1 / 7)
        noise = float(np.sqrt(np.mean((rho / hyd - 1.0) ** 2)))
        tops = []
        for _, xg in self.gauges:
            near = np.abs(x[0] - xg) <= 0.5 * self.dx
            tops.append(float(z[near].max() + 0.5 * self.dx) if near.any() else math.nan)
        self.count += 1
        ke_n = ee_n = ""
        if self.count % 10 == 1:
            ke_n, ee_n = self.noise(x[:2], v[:2], rho, m, p.h, p.rho0, p.sound_speed)
        self.writer.writerow([sysm.time, ke.sum(), pe.sum() - self.ref[0], ee.sum() - self.ref[1],
                              self.work, xc, float(z[i]),
                              float(np.sqrt(np.mean(v[0] ** 2 + v[1] ** 2))), noise, ke_n, ee_n,
                              self.floor_work, self.floor_work_p,
                              *tops])
        return values

    def _floor_row(self, sysm, lower) -> tuple[np.ndarray, np.ndarray]:
        """Mask of the floor's wall particles and the fluid's horizontal velocity above them."""
        xs = sysm.host("solids", "position")
        floor = ((sysm.host("solids", "tag") < 0) & (xs[1] < lower[1])
                 & (xs[0] > lower[0]) & (xs[0] < self.runner.case.tank_upper[0]))
        xf = sysm.host("fluid", "position")
        row = xf[1] < lower[1] + self.dx
        order = np.argsort(xf[0, row])
        u_b = np.interp(xs[0, floor], xf[0, row][order],
                        sysm.host("fluid", "velocity")[0, row][order])
        return floor, u_b

    @staticmethod
    def noise(x, v, rho, m, h, rho0, c0) -> tuple[float, float]:
        """Kinetic and elastic energy of the particle-scale noise [J/m] (module docstring)."""
        tree = cKDTree(x.T)
        pairs = tree.query_pairs(2.0 * h, output_type="ndarray")
        a = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(x.shape[1])])
        b = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(x.shape[1])])
        q = np.linalg.norm(x[:, a] - x[:, b], axis=0) / h
        w = (1.0 - 0.5 * q) ** 4 * (2.0 * q + 1.0) * (m[b] / rho[b])
        norm = np.bincount(a, w, x.shape[1])
        mean_v = [np.bincount(a, w * v[k, b], x.shape[1]) / norm for k in range(2)]
        mean_rho = np.bincount(a, w * rho[b], x.shape[1]) / norm
        ke = 0.5 * m * ((v[0] - mean_v[0]) ** 2 + (v[1] - mean_v[1]) ** 2)
        ee = m * c0**2 * (rho - mean_rho) ** 2 / (2.0 * rho0**2)
        return float(ke.sum()), float(ee.sum())

    def close(self) -> None:
        self.file.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    ap.add_argument("--pressure-split", action="store_true",
                    help="also the pressure part of the floor's drag (one more pass per step)")
    args = ap.parse_args()
    scn = load_scenario("solitary-wave-2d", args.overrides)
    runner = Runner(scn, args.out, quiet=True, snapshots=False, pictures=False)
    probes = EnergyProbes(runner.probes, runner, args.out / "energy.csv",
                          args.pressure_split)
    runner.probes = probes
    t0 = time.perf_counter()
    result = runner.run()
    probes.close()
    print(f"{result.status} t = {result.sim_time_s:.3f} s, {result.steps} steps, "
          f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
