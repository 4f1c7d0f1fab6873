"""Debris impacts: DEM contact history per struck body -> list of impacts -> FEM check.

Secondary failure (DESIGN.md section 6): a structure struck by a fragment or a drifting body
takes the DEM contact forces on it as a load in its own failure check.

``ImpactRecorder.sample(dem, time)`` runs once per fluid step. For every struck body it splits
the DEM contact force by striker: each sphere of the struck body carries the force of its
contacts with other bodies' spheres (``contact_force - wall_force``); its current contact
partners (the tangential-history lists of the DEM, partner sphere ids) name the striking body
through ``body_id``. A sphere touched by two bodies at once shares its force between them in
proportion to the overlaps (the spring part of the linear law). One (striker, struck) pair in
contact is an *episode*: from the first sample with a force to the first sample without one.
The samples give the force history (vector, total over the pair's sphere contacts), the force
centroid of the contact points (midway through each overlap), the number of sphere pairs and of
struck spheres. When an episode ends it becomes an :class:`Impact`:

- time of the peak |F|, striker, struck, the peak force vector and magnitude [N];
- impulse, the integral of F over the contact (trapezoidal over the samples and the zero
  samples that bracket them) [N s], and the duration: each end midway between the last sample
  without and the first with a force [s]; the pulse duration pi I / (2 F_peak), that of the
  half-sine of the same peak and impulse (shorter than the contact when a spike at the touch
  is followed by a long push) [s];
- the contact point and the force in the struck body's frame (its pose at t = 0), the patch
  radius dx sqrt(n_s / pi) (a disc of the area of the n_s struck sphere cells of size dx = the
  sphere diameter), the approach speed (relative velocity of the two bodies at the contact point
  one sample before the contact, along the peak force) and the masses (a fixed body: None).

The history is sampled at the fluid step (about 1/40 of a house-house contact in house-drift;
a half-sine sampled 40 times peaks within 0.1 % of its top). Where the DEM's running sub-step
maximum of the struck body's whole contact force (``body_contact_peak_run``) rises during an
episode, its value is kept as ``dem_substep_peak_n`` (the peak between samples, all strikers
together); else None.

``StructureCheck.check(impact)`` is the FEM check: the peak force as a
``fem_stage.impact_check.PatchLoad`` at the contact point, quasi-static, on top of the self-weight,
with the first period of the struck structure T1 (Rayleigh) and the dynamic amplification of the
recorded history on an oscillator of period T1 (``fem_stage.impact_math.sdof_peak_response``).
The quasi-static check is justified when the contact lasts long against T1 (a half-sine pulse
of t_c >= 5 T1 is amplified by at most 1.10); as a recorded history is not a half-sine (a spike
at the touch, then a push), the check reports t_c / T1 and the pulse's t_p / T1, and calls the
quasi-static check justified where the amplification of the recorded history is at most
``QUASI_STATIC_AMPLIFICATION`` = 1.10; the amplified utilisation is reported beside it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

#: Largest dynamic amplification for which the quasi-static check is called justified (that of a
#: half-sine pulse of 5 first periods, Chopra 2012 section 4.8).
QUASI_STATIC_AMPLIFICATION = 1.10


def _rotation(q: np.ndarray) -> np.ndarray:
    from dem_stage.system import quaternion_to_matrix

    return quaternion_to_matrix(q)


def split_by_striker(dem, body: int, part=None) -> dict[Any, dict[str, Any]]:
    """Contact force on DEM body ``body`` from each other body, from the last DEM evaluation.

    Args:
        dem: a ``DemSystem``.
        body: the struck body's index.
        part: optional (n_spheres,) int label of each sphere's part of its body (the fragments
            of a broken QDEM body); the strikers are then ``(body index, part)`` pairs.

    Returns:
        striker body index (or ``(body, part)``) -> ``force`` (3,) [N] on the struck body,
        ``point`` (3,) force centroid of the contact points [m], ``pairs`` (sphere pairs in contact), ``spheres`` (struck
        spheres in contact), ``sphere_diameter`` [m], ``relative_velocity`` (3,) mean velocity of
        the striker's contact spheres relative to the struck ones [m/s]. Empty if none.
    """
    # one row per (struck sphere, partner of another body), compacted on the device on a GPU
    c = dem.struck_contacts(body)
    s, p = c["sphere"], c["partner"]
    if s.size == 0:
        return {}
    spheres, rows = np.unique(s, return_inverse=True)  # rows: the struck sphere of each pair
    d = c["partner_position"] - c["position"]
    dist = np.linalg.norm(d, axis=1)
    overlap = np.maximum(c["radius"] + c["partner_radius"] - dist, 0.0)
    unit = d / np.maximum(dist, 1e-300)[:, None]
    point = c["position"] + (c["radius"] - 0.5 * overlap)[:, None] * unit
    striker = dem.host("body_id")[p]
    piece = np.full(p.size, -1, np.int64) if part is None else np.asarray(part)[p]
    # each struck sphere's force shared among its pairs by overlap (equal shares if none)
    weight = np.where(overlap > 0, overlap, 1e-300)
    total = np.bincount(rows, weights=weight, minlength=spheres.size)
    share = weight / total[rows]
    pair_force = c["force"] * share[:, None]
    out = {}
    for b, k in sorted(set(zip(striker.tolist(), piece.tolist(), strict=True))):
        sel = (striker == b) & (piece == k)
        f = pair_force[sel].sum(axis=0)
        mag = np.linalg.norm(pair_force[sel], axis=1)
        w = mag if mag.sum() > 0 else np.ones(mag.size)
        out[int(b) if part is None else (int(b), int(k))] = {
            "force": f,
            "point": (w[:, None] * point[sel]).sum(axis=0) / w.sum(),
            "pairs": int(sel.sum()),
            "spheres": int(np.unique(rows[sel]).size),
            "sphere_diameter": float(2.0 * c["radius"][sel].mean()),
            "relative_velocity": (c["partner_velocity"][sel] - c["velocity"][sel]).mean(axis=0),
        }
    return out


@dataclasses.dataclass
class Impact:
    """One contact episode of a striker on a struck body (see the module docstring).

    Vectors are in the flume frame unless named ``*_body_m`` / ``*_body_n`` (struck body's frame
    at t = 0); masses are None for a fixed body. ``striker_part``: the part of a split striker
    (a fragment of a broken body) when the recorder was given ``parts``, else None.
    """

    striker: str
    struck: str
    time_s: float
    start_s: float
    end_s: float
    duration_s: float
    pulse_duration_s: float
    peak_force_n: list[float]
    peak_force_magnitude_n: float
    dem_substep_peak_n: float | None
    impulse_n_s: list[float]
    impulse_magnitude_n_s: float
    contact_point_m: list[float]
    contact_point_body_m: list[float]
    peak_force_body_n: list[float]
    patch_radius_m: float
    pairs_at_peak: int
    spheres_at_peak: int
    approach_speed_m_s: float
    striker_mass_kg: float | None
    struck_mass_kg: float | None
    samples: int
    history_time_s: list[float]
    history_force_n: list[float]
    history_pairs: list[int] = dataclasses.field(default_factory=list)
    check: dict[str, Any] | None = None
    striker_part: dict[str, Any] | None = None

    @property
    def effective_mass_kg(self) -> float | None:
        """m1 m2 / (m1 + m2) of two free bodies, the striker's mass on a fixed one [kg]."""
        m1, m2 = self.striker_mass_kg, self.struck_mass_kg
        if m1 is None:
            return None
        return m1 if m2 is None else m1 * m2 / (m1 + m2)

    def to_json(self, history: bool = False) -> dict[str, Any]:
        """JSON-able dict (the force history only with ``history``)."""
        out = dataclasses.asdict(self)
        out["effective_mass_kg"] = self.effective_mass_kg
        if not history:
            del out["history_time_s"], out["history_force_n"], out["history_pairs"]
        return out


