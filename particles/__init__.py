"""Particle-grid primitives shared by the stages: no physics, and no import of any stage.

``compile`` compiles plain functions (and loop bodies calling them) for one backend; ``motion``
holds the one set of body motion codes; ``grid_math`` the cell of a point; ``cpu`` and ``cuda`` the
cell index, the cell sort (stable counting sort), prefix scans, gathers, small reductions and the
array management (``to_device``, ``to_host``, ``zeros``, ``copy``, ``fill_zero``) of each backend.
``sph_core`` and ``dem_stage`` both import it; it imports neither (``tests/unit/test_layering.py``).
"""
