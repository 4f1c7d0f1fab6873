"""Shared test helpers: run the CLI in a subprocess, locate the package's reference data."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def run_cli(*args: str, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``python -m pipelines ARGS`` and return the completed process (text output)."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", "pipelines", *args], capture_output=True, text=True,
        cwd=ROOT, env=full_env, timeout=timeout, check=False,
    )


@pytest.fixture
def cli():
    """The CLI runner."""
    return run_cli
