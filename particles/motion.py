"""Body motion codes: the one set used by the DEM bodies and by the coupling's solid bodies.

A body (a DEM rigid clump or QDEM body, or a body of SPH solid particles in the coupling) carries
one code, never its particles. The DEM stage moves ``FREE`` bodies under their loads, leaves
``FIXED`` ones in place, imposes the velocity of ``PRESCRIBED`` ones and integrates the particles
of ``ELASTIC`` (QDEM) bodies one by one. The coupling's solid bodies are ``FIXED``, ``PRESCRIBED``
(a wave paddle, a moving wall) or ``DEM``: their particles follow DEM spheres, whatever the DEM
body's own code. The codes live here, below every stage, because ``dem_stage`` may not import
``coupling`` and a coupling-only code does not belong in ``dem_stage``.
"""

FREE = 0
FIXED = 1
PRESCRIBED = 2
ELASTIC = 3
DEM = 4

#: code -> name, for messages and outputs.
NAMES = {FREE: "free", FIXED: "fixed", PRESCRIBED: "prescribed", ELASTIC: "elastic", DEM: "dem"}
