"""The ``[[porous_zone]]`` tables of a scenario: stones below the fluid resolution (issue 19).

A porous zone is a region of the tank whose stones the SPH does not resolve; the fluid particles in
it feel the Darcy-Forchheimer drag of a bed of porosity n and stone diameter D
(``sph_core.porous`` states the model and its momentum equation). Shapes:

- ``box``: lower_m..upper_m.
- ``profile``: the box lower_m..upper_m (floor, lateral bounds) cut below a piecewise-linear top
  surface through (profile_x_m[j], lower_m[vertical] + profile_height_m[j]); x runs along the
  flow. A trapezoid is four vertices; a mound with berms eight.
- ``mound``: the cross-section of ``[structure.mound]`` (crest, slopes, berms;
  ``pipelines.mound.profile_vertices``) over the tank's width, from the tank floor; D defaults to
  the mound's median stone size. For a mound whose stones are too small for the particle spacing;
  a mound of DEM stones that the SPH resolves needs no zone (its pores are resolved).

Example (3-D)::

    [[porous_zone]]
    name = "core"
    shape = "profile"
    lower_m = [2.0, 0.0, 0.0]
    upper_m = [6.0, 1.0, 0.5]
    profile_x_m = [2.0, 3.5, 4.5, 6.0]
    profile_height_m = [0.0, 0.5, 0.5, 0.0]
    porosity = 0.4
    stone_diameter_m = 0.02
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from pipelines.config import meta
from pipelines.errors import ScenarioError
from sph_core.fluid_math import ERGUN_LINEAR, ERGUN_QUADRATIC, porous_drag_coefficients
from sph_core.porous import UNBOUNDED, PorousZone, PorousZones

SHAPES = ("box", "profile", "mound")


@dataclass(frozen=True)
class PorousZoneConfig:
    """``[[porous_zone]]``: Darcy-Forchheimer drag of unresolved stones (``sph_core.porous``)."""

    name: str = ""
    shape: str = field(default="box", metadata=meta(
        "box (lower_m..upper_m), profile (the box cut below a top surface over x) or mound (the "
        "cross-section of [structure.mound])", choices=SHAPES))
    lower_m: tuple[float, ...] = field(default=(), metadata=meta(
        "box/profile: lower corner [m] (profile: its vertical coordinate is the floor)"))
    upper_m: tuple[float, ...] = field(default=(), metadata=meta(
        "box/profile: upper corner [m] (profile: at or above the highest vertex)"))
    profile_x_m: tuple[float, ...] = field(default=(), metadata=meta(
        "profile: x of the top surface's vertices, non-decreasing, from lower_m[0] to upper_m[0]"))
    profile_height_m: tuple[float, ...] = field(default=(), metadata=meta(
        "profile: height of the top surface above lower_m's floor at profile_x_m [m]"))
    porosity: float = field(default=0.4, metadata=meta(
        "porosity n [-] (rubble 0.35-0.45)", gt=0.0, lt=1.0))
    stone_diameter_m: float = field(default=0.0, metadata=meta(
        "stone diameter D [m] (Ergun: the grain diameter; van Gent: D_n50); mound: 0 = the "
        "mound's median size", gt=0.0))
    linear_coefficient: float = field(default=ERGUN_LINEAR, metadata=meta(
        "A of Ergun's laminar term (150; van Gent 1995 alpha about 1000) [-]", ge=0.0))
    quadratic_coefficient: float = field(default=ERGUN_QUADRATIC, metadata=meta(
        "B of Ergun's turbulent term (1.75; van Gent 1995 beta about 1.1) [-]", ge=0.0))


def _mound_geometry(scn: Any, key: str):
    """(lower, upper, vertices, median D) of a ``mound`` zone from ``[structure.mound]``."""
    from pipelines.mound import profile_vertices, resolve_crest_x

    st = scn.structure
    cfg = st.mound if st is not None else None
    if cfg is None:
        raise ScenarioError(f"{key}.shape': 'mound' expects a [structure.mound] table")
    d = scn.dimension
    v = d - 1
    floor = scn.tank.lower_m[v]
    ver = profile_vertices(cfg, resolve_crest_x(cfg, st))
    lower = list(scn.tank.lower_m)
    upper = list(scn.tank.upper_m)
    lower[0], upper[0] = float(ver[0, 0]), float(ver[-1, 0])
    upper[v] = floor + float(ver[:, 1].max())
    vertices = [(float(x), floor + float(z)) for x, z in ver]
    d_lo, d_hi = cfg.size_range
    median = cfg.d50_m if cfg.gradation == "lognormal" else 0.5 * (d_lo + d_hi)
    return lower, upper, vertices, median


def _geometry(scn: Any, zone: PorousZoneConfig, key: str):
    """(lower, upper, top-surface vertices, D) of a zone, checked; ``key`` starts the messages."""
    d = scn.dimension
    v = d - 1
    if zone.shape == "mound":
        lower, upper, vertices, median = _mound_geometry(scn, key)
        return lower, upper, vertices, zone.stone_diameter_m or median
    for name, vec in (("lower_m", zone.lower_m), ("upper_m", zone.upper_m)):
        if len(vec) != d:
            raise ScenarioError(f"{key}.{name}': expected {d} numbers, got {len(vec)}")
    lower, upper = list(zone.lower_m), list(zone.upper_m)
    for k in range(d):
        if upper[k] <= lower[k]:
            raise ScenarioError(f"{key}.upper_m': expected every bound above lower_m, got "
                                f"{upper} over {lower}")
    vertices = []
    if zone.shape == "profile":
        xs, hs = zone.profile_x_m, zone.profile_height_m
        if len(xs) < 2 or len(xs) != len(hs):
            raise ScenarioError(f"{key}.profile_x_m': expected at least 2 vertices and as many "
                                f"profile_height_m, got {len(xs)} and {len(hs)}")
        if any(b < a for a, b in zip(xs, xs[1:], strict=False)) or xs[-1] <= xs[0]:
            raise ScenarioError(f"{key}.profile_x_m': expected non-decreasing x, got {list(xs)}")
        if xs[0] < lower[0] - 1e-9 or xs[-1] > upper[0] + 1e-9:
            raise ScenarioError(f"{key}.profile_x_m': expected within lower_m[0]..upper_m[0] = "
                                f"{lower[0]}..{upper[0]}, got {xs[0]}..{xs[-1]}")
        if min(hs) < 0 or lower[v] + max(hs) > upper[v] + 1e-9:
            raise ScenarioError(f"{key}.profile_height_m': expected heights from 0 up to "
                                f"upper_m - lower_m = {upper[v] - lower[v]:.6g} m, got {list(hs)}")
        vertices = [(float(x), lower[v] + float(z)) for x, z in zip(xs, hs, strict=True)]
    elif zone.profile_x_m or zone.profile_height_m:
        raise ScenarioError(f"{key}.profile_x_m': a box zone expects no profile (shape = "
                            "\"profile\" cuts the box below it)")
    if zone.stone_diameter_m <= 0:
        raise ScenarioError(f"{key}.stone_diameter_m': expected a stone diameter > 0 m")
    return lower, upper, vertices, zone.stone_diameter_m


def validate_porous_zones(scn: Any, source: str) -> None:
    """Every ``[[porous_zone]]`` well formed and inside the tank (before anything is built)."""
    lo, hi = scn.tank.lower_m, scn.tank.upper_m
    names = set()
    for i, zone in enumerate(scn.porous_zone):
        key = f"{source}: key 'porous_zone[{i}]"
        lower, upper, _, _ = _geometry(scn, zone, key)
        for k in range(scn.dimension):
            if lower[k] < lo[k] - 1e-9 or upper[k] > hi[k] + 1e-9:
                raise ScenarioError(f"{key}': the zone {lower}..{upper} expected inside the tank "
                                    f"{list(lo)}..{list(hi)}")
        if zone.name and zone.name in names:
            raise ScenarioError(f"{key}.name': '{zone.name}' is used twice")
        names.add(zone.name)


def porous_zones(scn: Any) -> PorousZones | None:
    """The scenario's porous zones with their Ergun/van Gent coefficients; None without any."""
    if not scn.porous_zone:
        return None
    d = scn.dimension
    nu = scn.sph.kinematic_viscosity_m2_s
    zones = []
    for i, zone in enumerate(scn.porous_zone):
        lower, upper, vertices, diameter = _geometry(scn, zone, f"porous_zone[{i}]")
        a, b = porous_drag_coefficients(zone.porosity, diameter, nu, zone.linear_coefficient,
                                        zone.quadratic_coefficient)
        lo3 = [-UNBOUNDED] * 3
        hi3 = [UNBOUNDED] * 3
        lo3[:d], hi3[:d] = lower, upper
        if scn.tank.periodic:  # a zone spanning a periodic axis spans all of it
            for k in range(d):
                if scn.tank.periodic[k]:
                    if lo3[k] <= scn.tank.lower_m[k] + 1e-9:
                        lo3[k] = -UNBOUNDED
                    if hi3[k] >= scn.tank.upper_m[k] - 1e-9:
                        hi3[k] = UNBOUNDED
        zones.append(PorousZone(tuple(lo3), tuple(hi3), a, b, tuple(vertices),
                                zone.name or f"porous_zone[{i}]"))
    return PorousZones(zones, d)
