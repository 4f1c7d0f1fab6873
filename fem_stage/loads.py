"""Design pressure loads on the structure faces, as piecewise-linear profiles.

Every design formula used here is piecewise linear in one coordinate (``z`` for face pressures,
``x`` for uplift), so a load is a list of :class:`PressureTerm` (facet groups, axis, knots, values).
The solver turns a term into the traction ``-p n`` on its facets; geometry builders split the
volumes at the knots (``kink_levels_z``) so that facet quadrature integrates the profile exactly.

Coordinates follow :mod:`fem_stage.geometry`: flow along +x, seaward face at x_min, heel at x_max,
z up. Pressures in Pa, positive = compression on the face.

References:
    MLIT (2011). Interim guidelines on structural requirements for tsunami evacuation buildings
    (Ministry of Land, Infrastructure, Transport and Tourism, Japan, Technical advice No. 2570),
    q = rho g (a h - z), a = 3 (no shelter), 2, 1.5 (sheltered by obstacles).
    Asakura, R., Iwase, K., Ikeya, T., Takao, M., Kaneto, T., Fujii, N., Omori, M. (2000). An
    experimental study on wave force acting on on-shore structures due to overflowing tsunamis.
    Proc. Coastal Eng. JSCE 47, 911-915, doi:10.2208/proce1989.47.911.
    Tanimoto, K., Tsuruya, K., Nakano, S. (1984). Tsunami force of Nihonkai-Chubu earthquake in
    1983 and cause of revetment damage. Proc. 31st Japanese Conf. Coastal Eng., 257-261
    (standing-wave tsunami pressure eta* = 3 a_I, p1 = 2.2 rho g a_I, p_u = p1).
    Goda, Y. (1974). New wave pressure formulae for composite breakwaters. Proc. 14th Int. Conf.
    Coastal Eng., 1702-1720, doi:10.9753/icce.v14.100.
    Goda, Y. (2000). Random Seas and Design of Maritime Structures, 2nd ed. World Scientific,
    section 4.2, doi:10.1142/3587.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from fem_stage.errors import InputError

GRAVITY_M_S2 = 9.81
SEAWATER_DENSITY_KG_M3 = 1030.0

EXTERIOR_GROUPS = ("seaward", "landward", "side", "top", "base")


@dataclasses.dataclass(frozen=True)
class PressureTerm:
    """A piecewise-linear pressure on some facet groups; zero outside ``[knots[0], knots[-1]]``.

    Attributes:
        groups: facet group names it acts on.
        axis: 0 (profile in x) or 2 (profile in z).
        knots: increasing coordinates [m], shape (k,).
        values: pressures at the knots [Pa], shape (k,).
    """

    groups: tuple[str, ...]
    axis: int
    knots: tuple[float, ...]
    values: tuple[float, ...]

    def evaluate(self, points: np.ndarray) -> np.ndarray:
        """Pressure at points, shape (n, 3) [m] -> (n,) [Pa] (zero outside the knots)."""
        s = np.asarray(points, dtype=np.float64)[:, self.axis]
        out = np.interp(s, self.knots, self.values)
        return np.where((s < self.knots[0]) | (s > self.knots[-1]), 0.0, out)


@dataclasses.dataclass(frozen=True)
class Geometry:
    """What a load needs to know about the structure (from :attr:`StructureMesh.bbox`).

    Attributes:
        seaward_x_m, heel_x_m: x of the seaward face and of the heel [m].
        base_z_m, top_z_m: base and top elevation [m].
    """

    seaward_x_m: float
    heel_x_m: float
    base_z_m: float
    top_z_m: float

    @classmethod
    def from_bbox(cls, bbox: tuple[float, ...]) -> Geometry:
        """From (xmin, ymin, zmin, xmax, ymax, zmax) [m]."""
        return cls(bbox[0], bbox[3], bbox[2], bbox[5])


def _check_below_top(name: str, level: float, geo: Geometry, what: str) -> None:
    if level > geo.top_z_m + 1e-9:
        raise InputError(
            f"load {name}: {what} at z = {level:g} m is above the structure top z = {geo.top_z_m:g} m; "
            "the formula is for a structure that is not overtopped (expected a level <= the top)"
        )
    if level < geo.base_z_m - 1e-9:
        raise InputError(f"load {name}: {what} at z = {level:g} m is below the structure base")


@dataclasses.dataclass(frozen=True)
class Hydrostatic:
    """Still water at ``water_level_z_m``: p = rho g (z_w - z) on the exterior faces below it.

    On a closed surface this gives the buoyancy rho g V_submerged (Archimedes) exactly.

    Attributes:
        water_level_z_m: still-water elevation [m].
        density_kg_m3: water density [kg/m^3].
        groups: facet groups in contact with the water.
    """

    water_level_z_m: float = 5.0
    density_kg_m3: float = SEAWATER_DENSITY_KG_M3
    groups: tuple[str, ...] = EXTERIOR_GROUPS
    name: str = "hydrostatic"

    @property
    def still_water_z_m(self) -> None:
        """No buoyancy is subtracted from the weight: the pressure on the base already carries it."""
        return None

    def kink_levels_z(self, base_z_m: float, top_z_m: float) -> tuple[float, ...]:
        """Elevations where the profile has a kink [m]."""
        return (self.water_level_z_m,)

    def terms(self, geo: Geometry) -> list[PressureTerm]:
        """The pressure terms for a structure with this geometry."""
        _check_below_top(self.name, self.water_level_z_m, geo, "the water level")
        rg = self.density_kg_m3 * GRAVITY_M_S2
        zb = geo.base_z_m - 1.0  # below every facet
        return [PressureTerm(self.groups, 2, (zb, self.water_level_z_m), (rg * (self.water_level_z_m - zb), 0.0))]


@dataclasses.dataclass(frozen=True)
class Mlit:
    """MLIT (2011) equivalent static tsunami pressure q(z) = rho g (a h - z) on the seaward face.

    ``z`` is the height above the ground (the structure base unless ``ground_z_m`` is given), ``h``
    the inundation depth; q = 0 above a h.

    Attributes:
        inundation_depth_m: design inundation depth h [m], <= structure height.
        coefficient: a = 3 (unsheltered), 2 or 1.5 (sheltered).
        density_kg_m3: water density [kg/m^3].
        ground_z_m: ground elevation [m]; None = structure base.
        groups: loaded facet groups.
    """

    inundation_depth_m: float = 8.0
    coefficient: float = 3.0
    density_kg_m3: float = SEAWATER_DENSITY_KG_M3
    ground_z_m: float | None = None
    groups: tuple[str, ...] = ("seaward",)
    name: str = "mlit"
    still_water_z_m: float | None = None

    def __post_init__(self) -> None:
        if self.coefficient not in (3.0, 2.0, 1.5) and self.name == "mlit":
            raise InputError(f"load mlit.coefficient: expected 3, 2 or 1.5, got {self.coefficient!r}")
        if not self.inundation_depth_m > 0:
            raise InputError(f"load {self.name}: inundation depth must be > 0, got {self.inundation_depth_m!r}")

    def kink_levels_z(self, base_z_m: float, top_z_m: float) -> tuple[float, ...]:
        """Elevations where the profile has a kink [m]."""
        zg = base_z_m if self.ground_z_m is None else self.ground_z_m
        return (zg + self.coefficient * self.inundation_depth_m,)

    def terms(self, geo: Geometry) -> list[PressureTerm]:
        """The pressure terms for a structure with this geometry."""
        zg = geo.base_z_m if self.ground_z_m is None else self.ground_z_m
        _check_below_top(self.name, zg + self.inundation_depth_m, geo, "the inundation level")
        rg = self.density_kg_m3 * GRAVITY_M_S2
        ah = self.coefficient * self.inundation_depth_m
        return [PressureTerm(self.groups, 2, (zg, zg + ah), (rg * ah, 0.0))]


def asakura(inundation_depth_m: float, **kwargs) -> Mlit:
    """Asakura et al. (2000) q = rho g (3 eta - z): the MLIT form with a = 3 and eta the depth.

    Args:
        inundation_depth_m: maximum inundation depth eta of the overflowing tsunami [m].
        **kwargs: ``density_kg_m3``, ``ground_z_m``, ``groups`` as for :class:`Mlit`.
    """
    return Mlit(inundation_depth_m=inundation_depth_m, coefficient=3.0, name="asakura", **kwargs)


@dataclasses.dataclass(frozen=True)
class Tanimoto:
    """Tanimoto et al. (1984) standing-wave tsunami pressure on a caisson.

    Front: p = p1 = 2.2 rho g a_I from the base up to the still-water level, then linear to zero at
    eta* = 3 a_I above it. Uplift: triangular, p_u = p1 at the seaward toe, zero at the heel.

    Attributes:
        incident_amplitude_m: incident tsunami amplitude a_I [m].
        still_water_z_m: still-water level [m].
        density_kg_m3: water density [kg/m^3].
    """

    incident_amplitude_m: float = 3.0
    still_water_z_m: float = 0.0
    density_kg_m3: float = SEAWATER_DENSITY_KG_M3
    name: str = "tanimoto"

    def kink_levels_z(self, base_z_m: float, top_z_m: float) -> tuple[float, ...]:
        """Elevations where the profile has a kink [m]."""
        return (self.still_water_z_m, self.still_water_z_m + 3.0 * self.incident_amplitude_m)

    def terms(self, geo: Geometry) -> list[PressureTerm]:
        """The pressure terms for a structure with this geometry."""
        _check_below_top(self.name, self.still_water_z_m, geo, "the still-water level")
        p1 = 2.2 * self.density_kg_m3 * GRAVITY_M_S2 * self.incident_amplitude_m
        swl = self.still_water_z_m
        front = PressureTerm(
            ("seaward",), 2, (geo.base_z_m, swl, swl + 3.0 * self.incident_amplitude_m), (p1, p1, 0.0)
        )
        uplift = PressureTerm(("base",), 0, (geo.seaward_x_m, geo.heel_x_m), (p1, 0.0))
        return [front, uplift]


def wavelength_m(period_s: float, depth_m: float, g: float = GRAVITY_M_S2) -> float:
    """Linear-wave length from the dispersion relation L = g T^2/(2 pi) tanh(2 pi h / L).

    Args:
        period_s: wave period T [s].
        depth_m: water depth h [m].
        g: gravity [m/s^2].

    Returns:
        L [m], solved by Newton iteration on k to machine precision.
    """
    omega2 = (2.0 * math.pi / period_s) ** 2
    k = omega2 / g / math.sqrt(math.tanh(omega2 * depth_m / g))  # Eckart-type start
    for _ in range(50):
        f = g * k * math.tanh(k * depth_m) - omega2
        df = g * math.tanh(k * depth_m) + g * k * depth_m / math.cosh(k * depth_m) ** 2
        step = f / df
        k -= step
        if abs(step) < 1e-15 * k:
            break
    return 2.0 * math.pi / k


@dataclasses.dataclass(frozen=True)
class Goda:
    """Goda (1974, 2000) wave pressure on the upright section of a composite breakwater.

    With L the wavelength at depth h, beta the wave angle, lambda_1..3 modification factors::

        eta*  = 0.75 (1 + cos b) l1 H
        p1    = 0.5 (1 + cos b)(l1 a1 + l2 a2 cos^2 b) rho g H
        p3    = a3 p1
        p4    = p1 (1 - h_c / eta*)  if eta* > h_c else 0
        p_u   = 0.5 (1 + cos b) l3 a1 a3 rho g H
        a1    = 0.6 + 0.5 [(4 pi h / L) / sinh(4 pi h / L)]^2
        a2    = min((h_b - d)/(3 h_b) (H/d)^2, 2 d / H)
        a3    = 1 - h'/h [1 - 1/cosh(2 pi h / L)]

    h' = depth of the caisson base below SWL, h_c = crest above SWL (both from the mesh), d = depth
    above the armour of the mound. Front pressure linear from p3 at the base to p1 at SWL to 0 at
    eta* (cut at the crest); uplift triangular from p_u at the seaward toe to 0 at the heel.

    Attributes:
        wave_height_m: design (maximum) wave height H [m].
        wave_period_s: significant wave period T [s].
        water_depth_m: depth h at the breakwater [m].
        depth_above_armour_m: d [m].
        breaking_depth_m: h_b, depth at 5 H_1/3 seaward [m]; None = h.
        angle_deg: beta [deg].
        lambdas: (l1, l2, l3) [-].
        still_water_z_m: SWL elevation [m].
        density_kg_m3: water density [kg/m^3].
    """

    wave_height_m: float = 8.0
    wave_period_s: float = 12.0
    water_depth_m: float = 18.0
    depth_above_armour_m: float = 12.0
    breaking_depth_m: float | None = None
    angle_deg: float = 0.0
    lambdas: tuple[float, float, float] = (1.0, 1.0, 1.0)
    still_water_z_m: float = 0.0
    density_kg_m3: float = SEAWATER_DENSITY_KG_M3
    name: str = "goda"

    def coefficients(self, geo: Geometry) -> dict[str, float]:
        """L, alpha_1..3, eta*, p1, p3, p4, p_u, h', h_c for this geometry (SI units)."""
        h, d, H = self.water_depth_m, self.depth_above_armour_m, self.wave_height_m
        hb = h if self.breaking_depth_m is None else self.breaking_depth_m
        h_prime = self.still_water_z_m - geo.base_z_m
        h_c = geo.top_z_m - self.still_water_z_m
        length = wavelength_m(self.wave_period_s, h)
        b = math.radians(self.angle_deg)
        l1, l2, l3 = self.lambdas
        x = 4.0 * math.pi * h / length
        a1 = 0.6 + 0.5 * (x / math.sinh(x)) ** 2
        a2 = min((hb - d) / (3.0 * hb) * (H / d) ** 2, 2.0 * d / H)
        a3 = 1.0 - h_prime / h * (1.0 - 1.0 / math.cosh(2.0 * math.pi * h / length))
        rg = self.density_kg_m3 * GRAVITY_M_S2
        eta = 0.75 * (1.0 + math.cos(b)) * l1 * H
        p1 = 0.5 * (1.0 + math.cos(b)) * (l1 * a1 + l2 * a2 * math.cos(b) ** 2) * rg * H
        p3 = a3 * p1
        p4 = p1 * (1.0 - h_c / eta) if eta > h_c else 0.0
        pu = 0.5 * (1.0 + math.cos(b)) * l3 * a1 * a3 * rg * H
        return {
            "wavelength_m": length, "alpha1": a1, "alpha2": a2, "alpha3": a3, "eta_star_m": eta,
            "p1_pa": p1, "p3_pa": p3, "p4_pa": p4, "pu_pa": pu, "h_prime_m": h_prime, "h_c_m": h_c,
        }

    def kink_levels_z(self, base_z_m: float, top_z_m: float) -> tuple[float, ...]:
        """Elevations where the profile has a kink [m]."""
        eta = 0.75 * (1.0 + math.cos(math.radians(self.angle_deg))) * self.lambdas[0] * self.wave_height_m
        return (self.still_water_z_m, self.still_water_z_m + eta)

    def terms(self, geo: Geometry) -> list[PressureTerm]:
        """The pressure terms for a structure with this geometry."""
        _check_below_top(self.name, self.still_water_z_m, geo, "the still-water level")
        if not 0 < self.depth_above_armour_m <= self.water_depth_m:
            raise InputError(
                f"load goda.depth_above_armour_m: expected 0 < d <= h = {self.water_depth_m}, "
                f"got {self.depth_above_armour_m}"
            )
        c = self.coefficients(geo)
        swl = self.still_water_z_m
        top = min(swl + c["eta_star_m"], geo.top_z_m)
        p_top = c["p1_pa"] * (1.0 - (top - swl) / c["eta_star_m"])
        front = PressureTerm(("seaward",), 2, (geo.base_z_m, swl, top), (c["p3_pa"], c["p1_pa"], p_top))
        uplift = PressureTerm(("base",), 0, (geo.seaward_x_m, geo.heel_x_m), (c["pu_pa"], 0.0))
        return [front, uplift]


@dataclasses.dataclass(frozen=True)
class UniformTraction:
    """A uniform traction vector on facet groups (end shear of a beam, line-load tests).

    Attributes:
        groups: facet groups it acts on.
        traction_pa: traction vector t [Pa], shape (3,); force on the structure = t * area.
    """

    groups: tuple[str, ...]
    traction_pa: tuple[float, float, float]
    name: str = "traction"
    still_water_z_m: float | None = None

    def kink_levels_z(self, base_z_m: float, top_z_m: float) -> tuple[float, ...]:
        """No kinks."""
        return ()
