"""Probes sampled during a run: pressure at a point, water height at a gauge, surge front.

Pressure is the Shepard-normalised kernel interpolation of the fluid pressure, so a point on a wall
(half a kernel of fluid) still reads the local pressure. Water height at a gauge is the highest
point of a vertical line where the fluid volume fraction sum_f V_f W is at least 1/2 (the free
surface), measured from the tank floor. The surge front is the largest x of a fluid particle plus
half a spacing, measured from the back wall of the tank.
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
                points.append(np.zeros((3, 0)))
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
            elif p.kind == "height":
                z = next(lines)
                frac = fraction[sl]
                wet = np.nonzero(frac >= 0.5)[0]
                if wet.size == 0:
                    values.append(0.0)
                    continue
                k = wet[-1]
                zk = z[k]
                if k + 1 < z.size:  # linear interpolation of the 1/2 crossing
                    f0, f1 = frac[k], frac[k + 1]
                    zk += (f0 - 0.5) / (f0 - f1) * (z[k + 1] - z[k]) if f0 != f1 else 0.0
                values.append(float(zk - self.tank_lower[self.vertical]))
            else:
                front = float(system.fluid.position[0].max()) + 0.5 * self.spacing
                values.append(front - float(self.tank_lower[0]))
        return values
