"""Isotropic linear-elastic material with concrete strengths (defaults: Eurocode 2 C30/37)."""

from __future__ import annotations

import dataclasses
import math

from fem_stage.errors import InputError


@dataclasses.dataclass(frozen=True)
class Material:
    """Linear-elastic isotropic material with strengths for the failure index.

    Attributes:
        youngs_modulus_pa: E [Pa].
        poisson_ratio: nu [-], -1 < nu < 0.5.
        density_kg_m3: rho [kg/m^3].
        compressive_strength_pa: f_c [Pa].
        tensile_strength_pa: f_t [Pa].

    References:
        EN 1992-1-1:2004 Eurocode 2, Table 3.1 (C30/37: f_ck 30 MPa, f_ctm 2.9 MPa, E_cm 32.8 GPa).
    """

    youngs_modulus_pa: float = 32.8e9
    poisson_ratio: float = 0.2
    density_kg_m3: float = 2300.0
    compressive_strength_pa: float = 30.0e6
    tensile_strength_pa: float = 2.9e6

    def __post_init__(self) -> None:
        checks = (
            ("youngs_modulus_pa", self.youngs_modulus_pa > 0, "> 0"),
            ("poisson_ratio", -1.0 < self.poisson_ratio < 0.5, "in (-1, 0.5)"),
            ("density_kg_m3", self.density_kg_m3 >= 0, ">= 0"),
            ("compressive_strength_pa", self.compressive_strength_pa > 0, "> 0"),
            ("tensile_strength_pa", self.tensile_strength_pa > 0, "> 0"),
        )
        for name, ok, expect in checks:
            value = getattr(self, name)
            if not ok or not math.isfinite(value):
                raise InputError(f"material.{name}: expected a value {expect}, got {value!r}")

    @property
    def lame_mu(self) -> float:
        """Shear modulus mu = E / (2 (1 + nu)) [Pa]."""
        return self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def lame_lambda(self) -> float:
        """Lame lambda = E nu / ((1 + nu)(1 - 2 nu)) [Pa]."""
        e, nu = self.youngs_modulus_pa, self.poisson_ratio
        return e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))


C30 = Material()
