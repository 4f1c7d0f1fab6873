"""Scenario schema: frozen dataclasses validated from TOML (DESIGN.md section 7).

A scenario is a built-in name (``pipelines/scenarios/<name>.toml``) or a path to a TOML file of the
same form. Every field has one default; units are in the names. Geometry is given per case: a tank
(walls of solid particles), fluid blocks, fixed obstacle boxes and probes. A ``[dam_break]`` table
derives tank and water column from the Martin & Moyce (1952) column width and height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from pipelines.beach import BeachConfig
from pipelines.bodies import BodyConfig, CouplingConfig, validate_bodies
from pipelines.config import apply_overrides, from_dict, meta, read_toml
from pipelines.damage_config import (
    FemCheckConfig,
    StructureConfig,
    TsunamiConfig,
    apply_damage_tables,
    validate_damage,
)
from pipelines.errors import ScenarioError
from pipelines.fluid_tables import SphConfig, TankConfig
from pipelines.impacts import ImpactConfig, validate_impact
from pipelines.porous_tables import PorousZoneConfig, validate_porous_zones

SCENARIO_DIR = Path(__file__).parent / "scenarios"


@dataclass(frozen=True)
class Block:
    """An axis-aligned box [lower_m, upper_m] (a fluid block or a fixed obstacle)."""

    lower_m: tuple[float, ...] = ()
    upper_m: tuple[float, ...] = ()
    name: str = ""


@dataclass(frozen=True)
class Probe:
    """A probe of a kind in ``choices`` below (``pipelines.probes``).

    ``pressure`` at a point, ``height`` of water at a gauge, surge ``front`` (the half-fraction
    line) and its ``front_tip`` (the foremost wet point on the floor), ``runup`` (the highest wet
    point on the ``[beach]`` above the still-water level), or ``surface``
    pressure of the solid particles nearest a point on a body/obstacle surface. The two pressure
    kinds can average over a sensor face (``sensor_diameter_m``) and add a moving-average column
    (``sensor_window_s``).
    """

    name: str = ""
    kind: str = field(
        default="pressure",
        metadata=meta("probe kind", choices=("pressure", "height", "front", "front_tip",
                                               "runup", "surface")),
    )
    position_m: tuple[float, ...] = ()
    sensor_diameter_m: float = field(default=0.0, metadata=meta(
        "pressure/surface: diameter of the sensor face the pressure is averaged over [m] (a disc "
        "normal to the wall in 3-D, a segment along it in 2-D); 0 = the point", ge=0))
    sensor_window_s: float = field(default=0.0, metadata=meta(
        "pressure/surface: causal moving-average window of the column <name>_filtered [s]; "
        "0 = no filtered column", ge=0))
    sensor_normal: tuple[float, ...] = field(default=(), metadata=meta(
        "outward normal of the sensor face; empty = the axis of the wall the point is on"))


@dataclass(frozen=True)
class TimeConfig:
    """Simulated time span and output cadence."""

    t_end_s: float = field(default=1.0, metadata=meta("end time [s]", gt=0))
    output_interval_s: float = field(default=0.05, metadata=meta("particle snapshots [s]", gt=0))
    probe_interval_s: float = field(default=0.002, metadata=meta("probe sampling [s]", gt=0))
    checkpoint_interval_s: float = field(default=0.1, metadata=meta("checkpoints [s]", gt=0))


@dataclass(frozen=True)
class DamBreakConfig:
    """Martin & Moyce (1952) column: width a, height n^2 a, dry floor up to tank_length_widths a."""

    column_width_m: float = field(default=0.146, metadata=meta("column width a [m]", gt=0))
    column_height_m: float = field(default=0.0, metadata=meta("column height [m]; 0 = a", ge=0))
    tank_length_widths: float = field(default=6.0, metadata=meta("tank length / a", ge=5.5))

    @property
    def height(self) -> float:
        """Column height [m]."""
        return self.column_height_m or self.column_width_m


@dataclass(frozen=True)
class Scenario:
    """A complete run definition."""

    name: str = ""
    description: str = ""
    dimension: int = field(default=2, metadata=meta("2 or 3", ge=2, le=3))
    sph: SphConfig = SphConfig()
    tank: TankConfig = TankConfig()
    time: TimeConfig = TimeConfig()
    fluid: list[Block] = ()  # type: ignore[assignment]
    obstacle: list[Block] = ()  # type: ignore[assignment]
    probe: list[Probe] = ()  # type: ignore[assignment]
    dam_break: DamBreakConfig | None = None
    body: list[BodyConfig] = ()  # type: ignore[assignment]  # SPH-DEM bodies (pipelines.bodies)
    coupling: CouplingConfig | None = None
    tsunami: TsunamiConfig | None = None  # damage cases (pipelines.damage_config)
    structure: StructureConfig | None = None
    fem: FemCheckConfig | None = None
    impact: ImpactConfig | None = None  # FEM checks of struck structures (pipelines.impacts)
    porous_zone: list[PorousZoneConfig] = ()  # type: ignore[assignment]  # pipelines.porous_tables
    beach: BeachConfig | None = None  # a plane beach of solid particles (pipelines.beach)

    def validate(self, source: str) -> None:
        """Geometry checks that need the whole scenario; errors name file, key and expectation."""
        d = self.dimension
        tank = self.tank
        for key, vec in (("tank.lower_m", tank.lower_m), ("tank.upper_m", tank.upper_m)):
            if len(vec) != d:
                raise ScenarioError(f"{source}: key '{key}': expected {d} numbers, got {len(vec)}")
        if tank.periodic and len(tank.periodic) != d:
            raise ScenarioError(f"{source}: key 'tank.periodic': expected {d} booleans")
        faces = [f"{'xyz'[k]}_{side}" for k in range(d) for side in ("min", "max")]
        for face in tank.symmetry:
            if face not in faces or tank.symmetry.count(face) > 1:
                raise ScenarioError(f"{source}: key 'tank.symmetry': expected distinct faces "
                                    f"among {', '.join(faces)}, got {face!r}")
            if tank.periodic and tank.periodic["xyz".index(face[0])]:
                raise ScenarioError(f"{source}: key 'tank.symmetry': face {face!r} is on a "
                                    "periodic axis (key 'tank.periodic')")
        if tank.symmetry and "free" in [b.motion for b in self.body]:
            raise ScenarioError(f"{source}: key 'tank.symmetry': symmetry planes need bodies that "
                                "do not move freely (a free body is not mirrored); expected no "
                                "[[body]] with motion = \"free\"")
        for k in range(d):
            if tank.upper_m[k] <= tank.lower_m[k]:
                raise ScenarioError(
                    f"{source}: key 'tank.upper_m': expected every upper bound above lower bound"
                )
        for table, blocks in (("fluid", self.fluid), ("obstacle", self.obstacle)):
            for i, b in enumerate(blocks):
                for key, vec in (("lower_m", b.lower_m), ("upper_m", b.upper_m)):
                    if len(vec) != d:
                        raise ScenarioError(
                            f"{source}: key '{table}[{i}].{key}': expected {d} numbers"
                        )
                for k in range(d):
                    if b.upper_m[k] <= b.lower_m[k]:
                        raise ScenarioError(
                            f"{source}: key '{table}[{i}].upper_m': expected above lower_m"
                        )
                    eps = 1e-9
                    if b.lower_m[k] < tank.lower_m[k] - eps or b.upper_m[k] > tank.upper_m[k] + eps:
                        raise ScenarioError(
                            f"{source}: key '{table}[{i}]': box "
                            f"{list(b.lower_m)}..{list(b.upper_m)}"
                            f" expected inside the tank {list(tank.lower_m)}..{list(tank.upper_m)}"
                        )
        validate_bodies(self, source)
        validate_damage(self, source)
        validate_impact(self, source)
        validate_porous_zones(self, source)
        if not self.fluid:
            raise ScenarioError(f"{source}: expected at least one [[fluid]] block")
        if self.beach is not None:
            if d != 2:
                raise ScenarioError(f"{source}: key 'beach': expected a 2-D scenario "
                                    f"(dimension = 2), got dimension = {d}")
            if not tank.lower_m[0] < self.beach.toe_x_m < tank.upper_m[0]:
                raise ScenarioError(f"{source}: key 'beach.toe_x_m': {self.beach.toe_x_m} m "
                                    f"expected inside the tank x range {tank.lower_m[0]}.."
                                    f"{tank.upper_m[0]} m")
        names = set()
        for i, pr in enumerate(self.probe):
            if not pr.name:
                raise ScenarioError(f"{source}: key 'probe[{i}].name': expected a name")
            if pr.name in names or pr.name == "time_s":
                raise ScenarioError(f"{source}: key 'probe[{i}].name': '{pr.name}' is used twice")
            names.add(pr.name)
            want = {"pressure": d, "surface": d, "height": d - 1, "front": 0,
                    "front_tip": 0, "runup": 0}[pr.kind]
            if pr.kind == "runup" and self.beach is None:
                raise ScenarioError(f"{source}: key 'probe[{i}].kind': a runup probe reads the "
                                    "highest wet point on a slope; expected a [beach] table")
            if len(pr.position_m) != want:
                raise ScenarioError(
                    f"{source}: key 'probe[{i}].position_m': a {pr.kind} probe expects {want}"
                    f" coordinates, got {len(pr.position_m)}"
                )
            sensor = pr.sensor_diameter_m or pr.sensor_window_s or pr.sensor_normal
            if sensor and pr.kind not in ("pressure", "surface"):
                raise ScenarioError(f"{source}: key 'probe[{i}]': sensor_diameter_m, "
                                    "sensor_window_s and sensor_normal expected only on a "
                                    f"pressure or surface probe, not a {pr.kind} probe")
            if pr.sensor_normal and (len(pr.sensor_normal) != d
                                     or not any(pr.sensor_normal)):
                raise ScenarioError(f"{source}: key 'probe[{i}].sensor_normal': expected {d} "
                                    "numbers, not all 0")
            if 0 < pr.sensor_window_s <= self.time.probe_interval_s:
                raise ScenarioError(
                    f"{source}: key 'probe[{i}].sensor_window_s': {pr.sensor_window_s} s expected "
                    f"longer than time.probe_interval_s = {self.time.probe_interval_s} s (the "
                    "filter averages the probe samples)")
            for k, x in enumerate(pr.position_m):
                if not tank.lower_m[k] - 1e-9 <= x <= tank.upper_m[k] + 1e-9:
                    raise ScenarioError(
                        f"{source}: key 'probe[{i}].position_m': {list(pr.position_m)} expected"
                        " inside the tank"
                    )

    @property
    def vertical_axis(self) -> int:
        """Index of the vertical axis (y in 2-D, z in 3-D)."""
        return self.dimension - 1

    def water_depth(self) -> float:
        """Largest height of a fluid block above the tank floor [m]."""
        v = self.vertical_axis
        return max(b.upper_m[v] for b in self.fluid) - self.tank.lower_m[v]

    def expected_max_speed(self) -> float:
        """v_max used for the sound speed: given, or sqrt(2 g H) of the deepest water [m/s]."""
        s = self.sph
        return s.expected_max_speed_m_s or math.sqrt(2.0 * s.gravity_m_s2 * self.water_depth())


def _apply_dam_break(data: dict[str, Any], source: str) -> dict[str, Any]:
    """Fill tank, fluid and the front probe from the [dam_break] table (Martin & Moyce column)."""
    db = from_dict(DamBreakConfig, data.get("dam_break", {}), source, "dam_break")
    a, hgt = db.column_width_m, db.height
    out = dict(data)
    tank = dict(out.get("tank", {}))
    tank.setdefault("lower_m", [0.0, 0.0])
    tank.setdefault("upper_m", [db.tank_length_widths * a, 1.25 * hgt])
    out["tank"] = tank
    out["fluid"] = [{"lower_m": [0.0, 0.0], "upper_m": [a, hgt], "name": "column"}]
    probes = list(out.get("probe", []))
    if not any(p.get("kind") == "front" for p in probes):
        probes.append({"name": "front", "kind": "front"})
    if not any(p.get("kind") == "front_tip" for p in probes):
        probes.append({"name": "front_tip", "kind": "front_tip"})
    out["probe"] = probes
    return out


def resolve_path(name_or_path: str) -> Path:
    """Built-in scenario name -> its file; otherwise a path to a user's TOML file."""
    builtin = SCENARIO_DIR / f"{name_or_path}.toml"
    if builtin.is_file():
        return builtin
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    raise ScenarioError(
        f"scenario '{name_or_path}': not a built-in ({', '.join(builtin_names())}) and no such file"
    )


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load_raw(name_or_path: str, overrides: list[str] | None = None) -> tuple[dict, str]:
    """The scenario's TOML data with ``--set`` overrides applied, and its source name."""
    path = resolve_path(name_or_path)
    data = read_toml(path)
    data = apply_overrides(data, overrides or [], str(path))
    return data, str(path)


def load_scenario(name_or_path: str, overrides: list[str] | None = None) -> Scenario:
    """Load, override and validate a scenario."""
    data, source = load_raw(name_or_path, overrides)
    data.setdefault("name", Path(source).stem)
    if "dam_break" in data:
        data = _apply_dam_break(data, source)
    if "tsunami" in data or "structure" in data:
        data = apply_damage_tables(data, source)
    return from_dict(Scenario, data, source)


def with_time(scn: Scenario, t_end_s: float | None) -> Scenario:
    """A copy with another end time."""
    if t_end_s is None:
        return scn
    if t_end_s <= 0:
        raise ScenarioError(f"--t-end: expected > 0, got {t_end_s}")
    return replace(scn, time=replace(scn.time, t_end_s=t_end_s))
