"""Symmetry planes by mirror ghost particles.

A symmetry plane x_k = c bounds a flow that is its own mirror image about the plane: no flux
through it, no shear stress on it. For such a flow, e.g. a sphere on the axis of a uniform stream
at Re < 210, where the wake is steady and axisymmetric (Johnson & Patel 1999), a quarter of a
periodic cell bounded by four planes holds the same solution as the whole cell at a quarter of
the particles.

Each step every particle within one kernel support 2h of a plane gets an image: its position
reflected about the plane, the normal component of its velocity (and of its acceleration)
reversed, its scalars copied (ghost particles, Libersky et al. 1993). A particle within 2h of two
planes on different axes (an edge) also gets the image reflected about both. The images join
their family for the duration of the step (they are cell-sorted with it) and are stripped after
the drift; outside ``FluidSystem.step`` the families hold real particles only.

Marking: a ghost's ``ids`` is its partner's id; its ``tag`` carries the reflection code
code = sum_k c_k 3^k, c_k = 0 (axis k not reflected), 1 (about the lower plane), 2 (upper):
fluid ghosts tag = code >= 1 (real fluid is 0), solid ghosts tag = -2 - code <= -3 (real solids
are -1 for walls, >= 0 for bodies; ``compute_solid_forces`` leaves tags below -1 out). The
fluid interaction kernels skip ghost targets; after each phase that changes a field neighbours
read, ``MirrorLink.copy_rows``/``copy_values`` copies it from the partner, reflected, so a real
particle near a plane sees the exact mirror image of its neighbourhood.

References:
    Libersky, Petschek, Carney, Hipp & Allahdadi (1993), High strain Lagrangian hydrodynamics,
        J. Comput. Phys. 109(1), 67-75, doi:10.1006/jcph.1993.1199 (ghost particles).
    Johnson & Patel (1999), Flow past a sphere up to a Reynolds number of 300, J. Fluid Mech.
        378, 19-70, doi:10.1017/S0022112098003206 (steady axisymmetric wake below Re = 210).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sph_core.errors import InputError

#: the seven non-empty subsets of the axes an image can be reflected on, by axis count
_AXIS_SETS = ((0,), (1,), (2,), (0, 1), (0, 2), (1, 2), (0, 1, 2))


@dataclass
class MirrorLink:
    """Ghost slots and their partners' slots in one cell-sorted family.

    Attributes:
        ghost: (ng,) slots of the ghosts.
        partner: (ng,) slot of each ghost's real partner.
        sign: (3, ng) +1 / -1 per axis: -1 where the ghost is reflected.
    """

    ghost: np.ndarray
    partner: np.ndarray
    sign: np.ndarray

    def copy_rows(self, array: np.ndarray) -> None:
        """Ghost columns of a (3, n) vector field := the partner's, reflected."""
        if self.ghost.size:
            array[:, self.ghost] = array[:, self.partner] * self.sign

    def copy_values(self, array: np.ndarray) -> None:
        """Ghost entries of an (n,) scalar field := the partner's."""
        if self.ghost.size:
            array[self.ghost] = array[self.partner]


