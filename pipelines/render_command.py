"""``tsunami render RUN [--times T1,T2,T3]``: the chain-of-destruction picture of a run.

Writes ``RUN/plots/chain.png`` (``pipelines.plots.write_chain_figure``): side views of the run's
``particles.h5`` at three moments (by default before the failure, at the hand-over and after
the first impact of the broken structure's pieces, from ``damage.json``), each fragment of the
broken structure in its own colour. matplotlib (Agg), no display needed.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    """Add the ``render`` sub-command."""
    p = subparsers.add_parser(
        "render", help="draw a run's chain of destruction (plots/chain.png) from particles.h5")
    p.add_argument("directory", help="the run directory (holds run.json and particles.h5)")
    p.add_argument("--times", default=None, metavar="T1,T2,...",
                   help="moments to draw [s] (default: before the failure, at the hand-over, "
                        "after the first impact, from damage.json)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Draw the picture; a directory that is not a run with snapshots is one-line error (exit 2)."""
    from pipelines.config import from_dict
    from pipelines.errors import ScenarioError
    from pipelines.plots import write_chain_figure
    from pipelines.report import _read_json
    from pipelines.scenario import Scenario

    directory = Path(args.directory)
    run_json = _read_json(directory / "run.json") if directory.is_dir() else None
    if not isinstance((run_json or {}).get("scenario"), dict) or not (
            directory / "particles.h5").is_file():
        raise ScenarioError(f"{directory}: expected a run directory with run.json and "
                            "particles.h5")
    times = None
    if args.times:
        try:
            times = [float(t) for t in args.times.split(",")]
        except ValueError:
            raise ScenarioError(f"--times {args.times!r}: expected times in seconds, e.g. "
                                "0.2,0.4,1.5") from None
    scn = from_dict(Scenario, run_json["scenario"], str(directory / "run.json"))
    path = write_chain_figure(scn, directory, times)
    if path is None:
        raise ScenarioError(f"{directory}: no hand-over in damage.json (nothing broke); give "
                            "--times to draw chosen moments")
    print(path)
    return 0
