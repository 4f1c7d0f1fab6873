"""Probes sampled during a run: pressure at a point, water height at a gauge, surge front and tip.

Pressure is the Shepard-normalised kernel interpolation of the fluid pressure, so a point on a wall
(half a kernel of fluid) still reads the local pressure. Water height at a gauge is the highest
point of a vertical line where the fluid volume fraction sum_f V_f W is at least 1/2 (the free
surface), measured from the tank floor. The surge front is found the same way along the floor:
the largest x on a line half a spacing above the floor (on the tank's centre line in 3-D) where the
volume fraction is at least 1/2, measured from the back wall. Using the 1/2 iso-line of the fluid
volume fraction (as a VOF method would) rather than the foremost particle makes the front
independent of single particles that run ahead of the tongue.

The 1/2 line lags the tip of a thin tongue: on the line through the centres of one layer of
particles the fraction is 0.50 (Wendland C2, h = 1.5 dx), and 0.37 at the last particle. A
``front_tip`` probe reports the wave tip as experiments track it, the foremost wet point on the
floor: on the same floor line, the end of the wet run that holds the half-fraction front, wet
meaning a fraction of at least f_tip = dx^d W(dx/2), what one particle gives half a spacing from
its centre (0.199 in 2-D at h = 1.5 dx). A particle resting on the floor therefore wets the floor
out to about its own half-spacing; a droplet ahead of the tongue, separated by a dry gap, and
fluid lifted off the floor by more than about a spacing do not count.

A ``runup`` probe is the same tip on a plane beach (``pipelines.beach``): on a line half a
spacing above the slope, the end of the wet run that holds the last half-fraction point, reported
as the run-up R, the height of the slope's surface under that point above the still-water level
(R = z_s - floor - d, d the deepest fluid block's top). At rest this reads about one spacing
below 0: the lattice holds no water thinner than a particle, so the still-water wedge ends where
the depth is about dx (tests/validation/solitary_runup). ``write_runup_summary`` therefore puts
into ``runup.json`` the rise of the tip above its own still-water reading, ``max_runup_m`` =
max_t R(t) - R(0), with both readings (``max_reading_m``, ``initial_m``).

A ``surface`` probe reads a solid: the extrapolated pressure of the solid particles nearest the
point (``solids.pressure``, Adami et al. 2012, doi:10.1016/j.jcp.2012.05.005), i.e. the pressure
the fluid exerts on the wall or body there. Nearest means within d_min + dx/2 of the point, d_min
the distance of the closest solid particle: the outer layer under the point (one particle, or the
two to four it lies between), never the layer behind it; those are averaged with Wendland weights
of support 2 dx. Solid particles move with their body, so the probe follows the surface that is
nearest the fixed point at every sample.

Pressure as a sensor measures it (``pressure`` and ``surface`` probes):

- Face: with ``sensor_diameter_m`` = D > 0 the probe reads the mean pressure over a sensor face of
  diameter D centred at the point: a disc normal to the wall in 3-D, a segment along the wall in
  2-D. The mean is a fixed quadrature of the point reading above (``sensor_quadrature``): in 3-D
  3 rings (Gauss-Legendre in r^2) x 8 angles, exact for polynomials of degree 7 in the face
  plane; in 2-D 4 Gauss-Legendre points, exact to degree 7. The wall normal is
  ``sensor_normal`` or, left empty, the axis direction whose side of the point is free of solid
  particles while the other side holds them (``face_normal``, found from the solid particles at
  the first sample; the geometry of this code is made of axis-aligned boxes).
- Filter: with ``sensor_window_s`` = W > 0 a column ``<name>_filtered`` follows all probe
  columns: the causal moving average of the raw column over the last W seconds
  (``MovingAverage``: each sample holds its value back to the previous sample). It needs samples
  finer than W (``time.probe_interval_s`` < W). W = 0 writes no filtered column (it would equal
  the raw one). The filter's history is part of the checkpoint (``get_state``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipelines.beach import BeachConfig, slope_line
from pipelines.errors import ScenarioError
from pipelines.output import ProbeLog, atomic_write_json
from pipelines.scenario import Probe, Scenario
from sph_core import kernel_math
from sph_core.system import FluidSystem

PRESSURE_KINDS = ("pressure", "surface")
FLOOR_LINE_KINDS = ("front", "front_tip")


class MovingAverage:
    r"""Causal moving average over a window W of a sampled signal (any number of channels).

    The samples p_k at times t_0 < t_1 < ... stand for a signal held at p_k over (t_{k-1}, t_k]
    (and at p_0 before t_0); the filtered value at t_n is its mean over the last W seconds,

        F_n = (1 / W) \int_{t_n - W}^{t_n} p(s) ds
            = (1 / W) sum_k p_k |(t_{k-1}, t_k] \cap (t_n - W, t_n]|,

    so a step of height A reaches A after W, and an impulse A of one sample interval dt gives
    A dt / W for W / dt samples. W = 0 returns the sample itself. Only the samples that overlap
    the window are kept (dropping the older ones leaves every later F_n unchanged), and they are
    the whole state (``get_state`` / ``set_state``), so a restored filter continues bitwise.
    """

    def __init__(self, window_s: float) -> None:
        """A filter of window ``window_s`` [s] >= 0 with no samples yet."""
        if not window_s >= 0:
            raise ValueError(f"moving average: window must be >= 0 s, got {window_s!r}")
        self.window_s = float(window_s)
        self._times: list[float] = []
        self._values: list[np.ndarray] = []

    def push(self, time_s: float, values) -> np.ndarray:
        """Add the sample ``values`` (array, any shape) at ``time_s`` [s]; returns F at that time.

        A second sample at the same time replaces the first; an earlier time is an error.
        """
        p = np.array(values, dtype=np.float64)
        if self._times and time_s == self._times[-1]:  # sampled again at the same time: replace
            self._times.pop()
            self._values.pop()
        if self._times and not time_s > self._times[-1]:
            raise ValueError(f"moving average: time {time_s} s before {self._times[-1]} s")
        if self._values and self._values[-1].shape != p.shape:
            self.clear()  # another set of channels: start afresh
        self._times.append(float(time_s))
        self._values.append(p)
        w = self.window_s
        if w == 0.0:
            self._times, self._values = self._times[-1:], self._values[-1:]
            return p.copy()
        lower = time_s - w
        total = np.zeros_like(p)
        for k in range(len(self._times) - 1, -1, -1):
            start = self._times[k - 1] if k > 0 else lower
            total += self._values[k] * (self._times[k] - max(start, lower))
            if start <= lower:
                break
        first = next(k for k, t in enumerate(self._times) if t > lower)
        self._times, self._values = self._times[first:], self._values[first:]
        return total / w

    def clear(self) -> None:
        """Forget all samples."""
        self._times, self._values = [], []

    def get_state(self) -> dict[str, np.ndarray]:
        """``time`` (m,) [s] and ``value`` (m, ...) of the samples still in the window."""
        shape = self._values[0].shape if self._values else (0,)
        return {"time": np.array(self._times, dtype=np.float64),
                "value": (np.stack(self._values) if self._values
                          else np.zeros((0, *shape)))}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore ``get_state``."""
        self._times = [float(t) for t in state["time"]]
        self._values = [np.array(v, dtype=np.float64) for v in state["value"]]


