"""Loop shells of the coupling (CPU: numba prange)."""
