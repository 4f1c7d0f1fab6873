"""``tsunami study``: run a scenario over a grid of parameter values and tabulate the damage.

``tsunami study SCENARIO --vary key=v1,v2,... [--vary ...] [--jobs N] [--out DIR]`` runs every
combination of the varied values (Cartesian product) as a separate ``tsunami run`` process, up to
``--jobs`` at a time, each in ``DIR/<key>=<value>[,...]/``. Re-running the same command resumes:
a variant whose ``run.json`` says it finished (``completed`` or ``stopped (max steps)``) is skipped,
one with a ``checkpoint.npz`` is restarted from it, the others start afresh.

``DIR/study.csv`` has one row per variant: the varied values, then the damage quantities
(``STUDY_COLUMNS``) taken from the variant's ``damage.json`` where the scenario writes one (runs
with structures), the peak impact force also from body-force probes and the peak pressure from
pressure probes in ``probes.csv``; a quantity a scenario does not produce is empty (NaN).
``DIR/plots/damage_curve.png`` plots every available quantity against the first varied key.
"""

from __future__ import annotations

import argparse
import csv
import io
import itertools
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

from pipelines.errors import ScenarioError
from pipelines.output import atomic_write_text
from pipelines.scenario import load_scenario

# Column name -> key in damage.json.
STUDY_COLUMNS = {
    "max_utilisation": "max_utilisation",
    "failed_volume_fraction": "failed_volume_fraction",
    "displacement_m": "displacement_m",
    "tilt_deg": "tilt_deg",
    "fragment_count": "fragment_count",
    "peak_impact_force_n": "peak_impact_force_n",
    "peak_pressure_pa": "peak_pressure_pa",
}
FINISHED = ("completed", "stopped (max steps)")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``study`` to the CLI."""
    p = sub.add_parser("study", help="run a scenario over varied parameters, tabulate the damage")
    p.add_argument("scenario", help="built-in name or path to a TOML file")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2,...", required=True,
                   help="scenario key and its values, e.g. tsunami.height_m=1,2,3 (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="fixed override applied to every variant")
    p.add_argument("--jobs", type=int, default=1, help="variants run in parallel (processes)")
    p.add_argument("--out", type=Path, help="study directory (default runs/study-<name>)")
    p.add_argument("--t-end", type=float, help="end time [s] of every variant")
    p.add_argument("--max-steps", type=int, help="stop every variant after this many steps")
    p.add_argument("--threads", type=int, default=1, help="CPU threads per variant")
    p.set_defaults(func=cmd_study)


def parse_vary(items: list[str]) -> list[tuple[str, list[str]]]:
    """``["a.b=1,2", "c=x"]`` -> ``[("a.b", ["1", "2"]), ("c", ["x"])]``; ScenarioError on bad input."""
    out: list[tuple[str, list[str]]] = []
    for item in items:
        key, sep, values = item.partition("=")
        key = key.strip()
        vals = [v.strip() for v in values.split(",")]
        if not sep or not key or any(v == "" for v in vals):
            raise ScenarioError(f"--vary {item!r}: expected KEY=V1,V2,... (values separated by commas)")
        if any(key == k for k, _ in out):
            raise ScenarioError(f"--vary: key {key!r} given twice")
        out.append((key, vals))
    if not out:
        raise ScenarioError("study: give at least one --vary KEY=V1,V2,...")
    return out


def variants(vary: list[tuple[str, list[str]]]) -> list[dict[str, str]]:
    """Cartesian product of the varied values, in the order given."""
    keys = [k for k, _ in vary]
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(v for _, v in vary))]


def variant_dirname(values: dict[str, str]) -> str:
    """Directory name of a variant, ``key=value,key=value`` with path-unsafe characters replaced."""
    safe = "".join(c if c.isalnum() or c in "._-=," else "_" for c in
                   ",".join(f"{k}={v}" for k, v in values.items()))
    return safe


def _run_status(vdir: Path) -> str:
    try:
        return str(json.loads((vdir / "run.json").read_text()).get("status", ""))
    except (OSError, ValueError):
        return ""


def _command(args: argparse.Namespace, values: dict[str, str], vdir: Path) -> list[str] | None:
    """The ``tsunami run`` command of a variant, or None when it has already finished."""
    status = _run_status(vdir)
    if status in FINISHED:
        return None
    cmd = [sys.executable, "-m", "pipelines", "run", str(args.scenario), "--out", str(vdir), "--quiet",
           "--threads", str(args.threads)]
    for s in args.set:
        cmd += ["--set", s]
    for k, v in values.items():
        cmd += ["--set", f"{k}={v}"]
    if args.t_end is not None:
        cmd += ["--t-end", repr(args.t_end)]
    if args.max_steps is not None:
        cmd += ["--max-steps", str(args.max_steps)]
    if status and (vdir / "checkpoint.npz").exists():
        cmd += ["--restart", str(vdir / "checkpoint.npz")]
    return cmd


def _float(value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _probe_peaks(vdir: Path, pressure_names: set[str]) -> dict[str, float]:
    """Peak pressure over pressure probes and peak body force magnitude over force probes."""
    out = {"peak_pressure_pa": math.nan, "peak_impact_force_n": math.nan}
    path = vdir / "probes.csv"
    if not path.exists():
        return out
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        return out
    header = rows[0]
    data = [[_float(x) for x in r] for r in rows[1:] if len(r) == len(header)]
    cols = {name: [r[i] for r in data] for i, name in enumerate(header)}
    pressures = [max(v for v in cols[n] if math.isfinite(v)) for n in header if n in pressure_names
                 and any(math.isfinite(v) for v in cols[n])]
    if pressures:
        out["peak_pressure_pa"] = max(pressures)
    # Body force probes write <name>_fx, <name>_fy[, <name>_fz] [N].
    forces = []
    for n in header:
        if n.endswith("_fx"):
            base = n[:-3]
            comps = [cols[c] for c in (base + "_fx", base + "_fy", base + "_fz") if c in cols]
            mags = [math.sqrt(sum(c[i] ** 2 for c in comps)) for i in range(len(comps[0]))]
            finite = [m for m in mags if math.isfinite(m)]
            if finite:
                forces.append(max(finite))
    if forces:
        out["peak_impact_force_n"] = max(forces)
    return out


def collect(vdir: Path, pressure_names: set[str]) -> dict[str, float]:
    """Damage quantities of one variant (NaN where the run does not produce them)."""
    row = {col: math.nan for col in STUDY_COLUMNS}
    row.update(_probe_peaks(vdir, pressure_names))
    damage = vdir / "damage.json"
    if damage.exists():
        data = json.loads(damage.read_text())
        for col, key in STUDY_COLUMNS.items():
            if key in data and data[key] is not None:
                row[col] = _float(data[key])
    return row


def write_study_csv(path: Path, vary_keys: list[str], rows: list[dict]) -> None:
    """``study.csv``: varied values, status, then ``STUDY_COLUMNS``; NaN written as empty."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([*vary_keys, "status", *STUDY_COLUMNS])
    for r in rows:
        vals = ["" if (isinstance(r[c], float) and math.isnan(r[c])) else repr(r[c]) for c in STUDY_COLUMNS]
        writer.writerow([*(r[k] for k in vary_keys), r["status"], *vals])
    atomic_write_text(path, buf.getvalue())


