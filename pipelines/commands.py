"""``tsunami list``, ``tsunami show``, ``tsunami run``."""

from __future__ import annotations

import argparse
import math
import tomllib
from pathlib import Path

from pipelines.config import to_dict
from pipelines.errors import ScenarioError
from pipelines.scenario import builtin_names, load_raw, load_scenario, resolve_path, with_time


def register(sub: argparse._SubParsersAction) -> None:
    """Add list, show and run to the CLI."""
    p = sub.add_parser("list", help="list the built-in scenarios")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("show", help="print a scenario, resolved with its defaults, as TOML")
    p.add_argument("scenario", help="built-in name or path to a TOML file")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("run", help="run a scenario")
    p.add_argument("scenario", help="built-in name or path to a TOML file")
    p.add_argument("--out", type=Path, help="run directory (default runs/<name>)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value, e.g. sph.particle_spacing_m=0.005")
    p.add_argument("--t-end", type=float, help="end time [s] (overrides time.t_end_s)")
    p.add_argument("--max-steps", type=int, help="stop after this many steps")
    p.add_argument("--threads", type=int, help="CPU threads (results do not depend on it)")
    p.add_argument("--restart", type=Path, help="resume from a checkpoint.npz")
    p.add_argument("--backend", default="cpu", choices=("cpu", "cuda"))
    p.add_argument("--precision", default="float64", choices=("float32", "float64"))
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-pictures", dest="pictures", action="store_false",
                   help="no plots/*.png and report.html at the end (scripted runs, studies); "
                        "'tsunami report DIR' draws them later")
    p.add_argument("--max-particles", type=int,
                   help="refuse a scenario estimated above this many particles (default: half "
                        "the machine's memory at 1 KiB per particle)")
    p.set_defaults(func=cmd_run)


def _description(path: Path) -> str:
    with path.open("rb") as f:
        data = tomllib.load(f)
    return str(data.get("description", ""))


def cmd_list(args: argparse.Namespace) -> int:
    """Print the built-in scenarios with their descriptions."""
    for name in builtin_names():
        print(f"{name:24s} {_description(resolve_path(name))}")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    """Print the resolved scenario."""
    scn = load_scenario(args.scenario, args.set)
    print(f"# resolved from {resolve_path(args.scenario)}")
    print(_to_toml(to_dict(scn)))
    return 0


def _to_toml(data: dict, prefix: str = "") -> str:
    scalars, tables, arrays = [], [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            arrays.append((k, v))
        elif v is not None:
            scalars.append(f"{k} = {_toml_value(v)}")
    out = "\n".join(scalars)
    for k, v in tables:
        out += f"\n\n[{prefix}{k}]\n" + _to_toml(v, f"{prefix}{k}.")
    for k, items in arrays:
        for item in items:
            out += f"\n\n[[{prefix}{k}]]\n" + _to_toml(item, f"{prefix}{k}.")
    return out.strip("\n")


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def cmd_run(args: argparse.Namespace) -> int:
    """Run a scenario and print where the results are."""
    if args.max_steps is not None and args.max_steps < 1:
        raise ScenarioError(f"--max-steps: expected >= 1, got {args.max_steps}")
    if args.max_particles is not None and args.max_particles < 1:
        raise ScenarioError(f"--max-particles: expected >= 1, got {args.max_particles}")
    if args.t_end is not None and not (math.isfinite(args.t_end) and args.t_end > 0):
        raise ScenarioError(f"--t-end: expected a finite time > 0 s, got {args.t_end}")
    if args.backend == "cuda":
        from pipelines.gpu_check import require_cuda

        require_cuda()
    _, source = load_raw(args.scenario, args.set)
    scn = with_time(load_scenario(args.scenario, args.set), args.t_end)
    out = args.out or Path("runs") / scn.name
    from pipelines.runner import Runner

    runner = Runner(scn, out, source=source, threads=args.threads, max_steps=args.max_steps,
                    quiet=args.quiet, restart=args.restart, backend=args.backend,
                    precision=args.precision, max_particles=args.max_particles,
                    pictures=args.pictures)
    result = runner.run()
    plots = sorted((Path(out) / "plots").glob("*.png"))  # the runner drew them (with report.html)
    print(f"{scn.name}: {result.status} at t = {result.sim_time_s:.4g} s after {result.steps} steps"
          f" ({result.wall_s:.1f} s wall, {result.particle_steps_per_s:.3g} particle-steps/s)")
    print(f"  results : {out}/run.json, {out}/probes.csv")
    print(f"  ParaView: {out}/particles.xdmf")
    for p in plots:
        print(f"  plot    : {p}")
    if not args.pictures:
        print(f"  plots   : not drawn (--no-pictures); 'tsunami report {out}' draws them")
    damage = Path(out) / "damage.json"
    if damage.is_file():  # damage cases (pipelines.damage_report)
        import json

        from pipelines.damage_report import summary_lines

        print(f"  damage  : {damage}")
        for line in summary_lines(json.loads(damage.read_text())):
            print(line)
    if result.message:
        print(f"  note    : {result.message}")
    return 0 if result.status.startswith(("completed", "stopped")) else 3
