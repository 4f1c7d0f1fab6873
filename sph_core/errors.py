"""User-input errors of the SPH core (the CLI prints them as one line, exit code 2)."""


class InputError(ValueError):
    """An SPH parameter or particle set is invalid; the message names the quantity and the value."""
