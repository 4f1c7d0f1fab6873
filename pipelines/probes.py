"""Probes sampled during a run: pressure at a point, water height at a gauge, surge front.

Pressure is the Shepard-normalised kernel interpolation of the fluid pressure, so a point on a wall
(half a kernel of fluid) still reads the local pressure. Water height at a gauge is the highest
point of a vertical line where the fluid volume fraction sum_f V_f W is at least 1/2 (the free
surface), measured from the tank floor. The surge front is found the same way along the floor:
the largest x on a line half a spacing above the floor (on the tank's centre line in 3-D) where the
volume fraction is at least 1/2, measured from the back wall. Using the 1/2 iso-line of the fluid
volume fraction (as a VOF method would) rather than the foremost particle makes the front
independent of single particles that run ahead of the tongue.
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
            if p.kind == "pressure":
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

    def sample(self, system: FluidSystem) -> list[float]:
        """One value per probe [Pa] or [m], in scenario order."""
        if self.points.shape[1]:
            pressure, fraction = system.interpolate(self.points)
        values = []
        lines = iter(self._line_z)
        for p, sl in zip(self.probes, self._slices, strict=True):
            if p.kind == "pressure":
                values.append(float(pressure[sl][0]))
            else:
                axis = self.vertical if p.kind == "height" else 0
                values.append(_last_crossing(next(lines), fraction[sl]) - self.tank_lower[axis])
        return values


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
