"""Compute backends of the DEM stage (``cpu``: numba prange shells)."""
