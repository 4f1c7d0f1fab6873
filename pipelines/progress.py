"""Progress bar for long runs: simulated time, steps per second, ETA (rich)."""

from __future__ import annotations

import sys
import time

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn


class ProgressReporter:
    """A context manager showing ``t = .. / .. s``, steps/s and ETA; silent when quiet."""

    def __init__(self, t_end: float, quiet: bool, label: str) -> None:
        self.t_end = t_end
        self.quiet = quiet
        self.label = label
        self._progress: Progress | None = None
        self._task = None
        self._t0 = 0.0
        self._last = 0.0
        self._latest = (0.0, 0)

    def __enter__(self) -> ProgressReporter:
        if not self.quiet:
            self._progress = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                TextColumn("t = {task.completed:.4f} / {task.total:.4g} s"),
                TextColumn("{task.fields[rate]:>8.1f} steps/s"),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(file=sys.stderr),
                transient=False,
            )
            self._progress.__enter__()
            self._task = self._progress.add_task(self.label, total=self.t_end, rate=0.0)
        self._t0 = time.perf_counter()
        return self

    def update(self, sim_time: float, steps: int) -> None:
        """Report progress (rate-limited to a few refreshes per second)."""
        if self._progress is None:
            return
        self._latest = (sim_time, steps)
        now = time.perf_counter()
        if now - self._last < 0.25:
            return
        self._last = now
        rate = steps / max(now - self._t0, 1e-9)
        self._progress.update(self._task, completed=min(sim_time, self.t_end), rate=rate)

    def __exit__(self, *exc) -> None:
        if self._progress is not None:
            self._last = 0.0  # the final state is always shown
            self.update(*self._latest)
            self._progress.__exit__(*exc)
