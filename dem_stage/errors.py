"""The error type for user mistakes in DEM input (bodies, materials, lattices, contact parameters).

The ``tsunami`` CLI prints it as one line and exits with code 2 (no traceback).
"""


class InputError(ValueError):
    """DEM input is wrong; the message names the body (or parameter) and the bad value."""