class ImpactRecorder:
    """Contact episodes on the struck bodies of a DEM, closed into :class:`Impact` records."""

    def __init__(self, dem, struck: list[str], time: float, parts=None) -> None:
        """Follow the DEM bodies named ``struck`` (their pose now is their body frame).

        ``parts``: optional callable ``dem -> (labels (n_spheres,) int, parts {(body, label):
        dict})`` that splits strikers into parts (the fragments of a broken body: the label a
        stable id, the dict a JSON-able description, kept in ``Impact.striker_part`` as it was
        when the contact began); sampled with every step.
        """
        self.struck = list(struck)
        self.parts = parts
        dem.finalize()
        names = list(dem.body_names)
        missing = [n for n in self.struck if n not in names]
        if missing:
            raise KeyError(f"impact recorder: no DEM body named {missing[0]!r}")
        position, quaternion = dem.host("body_position"), dem.host("body_quaternion")
        self.start_pose = {n: (position[names.index(n)].copy(),
                               _rotation(quaternion[names.index(n)])) for n in self.struck}
        self.open: dict[str, dict[str, Any]] = {}  # "striker|struck" -> episode
        self.impacts: list[Impact] = []
        self._previous: dict[str, Any] | None = None
        self._last_time = time

    def _bodies(self, dem) -> dict[str, np.ndarray]:
        from dem_stage.backends.cpu import ELASTIC, FIXED

        motion = dem.host("body_motion")
        return {
            "position": np.array(dem.host("body_position"), copy=True),
            "quaternion": np.array(dem.host("body_quaternion"), copy=True),
            "velocity": np.array(dem.host("body_velocity"), copy=True),
            "omega": np.array(dem.host("body_omega"), copy=True),
            "mass": np.where((motion == FIXED) | (motion == ELASTIC), np.nan,
                             dem.host("body_mass")),
            "rigid": (motion != ELASTIC).astype(np.float64),
            "peak_run": np.array(dem.host("body_contact_peak_run")[:, 0], copy=True),
        }

    def sample(self, dem, time: float) -> list[Impact]:
        """Record the contacts on the struck bodies after a step; returns the impacts that ended."""
        names = list(dem.body_names)
        bodies = self._bodies(dem)
        previous = self._previous
        if previous is None or previous["mass"].shape != bodies["mass"].shape:
            previous = bodies  # the first sample, or a new DEM (a hand-over rebuilt it)
        total = dem.host("body_contact_force")
        rose = bodies["peak_run"] > previous["peak_run"]  # a new sub-step maximum in this step
        seen = set()
        labels, part_names = None, {}
        for struck in self.struck:
            b = names.index(struck)
            if not np.any(total[b] != 0.0):
                continue
            if self.parts is not None and labels is None:  # only when something touches
                labels, part_names = self.parts(dem)
            for key_s, c in split_by_striker(dem, b, labels).items():
                s, label = key_s if labels is not None else (key_s, -1)
                part = part_names.get((s, label))
                key = f"{names[s]}|{struck}" if part is None else f"{names[s]}/{label}|{struck}"
                seen.add(key)
                ep = self.open.get(key)
                if ep is None:
                    ep = self.open[key] = self._open(names[s], struck, s, b, c, previous, time)
                    ep["part"] = part
                ep["t"].append(time)
                ep["f"].append(c["force"].tolist())
                ep["x"].append(c["point"].tolist())
                ep["n"].append([c["pairs"], c["spheres"], c["sphere_diameter"]])
                ep["pose"].append([bodies["position"][b].tolist(),
                                   bodies["quaternion"][b].tolist()])
                if rose[b]:
                    ep["substep_peak"] = max(ep["substep_peak"] or 0.0,
                                             float(bodies["peak_run"][b]))
        ended = [self._close(key, time) for key in sorted(set(self.open) - seen)]
        self._previous = bodies
        self._last_time = time
        return ended

    def close_all(self) -> list[Impact]:
        """End every open episode at the last sample (the end of the run)."""
        return [self._close(key, None) for key in sorted(self.open)]

    def _open(self, striker, struck, s, b, c, previous, time) -> dict[str, Any]:
        """A new episode; the approach velocity from the bodies' state one sample before."""
        x = c["point"]

        def point_velocity(k):
            return previous["velocity"][k] + np.cross(previous["omega"][k],
                                                      x - previous["position"][k])

        rigid = previous["rigid"][s] > 0 and previous["rigid"][b] > 0
        rel = point_velocity(s) - point_velocity(b) if rigid else c["relative_velocity"]
        mass = previous["mass"]
        return {"striker": striker, "struck": struck, "t0": self._last_time, "t": [], "f": [],
                "x": [], "n": [], "pose": [], "relative_velocity": rel.tolist(),
                "substep_peak": None,
                "striker_mass": None if np.isnan(mass[s]) else float(mass[s]),
                "struck_mass": None if np.isnan(mass[b]) else float(mass[b])}

    def _close(self, key: str, time: float | None) -> Impact:
        ep = self.open.pop(key)
        t = np.array(ep["t"])
        f = np.array(ep["f"]).reshape(-1, 3)
        mag = np.linalg.norm(f, axis=1)
        k = int(np.argmax(mag))
        # bracketing zero samples: the force is linear between samples
        tt = np.concatenate([[ep["t0"]], t, [time if time is not None else t[-1]]])
        ff = np.vstack([np.zeros(3), f, np.zeros(3) if time is not None else f[-1:]])
        impulse = np.trapezoid(ff, tt, axis=0)
        start = 0.5 * (ep["t0"] + t[0]) if ep["t0"] < t[0] else t[0]
        end = 0.5 * (t[-1] + time) if time is not None else t[-1]
        pos, quat = ep["pose"][k]
        p0, r0 = self.start_pose[ep["struck"]]
        r = r0 @ _rotation(np.array(quat)).T  # now -> start orientation of the struck body
        x = np.array(ep["x"][k])
        pairs, spheres, diameter = ep["n"][k]
        direction = f[k] / max(mag[k], 1e-300)
        imp = Impact(
            striker=ep["striker"], struck=ep["struck"], time_s=float(t[k]), start_s=float(start),
            end_s=float(end), duration_s=float(end - start),
            pulse_duration_s=float(0.5 * math.pi * np.linalg.norm(impulse) / max(mag[k], 1e-300)),
            peak_force_n=f[k].tolist(),
            peak_force_magnitude_n=float(mag[k]), dem_substep_peak_n=ep["substep_peak"],
            impulse_n_s=impulse.tolist(),
            impulse_magnitude_n_s=float(np.linalg.norm(impulse)), contact_point_m=x.tolist(),
            contact_point_body_m=(r @ (x - np.array(pos)) + p0).tolist(),
            peak_force_body_n=(r @ f[k]).tolist(),
            patch_radius_m=float(diameter * math.sqrt(spheres / math.pi)),
            pairs_at_peak=int(pairs), spheres_at_peak=int(spheres),
            approach_speed_m_s=float(np.dot(ep["relative_velocity"], direction)),
            striker_mass_kg=ep["striker_mass"], struck_mass_kg=ep["struck_mass"],
            samples=int(t.size), history_time_s=tt.tolist(),
            history_force_n=np.linalg.norm(ff, axis=1).tolist(),
            history_pairs=[0, *(int(n[0]) for n in ep["n"]),
                           0 if time is not None else int(ep["n"][-1][0])],
            striker_part=ep.get("part"))
        self.impacts.append(imp)
        return imp

    def get_state(self) -> dict[str, Any]:
        """JSON-able state for a checkpoint (open episodes, impacts, the previous body state)."""
        prev = None if self._previous is None else {
            k: v.tolist() for k, v in self._previous.items()}
        return {"open": self.open, "impacts": [i.to_json(history=True) for i in self.impacts],
                "previous": prev, "last_time": self._last_time,
                "start_pose": {n: [p.tolist(), r.tolist()] for n, (p, r) in
                               self.start_pose.items()}}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore ``get_state``."""
        self.open = {k: dict(v) for k, v in state["open"].items()}
        fields = {f.name for f in dataclasses.fields(Impact)}
        self.impacts = [Impact(**{k: v for k, v in d.items() if k in fields})
                        for d in state["impacts"]]
        prev = state["previous"]
        self._previous = None if prev is None else {k: np.array(v, dtype=np.float64)
                                                    for k, v in prev.items()}
        self._last_time = float(state["last_time"])
        self.start_pose = {n: (np.array(p), np.array(r)) for n, (p, r) in
                           state["start_pose"].items()}


class StructureCheck:
    """The FEM of one struck structure and its quasi-static impact check.

    Args:
        smesh: ``fem_stage.mesh.StructureMesh`` of the structure.
        origin_m: where the mesh frame's origin lies in the struck body's frame (its pose at
            t = 0, flume coordinates) [m], shape (3,).
        material, support, options: as for ``fem_stage.solver.solve``.
        self_weight: add the structure's self-weight (baseline stress) to every impact.
    """

    def __init__(self, smesh, origin_m, *, material, support, options=None,
                 self_weight: bool = True) -> None:
        self.smesh = smesh
        self.origin = np.asarray(origin_m, dtype=np.float64)
        self.material, self.support, self.options = material, support, options
        self.self_weight = self_weight
        self._baseline = None
        self.volume_m3 = None

    def baseline(self):
        """Per-cell results under self-weight (computed once), or None without self-weight."""
        from fem_stage.impact_check import baseline_cells

        if self.self_weight and self._baseline is None:
            self._baseline = baseline_cells(self.smesh, self.material, self.support, self.options)
        return self._baseline

    def check(self, impact: Impact) -> dict[str, Any]:
        """FEM check of ``impact`` (JSON-able summary; per-cell arrays under ``cells``)."""
        from fem_stage.impact_check import PatchLoad, check_impact
        from fem_stage.impact_math import sdof_peak_response

        center = np.asarray(impact.contact_point_body_m) - self.origin
        patch = PatchLoad(tuple(impact.peak_force_body_n), tuple(center.tolist()),
                          max(impact.patch_radius_m, 1e-6),
                          name=f"impact {impact.striker} on {impact.struck}")

        def amplification(period: float) -> float:
            if not period > 0:
                return 1.0
            return sdof_peak_response(impact.history_time_s, impact.history_force_n, period)

        out = check_impact(self.smesh, patch, material=self.material, support=self.support,
                           options=self.options, baseline=self.baseline(),
                           amplification=amplification)
        period = out["first_period_s"]
        out["duration_over_period"] = impact.duration_s / period if period > 0 else math.inf
        out["pulse_over_period"] = impact.pulse_duration_s / period if period > 0 else math.inf
        out["quasi_static"] = bool(out["dynamic_amplification"] <= QUASI_STATIC_AMPLIFICATION)
        out["patch_center_m"] = center.tolist()
        return out