def plot_damage_curve(path: Path, vary_keys: list[str], rows: list[dict]) -> Path | None:
    """Every available damage quantity against the first varied key (one line per other combo)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = [c for c in STUDY_COLUMNS if any(math.isfinite(r[c]) for r in rows)]
    if not cols:
        return None
    x_key = vary_keys[0]
    fig, axes = plt.subplots(len(cols), 1, figsize=(6, 2.4 * len(cols)), squeeze=False, sharex=True)
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in vary_keys[1:]), []).append(r)
    for ax, col in zip(axes[:, 0], cols, strict=True):
        for label, members in groups.items():
            pts = sorted((_float(m[x_key]), m[col]) for m in members)
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-",
                    label=", ".join(f"{k}={v}" for k, v in zip(vary_keys[1:], label, strict=True)) or None)
        ax.set_ylabel(col)
        ax.grid(True, alpha=0.3)
        if len(groups) > 1:
            ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel(x_key)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def cmd_study(args: argparse.Namespace) -> int:
    """Run (or resume) the variants, then write ``study.csv`` and the damage curve."""
    vary = parse_vary(args.vary)
    if args.jobs < 1:
        raise ScenarioError(f"--jobs: expected >= 1, got {args.jobs}")
    if args.max_steps is not None and args.max_steps < 1:
        raise ScenarioError(f"--max-steps: expected >= 1, got {args.max_steps}")
    combos = variants(vary)
    # Validate every variant before starting any process: bad keys or values fail here, once.
    scenarios = [load_scenario(args.scenario, [*args.set, *(f"{k}={v}" for k, v in c.items())])
                 for c in combos]
    out = args.out or Path("runs") / f"study-{scenarios[0].name}"
    out.mkdir(parents=True, exist_ok=True)
    dirs = [out / variant_dirname(c) for c in combos]
    pending = [(i, cmd) for i, (c, d) in enumerate(zip(combos, dirs, strict=True))
               if (cmd := _command(args, c, d)) is not None]
    print(f"study {scenarios[0].name}: {len(combos)} variants, {len(combos) - len(pending)} already "
          f"finished, running {len(pending)} with {args.jobs} job(s)")
    running: list[tuple[int, subprocess.Popen, float]] = []
    failures = 0
    env = dict(os.environ)
    env["NUMBA_NUM_THREADS"] = str(args.threads)
    while pending or running:
        while pending and len(running) < args.jobs:
            i, cmd = pending.pop(0)
            dirs[i].mkdir(parents=True, exist_ok=True)
            log = (dirs[i] / "study.log").open("a")
            running.append((i, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env),
                            time.perf_counter()))
            log.close()
        still = []
        for i, proc, start in running:
            rc = proc.poll()
            if rc is None:
                still.append((i, proc, start))
                continue
            status = _run_status(dirs[i]) or f"exit {rc}"
            failures += rc != 0
            print(f"  {variant_dirname(combos[i])}: {status} ({time.perf_counter() - start:.1f} s)"
                  + (f", see {dirs[i] / 'study.log'}" if rc != 0 else ""))
        running = still
        if running:
            time.sleep(0.2)
    keys = [k for k, _ in vary]
    rows = []
    for c, d, scn in zip(combos, dirs, scenarios, strict=True):
        pressure = {p.name for p in getattr(scn, "probe", ()) if p.kind == "pressure"}
        row = {**c, "status": _run_status(d) or "not run", **collect(d, pressure)}
        rows.append(row)
    write_study_csv(out / "study.csv", keys, rows)
    plot = plot_damage_curve(out / "plots" / "damage_curve.png", keys, rows)
    print(f"  table : {out / 'study.csv'}")
    if plot is not None:
        print(f"  plot  : {plot}")
    return 1 if failures else 0
