"""DEM stage: rigid macro-particle clumps, QDEM elastic bodies on an FCC lattice, contact, fracture.

Public API: ``DemSystem``, ``ContactModel``, ``FailureCriterion``, ``Fragment``, the lattice
builders (``box_lattice``, ``cylinder_lattice``, ``mesh_lattice``) and ``InputError``. Imports no
other stage.
"""

from .errors import InputError
from .lattice import Lattice, box_lattice, cylinder_lattice, mesh_lattice
from .system import ContactModel, DemSystem, FailureCriterion, Fragment

__all__ = [
    "ContactModel",
    "DemSystem",
    "FailureCriterion",
    "Fragment",
    "InputError",
    "Lattice",
    "box_lattice",
    "cylinder_lattice",
    "mesh_lattice",
]
