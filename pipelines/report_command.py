"""``tsunami report DIR [--times T1,T2]``: (re)write ``report.html`` of a run, fem-check or
study directory (``pipelines.report``), optionally with particle views at chosen times.

A module of its own: the views need the scenario and the plots, and ``pipelines.report`` is
imported by fem-check, which the scenario's ``[impact]`` table reaches (no import circle).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pipelines.report import CSV_FILES, JSON_FILES, _read_json, write_report


def register(subparsers) -> None:
    """Add the ``report`` sub-command."""
    p = subparsers.add_parser("report",
                              help="(re)write report.html of a run, fem-check or study directory")
    p.add_argument("directory",
                   help="the directory (holds run.json, fem_report.json or fragility.json)")
    p.add_argument("--times", default=None, metavar="T1,T2,...",
                   help="a run directory: also draw top/side particle views at these times [s]")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the report; a directory that does not exist is a one-line error (exit 2)."""
    from pipelines.errors import ScenarioError

    directory = Path(args.directory)
    if not directory.is_dir():
        raise ScenarioError(f"{directory}: not a directory")
    if not any((directory / n).is_file() for n in JSON_FILES + CSV_FILES):
        raise ScenarioError(f"{directory}: no {', '.join(JSON_FILES + CSV_FILES)}; expected a run, "
                            "fem-check or study directory")
    scn = _run_scenario(directory)
    if scn is not None:  # a run directory: its plots, as a run draws them (also after --no-pictures)
        from pipelines.plots import write_particle_views, write_plots

        write_plots(scn, directory)
        write_particle_views(scn, directory)
    times = getattr(args, "times", None)
    if times:
        _particle_views_at(directory, times)
    print(write_report(directory))
    return 0


def _run_scenario(directory: Path):
    """The resolved scenario of a run directory (run.json and particles.h5), else None."""
    from pipelines.config import from_dict
    from pipelines.scenario import Scenario

    run = _read_json(directory / "run.json") or {}
    if not isinstance(run.get("scenario"), dict) or not (directory / "particles.h5").is_file():
        return None
    return from_dict(Scenario, run["scenario"], str(directory / "run.json"))


def _particle_views_at(directory: Path, times: str) -> None:
    """Particle views at the given times of a run, its scenario read back from run.json."""
    from pipelines.errors import ScenarioError
    from pipelines.plots import write_particle_views

    try:
        at = [float(t) for t in times.split(",")]
    except ValueError:
        raise ScenarioError(f"--times {times!r}: expected times in seconds, e.g. 0.5,1.0") from None
    scn = _run_scenario(directory)
    if scn is None:
        raise ScenarioError(f"--times: {directory} is not a run directory with run.json and "
                            "particles.h5")
    write_particle_views(scn, directory, at)
