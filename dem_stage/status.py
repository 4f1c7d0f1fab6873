"""The status vector a GPU ``DemSystem`` reads back once per advance (``sphere_status`` kernel).

One float64 array of ``SIZE`` entries, filled on the device, so that a fluid step costs one small
device-to-host copy: the box of the active spheres and their largest radius (the next cell grid),
a non-finite flag and the contact-overflow flag. The indices below are the only place the layout
is written; the host reads it through ``SphereStatus``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: lower corner of the active spheres' box, 3 entries [m]
LOWER = 0
#: upper corner, 3 entries [m]
UPPER = 3
#: largest active radius [m]
LARGEST_RADIUS = 6
#: 1 if any position or velocity is not finite
NON_FINITE = 7
#: 1 if a contact list overflowed its capacity since the flag was last cleared
OVERFLOW = 8
SIZE = 9


@dataclass(frozen=True)
class SphereStatus:
    """The status vector, by name.

    Attributes:
        lower, upper: corners of the box of the active spheres, shape (3,) [m] (+inf / -inf when
            none is active).
        largest_radius: largest active radius [m] (0 when none is active).
        non_finite: some position or velocity is not finite.
        overflow: a contact list overflowed (the advance is repeated with a larger capacity).
    """

    lower: np.ndarray
    upper: np.ndarray
    largest_radius: float
    non_finite: bool
    overflow: bool

    @classmethod
    def from_array(cls, values: np.ndarray) -> SphereStatus:
        """Read a host copy of the status vector, shape (SIZE,)."""
        v = np.asarray(values, dtype=np.float64)
        return cls(v[LOWER:LOWER + 3].copy(), v[UPPER:UPPER + 3].copy(), float(v[LARGEST_RADIUS]),
                   bool(v[NON_FINITE] != 0.0), bool(v[OVERFLOW] != 0.0))