def sensor_quadrature(center: np.ndarray, normal: np.ndarray, diameter: float,
                      dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Points and weights of the mean over a sensor face (see the module docstring).

    Args:
        center: (3,) centre of the face [m].
        normal: (3,) normal of the face (any length; z = 0 in 2-D).
        diameter: face diameter D [m]; 0 gives the centre alone.
        dim: 2 (a segment of length D along the wall) or 3 (a disc of diameter D).

    Returns:
        (3, q) points [m] and (q,) weights [-] summing to 1.
    """
    c = np.asarray(center, dtype=np.float64).reshape(3)
    if diameter == 0.0:
        return c[:, None].copy(), np.ones(1)
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    n = n / np.linalg.norm(n)
    radius = 0.5 * diameter
    if dim == 2:
        s, w = np.polynomial.legendre.leggauss(4)
        tangent = np.array([-n[1], n[0], 0.0])
        return c[:, None] + radius * tangent[:, None] * s, 0.5 * w
    e1 = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    s, ws = np.polynomial.legendre.leggauss(3)
    r = radius * np.sqrt(0.5 * (s + 1.0))  # rings: Gauss-Legendre in (r / R)^2 on [0, 1]
    angles = 2.0 * np.pi * (np.arange(8) + 0.5) / 8
    rr, aa = np.meshgrid(r, angles, indexing="ij")
    offsets = (rr * np.cos(aa)).ravel() * e1[:, None] + (rr * np.sin(aa)).ravel() * e2[:, None]
    weights = np.repeat(0.5 * ws, angles.size) / angles.size
    return c[:, None] + offsets, weights


def face_normal(solid_position: np.ndarray, point: np.ndarray, diameter: float, spacing: float,
                dim: int) -> np.ndarray | None:
    """Outward normal (an axis direction) of the wall a sensor face at ``point`` lies on.

    Candidates are +-e_k. Over the face's footprint (half-width D/2 + dx/2 across the normal)
    the slab up to 1.5 dx behind the point must hold solid particles and the slab up to 1.5 dx in
    front of it none. Of the candidates that pass (near an edge, both faces may), the one whose
    outer solid layer lies nearest dx/2 behind the point wins: solid particles sit half a spacing
    inside the face they make, so the point lies on that face.

    Args:
        solid_position: (3, n) solid particle centres [m].
        point: (3,) centre of the face [m].
        diameter: face diameter [m].
        spacing: particle spacing dx [m].
        dim: 2 or 3.

    Returns:
        (3,) unit normal, or None when no candidate passes.
    """
    d = solid_position[:dim] - np.asarray(point, dtype=np.float64)[:dim, None]
    reach = 0.5 * diameter + 0.5 * spacing
    best, best_miss = None, np.inf
    for k in range(dim):
        lateral = np.delete(np.abs(d), k, axis=0).max(axis=0) < reach
        for sign in (1.0, -1.0):
            off = sign * d[k][lateral]
            behind = off[(off <= 0.0) & (off > -1.5 * spacing)]
            front = np.count_nonzero((off > 0.0) & (off < 1.5 * spacing))
            if front == 0 and behind.size:
                miss = abs(behind.max() + 0.5 * spacing)
                if miss < best_miss:
                    best, best_miss = (k, sign), miss
    if best is None:
        return None
    n = np.zeros(3)
    n[best[0]] = best[1]
    return n


class ProbeSet:
    """Evaluates all probes of a scenario in one interpolation call per sample."""

    def __init__(
        self, probes: tuple[Probe, ...], dim: int, tank_lower: np.ndarray, tank_upper: np.ndarray,
        spacing: float, beach: BeachConfig | None = None, still_water_m: float = 0.0,
    ) -> None:
        self.probes = probes
        self.still_water_m = still_water_m
        self.dim = dim
        v = dim - 1
        self.vertical = v
        self.tank_lower = tank_lower
        self.spacing = spacing
        self._filtered = [i for i, p in enumerate(probes)
                          if p.kind in PRESSURE_KINDS and p.sensor_window_s > 0]
        self.names = [p.name for p in probes] + [f"{probes[i].name}_filtered"
                                                 for i in self._filtered]
        self._filters = {i: MovingAverage(probes[i].sensor_window_s) for i in self._filtered}
        # sensor faces: the quadrature is set at the first sample, when the wall normal is known
        self._normals: dict[int, np.ndarray] = {
            i: np.array([*p.sensor_normal, 0.0, 0.0][:3], dtype=np.float64)
            for i, p in enumerate(probes) if p.kind in PRESSURE_KINDS and p.sensor_normal}
        self._faces: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._line_z: dict[int, np.ndarray] = {}
        for i, p in enumerate(probes):
            if p.kind == "height":
                self._line_z[i] = np.arange(tank_lower[v] + 0.25 * spacing,
                                            tank_upper[v] + 2 * spacing, 0.25 * spacing)
            elif p.kind in FLOOR_LINE_KINDS:
                self._line_z[i] = np.arange(tank_lower[0] + 0.25 * spacing, tank_upper[0],
                                            0.25 * spacing)
        self._lines = {i: self._line_points(p, i, tank_lower, tank_upper)
                       for i, p in enumerate(probes)
                       if p.kind not in (*PRESSURE_KINDS, "runup")}
        for i, p in enumerate(probes):
            if p.kind == "runup":
                if beach is None:
                    raise ScenarioError(f"probe '{p.name}': key 'kind': a runup probe expects a "
                                        "[beach] table (a slope)")
                self._line_z[i], self._lines[i] = slope_line(beach, tank_lower, tank_upper,
                                                             spacing)

    def _line_points(self, p: Probe, i: int, tank_lower: np.ndarray,
                     tank_upper: np.ndarray) -> np.ndarray:
        s = self._line_z[i]
        line = np.zeros((3, s.size))
        if p.kind == "height":
            line[: self.dim - 1] = np.array(p.position_m)[:, None]
            line[self.vertical] = s
        else:
            line[0] = s
            line[self.vertical] = tank_lower[self.vertical] + 0.5 * self.spacing
            if self.dim == 3:
                line[1] = 0.5 * (tank_lower[1] + tank_upper[1])
        return line

    def _face(self, i: int, system: FluidSystem) -> tuple[np.ndarray, np.ndarray]:
        """(3, q) quadrature points and (q,) weights of probe i's sensor face."""
        if i not in self._faces:
            p = self.probes[i]
            center = np.zeros(3)
            center[: self.dim] = p.position_m
            normal = self._normals.get(i)
            if p.sensor_diameter_m > 0 and normal is None:
                normal = face_normal(system.host("solids", "position"), center,
                                     p.sensor_diameter_m, self.spacing, self.dim)
                if normal is None:
                    raise ScenarioError(
                        f"probe '{p.name}': key 'sensor_normal': the point {list(p.position_m)} is "
                        "not on a wall or face of solid particles; expected the outward normal of "
                        "the sensor face")
                self._normals[i] = normal
            if normal is None:  # a point: the normal does not enter
                normal = np.zeros(3)
            self._faces[i] = sensor_quadrature(center, normal, p.sensor_diameter_m, self.dim)
        return self._faces[i]

    def sample(self, system: FluidSystem) -> list[float]:
        """One value per probe [Pa] or [m], in scenario order, then the filtered columns [Pa]."""
        fluid_pts, surface_pts, surface_group = [], [], []
        slices: dict[int, slice] = {}
        count = {"fluid": 0, "surface": 0}
        for i, p in enumerate(self.probes):
            if p.kind == "surface":
                pts = self._face(i, system)[0]
                surface_pts.append(pts)
                surface_group.append(np.full(pts.shape[1], i))
                family = "surface"
            else:
                pts = self._face(i, system)[0] if p.kind == "pressure" else self._lines[i]
                fluid_pts.append(pts)
                family = "fluid"
            slices[i] = slice(count[family], count[family] + pts.shape[1])
            count[family] += pts.shape[1]
        if fluid_pts:
            pressure, fraction = system.interpolate(np.hstack(fluid_pts))
        if surface_pts:
            solid_pressure = surface_pressure(system, np.hstack(surface_pts), self.spacing,
                                              np.concatenate(surface_group))
        values = []
        for i, p in enumerate(self.probes):
            sl = slices[i]
            if p.kind in PRESSURE_KINDS:
                raw = pressure[sl] if p.kind == "pressure" else solid_pressure[sl]
                values.append(float(np.dot(self._face(i, system)[1], raw)))
            elif p.kind in ("front_tip", "runup"):
                level = tip_fraction(self.spacing, self.dim, system.params.h / self.spacing)
                tip = _tip_crossing(self._line_z[i], fraction[sl], level)
                values.append(tip - self.still_water_m if p.kind == "runup"
                              else tip - self.tank_lower[0])
            else:
                axis = self.vertical if p.kind == "height" else 0
                values.append(_last_crossing(self._line_z[i], fraction[sl])
                              - self.tank_lower[axis])
        for i in self._filtered:
            values.append(float(self._filters[i].push(system.time, values[i])))
        return values

    def get_state(self) -> dict[str, np.ndarray]:
        """The filters' sample histories and the wall normals found so far (checkpoint arrays)."""
        out = {}
        for i, f in self._filters.items():
            out.update({f"{self.probes[i].name}.filter_{k}": a for k, a in f.get_state().items()})
        for i, n in self._normals.items():
            out[f"{self.probes[i].name}.normal"] = n.copy()
        return out

    def set_state(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore ``get_state`` (missing entries leave a filter empty)."""
        for i, f in self._filters.items():
            name = self.probes[i].name
            if f"{name}.filter_time" in arrays:
                f.set_state({"time": arrays[f"{name}.filter_time"],
                             "value": arrays[f"{name}.filter_value"]})
        for i, p in enumerate(self.probes):
            if f"{p.name}.normal" in arrays:
                self._normals[i] = np.array(arrays[f"{p.name}.normal"], dtype=np.float64)
                self._faces.pop(i, None)


def surface_pressure(system: FluidSystem, points: np.ndarray, spacing: float,
                     group: np.ndarray | None = None) -> np.ndarray:
    """Pressure of the solid particles nearest each point [Pa] (see the module docstring).

    Args:
        system: a fluid or coupled system after at least one step (solid pressures current).
        points: (3, m) probe points on solid surfaces [m].
        spacing: particle spacing dx [m].
        group: (m,) labels of points close together (one sensor face): the solid particles near
            each group's bounding box are found once (the values do not depend on the grouping).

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
    group = np.arange(points.shape[1]) if group is None else np.asarray(group)
    margin = 2.5 * spacing
    out = np.empty(points.shape[1])
    for label in np.unique(group):
        members = np.flatnonzero(group == label)
        pts = points[:, members]
        lo, hi = pts.min(axis=1), pts.max(axis=1)
        d_all = _min_image(position - (0.5 * (lo + hi))[:, None], grid)
        candidates = np.flatnonzero(np.all(np.abs(d_all) <= (0.5 * (hi - lo) + margin)[:, None],
                                           axis=0))
        # the box holds every particle within the margin of its points; a point farther than
        # that from the surface takes the whole set
        far = np.ones(members.size, dtype=bool)
        if candidates.size:
            out[members], nearest = _nearest_mean(position[:, candidates], pressure[candidates],
                                                  pts, spacing, grid)
            far = nearest + 0.5 * spacing > margin
        if far.any():
            out[members[far]] = _nearest_mean(position, pressure, pts[:, far], spacing, grid)[0]
    return out


def _nearest_mean(position: np.ndarray, pressure: np.ndarray, points: np.ndarray,
                  spacing: float, grid) -> tuple[np.ndarray, np.ndarray]:
    """Wendland-weighted pressure of the particles within d_min + dx/2 of each point.

    Args:
        position: (3, n) particle centres [m].
        pressure: (n,) particle pressures [Pa].
        points: (3, m) query points [m].
        spacing: particle spacing dx [m].
        grid: the cell grid (periodic axes: minimum image).

    Returns:
        (m,) pressures [Pa] and (m,) distances d_min of the nearest particle [m].
    """
    d = position[:, None, :] - points[:, :, None]
    for k in range(3):  # minimum image on periodic axes
        if grid.periodic[k]:
            d[k] -= grid.box_len[k] * np.round(d[k] / grid.box_len[k])
    r = np.sqrt(np.einsum("kij,kij->ij", d, d))
    nearest = r.min(axis=1)
    q = np.minimum(r / (2.0 * spacing), 1.0)
    w = np.where(r <= nearest[:, None] + 0.5 * spacing, (1.0 - q) ** 4 * (1.0 + 4.0 * q), 0.0)
    return (w @ pressure) / w.sum(axis=1), nearest


def _min_image(d: np.ndarray, grid) -> np.ndarray:
    """(3, n) separations wrapped to the minimum image on the grid's periodic axes."""
    for k in range(3):
        if grid.periodic[k]:
            d[k] -= grid.box_len[k] * np.round(d[k] / grid.box_len[k])
    return d


def tip_fraction(spacing: float, dim: int, smoothing_ratio: float = 1.5) -> float:
    """f_tip = dx^d W(dx/2): the volume fraction one particle gives half a spacing away [-].

    Args:
        spacing: particle spacing dx [m].
        dim: 2 or 3.
        smoothing_ratio: h/dx of the kernel the fraction is interpolated with.
    """
    h = smoothing_ratio * spacing
    norm = kernel_math.wendland_c2_norm(dim, h)
    return float(spacing ** dim * kernel_math.wendland_c2(0.5 * spacing, h, norm))


def _crossing(s: np.ndarray, fraction: np.ndarray, k: int, level: float) -> float:
    """Coordinate past sample k (fraction >= level) where the line falls to ``level``."""
    sk = s[k]
    if k + 1 < s.size and fraction[k] != fraction[k + 1]:  # linear interpolation of the crossing
        sk += (fraction[k] - level) / (fraction[k] - fraction[k + 1]) * (s[k + 1] - s[k])
    return float(sk)


def _last_crossing(s: np.ndarray, fraction: np.ndarray) -> float:
    """Largest coordinate along a sample line where the volume fraction is still >= 1/2."""
    wet = np.nonzero(fraction >= 0.5)[0]
    if wet.size == 0:
        return float(s[0] - 0.25 * (s[1] - s[0])) if s.size > 1 else 0.0
    return _crossing(s, fraction, int(wet[-1]), 0.5)


def _tip_crossing(s: np.ndarray, fraction: np.ndarray, level: float) -> float:
    """End of the run with fraction >= ``level`` that holds the last point >= 1/2 (the tip).

    With no point >= 1/2 the run starts at the first point >= ``level``; a line with none is dry
    (the same value as ``_last_crossing``).
    """
    half = np.nonzero(fraction >= 0.5)[0]
    wet = np.nonzero(fraction >= level)[0]
    if wet.size == 0:
        return float(s[0] - 0.25 * (s[1] - s[0])) if s.size > 1 else 0.0
    k = int(half[-1]) if half.size else int(wet[0])
    dry = np.nonzero(fraction[k:] < level)[0]
    end = k + int(dry[0]) - 1 if dry.size else s.size - 1
    return _crossing(s, fraction, end, level)


def write_runup_summary(scn: Scenario, out_dir) -> dict | None:
    """``runup.json``: ``max_runup_m`` = max_t R - R(t = 0) of each runup probe, and its time.

    Returns the summary, or None when the scenario has no runup probe.
    """
    names = [p.name for p in scn.probe if p.kind == "runup"]
    path = Path(out_dir) / "probes.csv"
    if not names or not path.exists():
        return None
    rows = np.array(ProbeLog.read(path), dtype=np.float64)
    if rows.size == 0:
        return None
    with path.open() as f:
        columns = f.readline().strip().split(",")
    out = {"probes": {}}
    for name in names:
        col = rows[:, columns.index(name)]
        k = int(np.argmax(col))
        out["probes"][name] = {"max_runup_m": float(col[k] - col[0]), "time_s": float(rows[k, 0]),
                               "max_reading_m": float(col[k]), "initial_m": float(col[0])}
    out["max_runup_m"] = max(v["max_runup_m"] for v in out["probes"].values())
    atomic_write_json(Path(out_dir) / "runup.json", out)
    return out
