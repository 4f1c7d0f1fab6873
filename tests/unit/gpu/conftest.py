"""GPU tests: run in their own process under NUMBA_ENABLE_CUDASIM=1 (``make test``) or on a GPU."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))


def pytest_collection_modifyitems(config, items):
    """Skip the CUDA tests when neither a GPU nor the simulator is there."""
    if os.environ.get("NUMBA_ENABLE_CUDASIM") == "1":
        return
    try:
        from numba import cuda

        available = cuda.is_available()
    except Exception:  # numba-cuda missing or no driver
        available = False
    if available:
        return
    skip = pytest.mark.skip(reason="no CUDA GPU and NUMBA_ENABLE_CUDASIM is not 1")
    for item in items:
        if "cuda" in item.keywords and "no_gpu" not in item.keywords:
            item.add_marker(skip)
