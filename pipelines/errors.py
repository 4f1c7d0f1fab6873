"""The error type for user mistakes in scenarios and on the command line.

The CLI prints any of the stage input errors as one line and exits with code 2 (no traceback).
"""


class ScenarioError(ValueError):
    """A scenario file, override or CLI argument is wrong; the message names file, key and expectation."""
