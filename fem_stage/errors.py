"""The error type for user mistakes in FEM input (geometry, material, loads, supports).

The ``tsunami`` CLI prints it as one line and exits with code 2 (no traceback).
"""


class InputError(ValueError):
    """FEM input is wrong; the message names the file or parameter, the key and the expectation."""
