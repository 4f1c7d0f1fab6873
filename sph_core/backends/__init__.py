"""Loop shells that lift the scalar physics of ``*_math.py`` to whole particle sets.

``compile_composite`` (a ``*_math`` function compiled with the backend's compiled callees) is the
shared one of ``particles.compile``, re-exported for the backends' imports.
"""

from particles.compile import compile_composite

__all__ = ["compile_composite"]
