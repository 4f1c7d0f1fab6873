"""Check that the CUDA backend can run here, before anything is built."""

from __future__ import annotations

import os

from pipelines.errors import ScenarioError


def require_cuda() -> None:
    """Raise a ScenarioError (exit code 2) unless numba-cuda and a GPU (or the simulator) exist."""
    try:
        from numba import cuda
    except ImportError:
        raise ScenarioError(
            "--backend cuda: numba-cuda is not installed (pip install -e '.[gpu]')"
        ) from None
    if os.environ.get("NUMBA_ENABLE_CUDASIM") == "1":
        return
    try:
        available = cuda.is_available()
    except Exception:  # the driver may raise instead of answering
        available = False
    if not available:
        raise ScenarioError(
            "--backend cuda: no CUDA GPU or driver found on this machine (use --backend cpu, or "
            "NUMBA_ENABLE_CUDASIM=1 for the simulator)"
        )
