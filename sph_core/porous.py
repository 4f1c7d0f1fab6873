"""Porous zones: water through rubble whose stones are smaller than the fluid resolution.

Where the stones of a mound span fewer than about three particle spacings the SPH cannot resolve
the pores. A porous zone then stands for the stones: the fluid particles fill the zone as they fill
open water, and inside it they feel the Darcy-Forchheimer drag of the stones,
``fluid_math.porous_drag_coefficients`` (Ergun 1952, A = 150, B = 1.75, or van Gent 1995's
alpha, beta).

Which velocity the particles carry. The continuity equation in a zone is the open-water one (no
porosity in it), so volume is conserved with the particles filling the whole zone: the volume flux
through any section is v A, A the section's whole area. Across a zone's face that flux is
continuous, so the particle velocity in the zone is the discharge per unit of total area, i.e. the
superficial (Darcy, filter) velocity q = n u, u the pore (interstitial) velocity. The drag is
therefore written in q; reading the particle velocity as u instead would give a mound 1/n times
(2.5 times at n = 0.4) the discharge Ergun gives for the same head.

The momentum equation solved in a zone. The volume-averaged equations of van Gent (1995) and Liu
et al. (1999, eq. 2), in q with the pore pressure p,

    (1 + c_A)/n dq/dt + (1/n^2) (q . grad) q
        = -(1/rho) grad p + g + (nu/n) lap q - a q - b |q| q,

are solved as

    dq/dt + (q . grad) q = -(1/rho) grad p + g + nu lap q - a q - b |q| q,

i.e. with the SPH's own pressure, gravity and viscous terms unchanged and neglecting

- the added mass c_A = gamma (1 - n)/n (van Gent: gamma = 0.34) and the 1/n on the local
  inertia: in a zone the water answers a change of head about (1 + c_A)/n (about 4 at n = 0.4)
  times too fast. The time scale of that answer is 1/(a + 2 b |q|), below 0.1 s for rubble
  under a tsunami's seepage speeds, against wave periods of minutes;
- the 1/n^2 on the convective term and the 1/n on the macroscopic viscous term (both small
  beside the drag wherever the drag matters).

All three vanish in a steady, uniform flow, where the equation is Ergun's law
-(1/rho) dp/dx = a q + b |q| q exactly (``tests/validation/ergun_seepage``).

Time integration. After the kick v* = v + a_SPH dt, ``apply_porous_drag`` replaces v* by the
backward-Euler solution of dv/dt = -(a + b |v|) v (``fluid_math.porous_drag_velocity``): stable
and monotone for any coefficient and step, and it does not enter the force limit of the time step
(a zone of fine gravel has a of order 1e4 1/s, far beyond what an explicit step could carry).

Membership is decided at every step from the particle positions (``fluid_math.porous_zone_index``):
particles move in and out of a zone, and a per-particle coefficient array would have to be
rebuilt after the drift and carried through every cell sort; the test costs a few comparisons per
particle and zone. Zone shapes: boxes, and boxes cut below a piecewise-linear top surface over x
(a trapezoid, or a rubble mound's cross-section with berms).

References:
    Ergun (1952), Chem. Eng. Prog. 48, 89-94.
    van Gent (1995), Coastal Eng., doi:10.1016/0378-3839(95)00031-5.
    Liu, Lin, Chang & Sakakiyama (1999), J. Waterw. Port Coast. Ocean Eng. 125(6), 322-330,
    doi:10.1061/(ASCE)0733-950X(1999)125:6(322).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from sph_core import fluid_math

#: bound standing for "no limit" along an axis a zone does not cut (2-D z); float32-safe.
UNBOUNDED = 1.0e30


@dataclass(frozen=True)
class PorousZone:
    """One zone: a box, optionally cut below a top surface over x, with its drag coefficients.

    Attributes:
        lower, upper: (3,) corners of the zone's box [m] (use +-UNBOUNDED for an axis not cut).
        profile: ((x, top), ...) vertices of the top surface [m] (x non-decreasing, top the
            absolute coordinate along the vertical axis); empty for a box.
        linear: a [1/s]; quadratic: b [1/m] (``fluid_math.porous_drag_coefficients``).
        name: for messages.
    """

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    linear: float
    quadratic: float
    profile: tuple[tuple[float, float], ...] = ()
    name: str = ""


class PorousZones:
    """The porous zones of a fluid system, as the arrays ``apply_porous_drag`` takes.

    Set ``FluidSystem.porous_zones`` to an instance; ``FluidSystem.step`` calls ``apply`` right
    after the kick.

    Args:
        zones: the zones (the first zone containing a particle counts).
        dim: 2 or 3 (the vertical axis is y in 2-D, z in 3-D).
    """

    def __init__(self, zones: list[PorousZone], dim: int) -> None:
        if not zones:
            raise ValueError("PorousZones: expected at least one zone")
        self.zones = list(zones)
        self.vertical = 1 if dim == 2 else 2
        nz = len(zones)
        k_max = max(2, max(len(z.profile) for z in zones))
        self.box = np.zeros((nz, 6))
        self.profile = np.zeros((nz, k_max, 2))
        self.vertices = np.zeros(nz, dtype=np.int64)
        self.coef = np.zeros((nz, 2))
        for k, z in enumerate(zones):
            self.box[k, :3] = z.lower
            self.box[k, 3:] = z.upper
            if z.profile:
                self.profile[k, :len(z.profile)] = z.profile
                self.vertices[k] = len(z.profile)
            self.coef[k] = (z.linear, z.quadratic)
        self._device: tuple | None = None  # (kernels, dtype, arrays) of the last apply

    def arrays(self, kernels, dtype) -> tuple:
        """(box, profile, vertices, coef) on ``kernels``' device in ``dtype`` (cached)."""
        if self._device is None or self._device[0] is not kernels or self._device[1] != dtype:
            arrays = (kernels.to_device(self.box, dtype), kernels.to_device(self.profile, dtype),
                      kernels.to_device(self.vertices, np.int64),
                      kernels.to_device(self.coef, dtype))
            self._device = (kernels, dtype, arrays)
        return self._device[2]

    def apply(self, system, dt: float) -> None:
        """Implicit drag on ``system``'s fluid particles inside the zones for the step ``dt``."""
        f = system.fluid
        box, profile, vertices, coef = self.arrays(system.kernels, system.dtype)
        system.kernels.apply_porous_drag(f.position, f.velocity, f.tag, box, profile, vertices,
                                         coef, self.vertical, dt)

    def apply_with_impulse(self, system, dt: float) -> np.ndarray:
        """``apply``, returning the momentum the drag gave the fluid, sum_i m_i (v_i - v*_i) (3,)
        [kg m/s] (negative along the flow): the reaction the stones of a two-way zone take
        (``pipelines.mound_coupling.MoundPores``). Host sums in particle order (numpy's
        pairwise sum): the same bits at any thread count."""
        f = system.fluid
        k = system.kernels
        before = np.array(k.to_host(f.velocity), dtype=np.float64, copy=True)
        self.apply(system, dt)
        after = np.asarray(k.to_host(f.velocity), dtype=np.float64)
        mass = np.asarray(k.to_host(f.mass), dtype=np.float64)
        return ((after - before) * mass).sum(axis=1)

    def membership(self, position: np.ndarray) -> np.ndarray:
        """(n,) index of the zone holding each host point (3, n) [m], -1 outside."""
        out = np.empty(position.shape[1], dtype=np.int64)
        zone_membership(np.ascontiguousarray(position, dtype=np.float64), self.box, self.profile,
                        self.vertices, self.vertical, out)
        return out


_zone_index = numba.njit(inline="always", cache=True)(fluid_math.porous_zone_index)


@numba.njit(cache=True)
def zone_membership(position, zone_box, zone_profile, zone_vertices, vertical, out):
    """out[i] = ``fluid_math.porous_zone_index`` of the host point position[:, i] (3, n) [m]."""
    for i in range(position.shape[1]):
        out[i] = _zone_index(position[0, i], position[1, i], position[2, i], zone_box,
                             zone_profile, zone_vertices, vertical)
