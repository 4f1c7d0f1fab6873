"""Probes sampled during a run: pressure at a point, water height at a gauge, surge front.

Pressure is the Shepard-normalised kernel interpolation of the fluid pressure, so a point on a wall
(half a kernel of fluid) still reads the local pressure. Water height at a gauge is the highest
point of a vertical line where the fluid volume fraction sum_f V_f W is at least 1/2 (the free
surface), measured from the tank floor. The surge front is found the same way along the floor:
the largest x on a line half a spacing above the floor (on the tank's centre line in 3-D) where the
volume fraction is at least 1/2, measured from the back wall. Using the 1/2 iso-line of the fluid
volume fraction (as a VOF method would) rather than the foremost particle makes the front
independent of single particles that run ahead of the tongue.

A ``surface`` probe reads a solid: the extrapolated pressure of the solid particles nearest the
point (``solids.pressure``, Adami et al. 2012, doi:10.1016/j.jcp.2012.05.005), i.e. the pressure
the fluid exerts on the wall or body there. Nearest means within d_min + dx/2 of the point, d_min
the distance of the closest solid particle: the outer layer under the point (one particle, or the
two to four it lies between), never the layer behind it; those are averaged with Wendland weights
of support 2 dx. Solid particles move with their body, so the probe follows the surface that is
nearest the fixed point at every sample.
"""

from __future__ import annotations

import numpy as np

from pipelines.scenario import Probe
from sph_core.system import FluidSystem


class ProbeSet:
    """Evaluates all probes of a scenario in one interpolation call per sample."""

    def __init__(
        self, probes: tuple[Probe, ...], dim: int, tank_lower: np.ndarray, tank_upper: np.ndarray,
        spacing: float,
    ) -> None:
        self.probes = probes
        self.names = [p.name for p in probes]
        self.dim = dim
        v = dim - 1
        self.vertical = v
        self.tank_lower = tank_lower
        self.spacing = spacing
        points = []
        self._slices: list[slice] = []
        self._line_z: list[np.ndarray] = []
        for p in probes:
            begin = sum(q.shape[1] for q in points)
            if p.kind in ("pressure", "surface"):
                pt = np.zeros((3, 1))
                pt[:dim, 0] = p.position_m
                points.append(pt)
            elif p.kind == "height":
                z = np.arange(tank_lower[v] + 0.25 * spacing, tank_upper[v] + 2 * spacing,
                              0.25 * spacing)
                line = np.zeros((3, z.size))
                line[: dim - 1] = np.array(p.position_m)[:, None]
                line[v] = z
                points.append(line)
                self._line_z.append(z)
            else:
                x = np.arange(tank_lower[0] + 0.25 * spacing, tank_upper[0], 0.25 * spacing)
                line = np.zeros((3, x.size))
                line[0] = x
                line[v] = tank_lower[v] + 0.5 * spacing
                if dim == 3:
                    line[1] = 0.5 * (tank_lower[1] + tank_upper[1])
                points.append(line)
                self._line_z.append(x)
            self._slices.append(slice(begin, begin + points[-1].shape[1]))
        self.points = np.hstack(points) if points else np.zeros((3, 0))
        self._fluid_points = np.hstack(
            [pt for pt, p in zip(points, probes, strict=True) if p.kind != "surface"]
            or [np.zeros((3, 0))])

    def sample(self, system: FluidSystem) -> list[float]:
        """One value per probe [Pa] or [m], in scenario order."""
        if self._fluid_points.shape[1]:
            pressure, fraction = system.interpolate(self.points)
        surface = [p for p in self.probes if p.kind == "surface"]
        if surface:
            solid_pressure = iter(surface_pressure(
                system, np.hstack([self.points[:, sl] for p, sl in
                                   zip(self.probes, self._slices, strict=True)
                                   if p.kind == "surface"]), self.spacing))
        values = []
        lines = iter(self._line_z)
        for p, sl in zip(self.probes, self._slices, strict=True):
            if p.kind == "surface":
                values.append(float(next(solid_pressure)))
            elif p.kind == "pressure":
                values.append(float(pressure[sl][0]))
            else:
                axis = self.vertical if p.kind == "height" else 0
                values.append(_last_crossing(next(lines), fraction[sl]) - self.tank_lower[axis])
        return values


def surface_pressure(system: FluidSystem, points: np.ndarray, spacing: float) -> np.ndarray:
    """Pressure of the solid particles nearest each point [Pa] (see the module docstring).

    Args:
        system: a fluid or coupled system after at least one step (solid pressures current).
        points: (3, m) probe points on solid surfaces [m].
        spacing: particle spacing dx [m].

    Returns:
        (m,) Wendland-weighted mean of ``solids.pressure`` over the particles within
        d_min + dx/2 of each point.
    """
    system.sort()  # idempotent for the next step, as in ``FluidSystem.interpolate``
    system.compute_pressures()  # the solid pressure of the current state (the next step redoes it)
    position = system.host("solids", "position")
    pressure = system.host("solids", "pressure")
    if position.shape[1] == 0:
        raise ValueError("surface probe: the case has no solid particles")
    grid = system.grid
    out = np.empty(points.shape[1])
    for j in range(points.shape[1]):
        d = position - points[:, j:j + 1]
        for k in range(3):  # minimum image on periodic axes
            if grid.periodic[k]:
                d[k] -= grid.box_len[k] * np.round(d[k] / grid.box_len[k])
        r = np.sqrt(np.einsum("ik,ik->k", d, d))
        near = np.flatnonzero(r <= r.min() + 0.5 * spacing)
        q = r[near] / (2.0 * spacing)
        w = (1.0 - q) ** 4 * (1.0 + 4.0 * q)  # Wendland C2 shape on support 2 dx (q < 3/4 here)
        out[j] = float(np.dot(w, pressure[near]) / w.sum())
    return out


def _last_crossing(s: np.ndarray, fraction: np.ndarray) -> float:
    """Largest coordinate along a sample line where the volume fraction is still >= 1/2."""
    wet = np.nonzero(fraction >= 0.5)[0]
    if wet.size == 0:
        return float(s[0] - 0.25 * (s[1] - s[0])) if s.size > 1 else 0.0
    k = wet[-1]
    sk = s[k]
    if k + 1 < s.size and fraction[k] != fraction[k + 1]:  # linear interpolation of the crossing
        sk += (fraction[k] - 0.5) / (fraction[k] - fraction[k + 1]) * (s[k + 1] - s[k])
    return float(sk)