class MirrorPlanes:
    """The symmetry planes of a run and the ghost bookkeeping of its two particle families.

    Args:
        planes: ((axis, side, position [m]), ...), side -1 for a plane bounding the particles
            from below (particles at x_axis > position), +1 from above.
        support: kernel support 2h [m]: particles closer than this to a plane get images.
    """

    def __init__(self, planes, support: float) -> None:
        """Check the planes (one per side and axis, two on an axis >= 2 supports apart)."""
        self.support = float(support)
        self.lower = np.full(3, np.nan)
        self.upper = np.full(3, np.nan)
        for axis, side, position in planes:
            if axis not in (0, 1, 2) or side not in (-1, 1):
                raise InputError(f"mirror plane: expected axis 0-2 and side -1/+1, got "
                                 f"{(axis, side)}")
            target = self.lower if side < 0 else self.upper
            if not np.isnan(target[axis]):
                raise InputError(f"mirror plane: two {'lower' if side < 0 else 'upper'} planes "
                                 f"on axis {'xyz'[axis]}")
            target[axis] = float(position)
        for k in range(3):
            if not (np.isnan(self.lower[k]) or np.isnan(self.upper[k])):
                if self.upper[k] - self.lower[k] < 2.0 * self.support:
                    raise InputError(
                        f"mirror planes on axis {'xyz'[k]}: {self.upper[k] - self.lower[k]:.4g} m "
                        f"apart, expected at least two kernel supports ({2 * self.support:.4g} m)")

    def check_inside(self, position: np.ndarray, family: str) -> None:
        """Raise InputError if a particle of ``family`` lies beyond a plane."""
        for k in range(3):
            if not np.isnan(self.lower[k]) and np.any(position[k] < self.lower[k]):
                raise InputError(f"{family}: particles below the symmetry plane "
                                 f"{'xyz'[k]} = {self.lower[k]:g} m")
            if not np.isnan(self.upper[k]) and np.any(position[k] > self.upper[k]):
                raise InputError(f"{family}: particles above the symmetry plane "
                                 f"{'xyz'[k]} = {self.upper[k]:g} m")

    def _codes(self, position: np.ndarray) -> np.ndarray:
        """(3, n) per-axis image code: 0 none, 1 near the lower plane, 2 near the upper."""
        c = np.zeros(position.shape, dtype=np.int64)
        for k in range(3):
            if not np.isnan(self.lower[k]):
                c[k, position[k] - self.lower[k] < self.support] = 1
            if not np.isnan(self.upper[k]):
                c[k, self.upper[k] - position[k] < self.support] = 2
        return c

    def add_ghosts(self, family, solid: bool):
        """``family`` with the images of its particles near the planes appended (a new family).

        Fluid ghosts get tag = code, solid ghosts tag = -2 - code; ids = the partner's id.
        """
        codes = self._codes(family.position)
        sources, ghost_codes = [], []
        for axes in _AXIS_SETS:
            near = np.ones(family.count, dtype=bool)
            for k in axes:
                near &= codes[k] != 0
            idx = np.flatnonzero(near)
            if idx.size == 0:
                continue
            code = np.zeros(idx.size, dtype=np.int64)
            for k in axes:
                code += codes[k, idx] * 3**k
            sources.append(idx)
            ghost_codes.append(code)
        if not sources:
            return family
        src = np.concatenate(sources)
        code = np.concatenate(ghost_codes)
        sign, offset = self._reflection(code)
        arrays = {}
        for name in type(family)._ROWS:
            a = getattr(family, name)
            image = a[:, src] * sign
            if name == "position":
                image += offset
            arrays[name] = np.concatenate([a, image], axis=1)
        for name in type(family)._VALUES:
            a = getattr(family, name)
            arrays[name] = np.concatenate([a, a[src]])
        arrays["ids"] = np.concatenate([family.ids, family.ids[src]])
        arrays["tag"] = np.concatenate([family.tag, -2 - code if solid else code])
        return type(family)(**arrays)

    def _reflection(self, code: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sign, offset) (3, ng) of x' = sign x + offset for reflection codes ``code``."""
        sign = np.ones((3, code.size))
        offset = np.zeros((3, code.size))
        for k in range(3):
            c = (code // 3**k) % 3
            for value, plane in ((1, self.lower[k]), (2, self.upper[k])):
                m = c == value
                sign[k, m] = -1.0
                offset[k, m] = 2.0 * plane
        return sign, offset

    def link(self, family, solid: bool) -> MirrorLink:
        """Ghost/partner slots of a family sorted after ``add_ghosts``."""
        tag = family.tag
        ghost_mask = tag <= -2 if solid else tag != 0
        ghost = np.flatnonzero(ghost_mask)
        if ghost.size == 0:
            return MirrorLink(ghost, ghost, np.ones((3, 0)))
        ids = family.ids
        base = int(ids.min())
        slot = np.full(int(ids.max()) - base + 1, -1, dtype=np.int64)
        real = np.flatnonzero(~ghost_mask)
        slot[ids[real] - base] = real
        partner = slot[ids[ghost] - base]
        code = -2 - tag[ghost] if solid else tag[ghost]
        sign, _ = self._reflection(code)
        return MirrorLink(ghost, partner, sign)

    @staticmethod
    def strip(family, solid: bool):
        """(``family`` without its ghosts, the kept-slot mask)."""
        keep = family.tag >= -1 if solid else family.tag == 0
        if keep.all():
            return family, keep
        arrays = {}
        for name in type(family)._ROWS:
            arrays[name] = np.ascontiguousarray(getattr(family, name)[:, keep])
        for name in (*type(family)._VALUES, *type(family)._INTS):
            arrays[name] = getattr(family, name)[keep]
        return type(family)(**arrays), keep

    def reflect_back(self, family) -> None:
        """Real particles that crossed a plane during the drift: reflect position and velocity."""
        pos, vel = family.position, family.velocity
        for k in range(3):
            for plane, outside in ((self.lower[k], pos[k] < self.lower[k]),
                                   (self.upper[k], pos[k] > self.upper[k])):
                if np.isnan(plane) or not outside.any():
                    continue
                pos[k, outside] = 2.0 * plane - pos[k, outside]
                vel[k, outside] = -vel[k, outside]
