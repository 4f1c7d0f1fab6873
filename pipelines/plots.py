"""PNG plots written next to the data in ``<run>/plots/`` (matplotlib, Agg backend)."""

from __future__ import annotations

import csv
import math
from importlib import resources
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors  # noqa: E402
import matplotlib.patches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402

from pipelines.output import ProbeLog  # noqa: E402
from pipelines.scenario import Scenario  # noqa: E402


def reference_table(name: str) -> list[dict[str, float]]:
    """Rows of a shipped reference CSV (comment lines start with '#')."""
    text = resources.files("pipelines.reference").joinpath(name).read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    reader = csv.DictReader(lines)
    return [{k: float(v) for k, v in row.items()} for row in reader]


def martin_moyce_reference(n2: float) -> tuple[list[float], list[float]]:
    """(T, Z) of Martin & Moyce (1952) for n^2 = 1 or 2, T as defined in the data file."""
    name = "martin_moyce_1952_n2_1.csv" if abs(n2 - 1) < 0.25 else "martin_moyce_1952_n2_2.csv"
    rows = reference_table(name)
    return [r["T"] for r in rows], [r["Z"] for r in rows]


def front_nondimensional(scn: Scenario, t: list[float], x: list[float]) -> tuple[list, list]:
    """(T, Z) of a dam-break front: Z = x/a; T = t sqrt(g/a) (n^2=1) or t sqrt(2g/a) (n^2=2)."""
    db = scn.dam_break
    a = db.column_width_m
    n2 = db.height / a
    g = scn.sph.gravity_m_s2
    scale = math.sqrt(g / a) * (math.sqrt(2.0) if abs(n2 - 2) < 0.25 else 1.0)
    return [ti * scale for ti in t], [xi / a for xi in x]


def write_plots(scn: Scenario, out_dir: Path) -> list[Path]:
    """All plots of a run: one per probe kind, and front.png with reference data for dam breaks."""
    path = out_dir / "probes.csv"
    if not path.exists():
        return []
    rows = ProbeLog.read(path)
    if not rows:
        return []
    plot_dir = out_dir / "plots"
    plot_dir.mkdir(exist_ok=True)
    t = [r[0] for r in rows]
    written = []
    kinds = {
        "pressure": ("pressure [Pa]", "pressure.png"),
        "height": ("water height [m]", "height.png"),
    }
    for kind, (label, fname) in kinds.items():
        cols = [(i + 1, p.name) for i, p in enumerate(scn.probe) if p.kind == kind]
        if not cols:
            continue
        fig, ax = plt.subplots(figsize=(7, 4))
        for i, name in cols:
            ax.plot(t, [r[i] for r in rows], label=name, lw=1)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(label)
        ax.legend(fontsize=8, ncol=2)
        ax.grid(alpha=0.3)
        ax.set_title(f"{scn.name}: {kind} probes")
        written.append(save_figure(fig, plot_dir / fname))
    fronts = [i + 1 for i, p in enumerate(scn.probe) if p.kind == "front"]
    if fronts:
        i = fronts[0]
        x = [r[i] for r in rows]
        fig, ax = plt.subplots(figsize=(6, 4))
        if scn.dam_break is not None:
            tt, zz = front_nondimensional(scn, t, x)
            ax.plot(tt, zz, "-", label="SPH")
            n2 = scn.dam_break.height / scn.dam_break.column_width_m
            rt, rz = martin_moyce_reference(n2)
            ax.plot(rt, rz, "o", mfc="none", label=f"Martin & Moyce (1952), n$^2$ = {n2:g}")
            ax.set_xlabel("T")
            ax.set_ylabel("Z = x / a")
            ax.set_xlim(0, max(rt) * 1.05)
        else:
            ax.plot(t, x, "-", label="SPH")
            ax.set_xlabel("time [s]")
            ax.set_ylabel("front position [m]")
        ax.legend()
        ax.grid(alpha=0.3)
        ax.set_title(f"{scn.name}: surge front")
        written.append(save_figure(fig, plot_dir / "front.png"))
    for drift in (write_drift_plot(scn, out_dir), write_contact_plot(scn, out_dir)):
        if drift is not None:
            written.append(drift)
    snapshot = write_particle_plot(out_dir, scn.dimension, scn.vertical_axis)
    if snapshot is not None:
        written.append(snapshot)
    return written


def write_drift_plot(scn: Scenario, out_dir: Path) -> Path | None:
    """``plots/drift_paths.png``: plan view (x, y) of the paths of free hollow boxes (houses).

    Paths come from the ``<name>_x``, ``<name>_y`` columns of probes.csv (start: circle, end:
    square); fixed and hollow bodies are drawn as their start footprints (fixed: grey), the tank
    as its outline. 3-D runs only (a 2-D run has no plan view); None if there is no house.
    """
    houses = [b for b in scn.body if b.motion == "free" and b.shape == "hollow-box"]
    path = out_dir / "probes.csv"
    if scn.dimension != 3 or not houses or not path.exists():
        return None
    with path.open() as f:
        header = next(csv.reader(f), [])
    rows = ProbeLog.read(path)
    if not rows:
        return None
    col = {name: i for i, name in enumerate(header)}
    fig, ax = plt.subplots(figsize=(9, 4))
    lo, hi = scn.tank.lower_m, scn.tank.upper_m
    ax.add_patch(matplotlib.patches.Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1],
                                              fill=False, ec="k", lw=1))
    for b in scn.body:
        if b.shape not in ("box", "hollow-box") or b.motion == "prescribed":
            continue
        fixed = b.motion == "fixed"
        ax.add_patch(matplotlib.patches.Rectangle(
            (b.lower_m[0], b.lower_m[1]), b.upper_m[0] - b.lower_m[0], b.upper_m[1] - b.lower_m[1],
            fc="0.6" if fixed else "none", ec="0.4", ls="-" if fixed else ":", lw=1))
        if fixed:
            ax.text(0.5 * (b.lower_m[0] + b.upper_m[0]), 0.5 * (b.lower_m[1] + b.upper_m[1]),
                    b.name, ha="center", va="center", fontsize=7)
    for b in houses:
        if f"{b.name}_x" not in col:
            continue
        x = [r[col[f"{b.name}_x"]] for r in rows]
        y = [r[col[f"{b.name}_y"]] for r in rows]
        (line,) = ax.plot(x, y, "-", lw=1.5, label=b.name)
        ax.plot(x[0], y[0], "o", color=line.get_color())
        ax.plot(x[-1], y[-1], "s", color=line.get_color())
    ax.set_aspect("equal")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"{scn.name}: drift paths of the house centres (plan view, t = 0 to "
                 f"{rows[-1][0]:.2f} s)")
    plot_dir = out_dir / "plots"
    plot_dir.mkdir(exist_ok=True)
    return save_figure(fig, plot_dir / "drift_paths.png")


def write_contact_plot(scn: Scenario, out_dir: Path) -> Path | None:
    """``plots/contact_forces.png``: DEM impact forces of a run with houses (free hollow boxes).

    The ``<body>_contact_n`` columns: peak contact force from other bodies per probe interval,
    in kN.
    """
    if not any(b.motion == "free" and b.shape == "hollow-box" for b in scn.body):
        return None
    path = out_dir / "probes.csv"
    if not path.exists():
        return None
    with path.open() as f:
        header = next(csv.reader(f), [])
    rows = ProbeLog.read(path)
    cols = [(i, name[:-len("_contact_n")]) for i, name in enumerate(header)
            if name.endswith("_contact_n") and not name.endswith("_wall_contact_n")]
    if not rows or not cols:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    t = [r[0] for r in rows]
    for i, name in cols:
        ax.plot(t, [r[i] / 1e3 for r in rows], lw=1, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("peak contact force from other bodies [kN]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(f"{scn.name}: DEM impact forces (peak per probe interval)")
    plot_dir = out_dir / "plots"
    plot_dir.mkdir(exist_ok=True)
    return save_figure(fig, plot_dir / "contact_forces.png")


def write_particle_plot(out_dir: Path, dim: int, vertical: int) -> Path | None:
    """``plots/particles.png``: the last snapshot, fluid coloured by pressure, solids in grey.

    3-D runs are shown as a side view (x against the vertical axis).
    """
    import h5py
    import numpy as np

    path = out_dir / "particles.h5"
    if not path.exists():
        return None
    with h5py.File(path) as f:
        if "fluid" not in f or not len(f["fluid"]):
            return None
        last = sorted(f["fluid"].keys())[-1]
        g = f["fluid"][last]
        pos, pressure, t = g["position"][:], g["pressure"][:], float(g.attrs["time_s"])
        sgrp = f["solid_moving"][last] if "solid_moving" in f and last in f["solid_moving"] else (
            f["solid"] if "solid" in f else None)
        spos = sgrp["position"][:] if sgrp is not None else np.zeros((0, 3))
    fig, ax = plt.subplots(figsize=(8, 4))
    size = max(0.5, 4000.0 / max(len(pos), 1) ** 0.75)
    ax.scatter(spos[:, 0], spos[:, vertical], s=size, c="0.6", marker="s", lw=0)
    # colour limits from the 2nd-98th percentiles: single-particle pressure spikes at a splashing
    # front would otherwise wash out the field
    lo, hi = (np.percentile(pressure, [2, 98]) if len(pressure) else (0.0, 1.0))
    sc = ax.scatter(pos[:, 0], pos[:, vertical], s=size, c=pressure, cmap="viridis", lw=0,
                    vmin=lo, vmax=max(hi, lo + 1e-9))
    fig.colorbar(sc, ax=ax, label="pressure [Pa]")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]" if dim == 2 else "z [m]")
    ax.set_title(f"t = {t:.3f} s" + ("" if dim == 2 else " (side view)"))
    plot_dir = out_dir / "plots"
    plot_dir.mkdir(exist_ok=True)
    return save_figure(fig, plot_dir / "particles.png")


def save_figure(fig, path: Path) -> Path:
    """Lay out, write ``path`` (PNG) through a temporary file and an atomic rename, close."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.tight_layout()
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)
    return path


def plot_drag_vs_re(table: Path, path: Path, body: str = "cylinder") -> Path:
    """Measured C_d vs Re over the reference curve and its +-10 % band (log-log).

    Args:
        table: CSV with columns Re, Cd and optionally Cd_corrected (``pipelines.drag_study``
            ``write_table``: ``bench/drag_vs_re.py`` and the drag validation tests).
        path: PNG to write.
        body: "cylinder" (Dennis & Chang 1970, doi:10.1017/S0022112070001428) or "sphere"
            (Clift-Gauvin correlation, Clift, Grace & Weber 1978).
    """
    from coupling.drag import clift_gauvin, reference_at, reference_cylinder

    rows = [r for r in table.read_text().splitlines() if r and not r.startswith("#")]
    data = list(csv.DictReader(rows))
    dim = 3 if body == "sphere" else 2
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    if body == "sphere":
        re_ref = [10 ** (k / 20.0) for k in range(-20, 61)]
        ax.plot(re_ref, [clift_gauvin(r) for r in re_ref], "k-", label="Clift-Gauvin (1978)")
    else:
        re_ref, cd_ref = reference_cylinder()
        re_ref = list(re_ref)
        ax.plot(re_ref, cd_ref, "ko-", label="Dennis & Chang (1970)")
    ax.fill_between(re_ref, [0.9 * reference_at(r, dim) for r in re_ref],
                    [1.1 * reference_at(r, dim) for r in re_ref], color="0.85",
                    label="reference +-10 %")
    re = [float(r["Re"]) for r in data]
    raw = [float(r["Cd"]) for r in data]
    corrected = [float(r["Cd_corrected"]) for r in data if r.get("Cd_corrected")]
    if data and corrected and corrected != raw:
        ax.plot(re, raw, "rs", mfc="none", label="SPH-DEM, raw")
        ax.plot(re, corrected, "rs", label="SPH-DEM, blockage-corrected (Allen & Vincenti 1944)")
    elif data:
        ax.plot(re, raw, "rs", label="SPH-DEM (periodic cell)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    if body == "cylinder":  # less than a decade: label the values themselves
        ax.set_xticks([10, 15, 20, 30, 40])
        ax.set_yticks([1.0, 1.5, 2.0, 3.0, 4.0])
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))  # 0.1, not 0
        axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("Re = U D / nu")
    ax.set_ylabel("C_d")
    ax.set_title(f"{body} drag vs Reynolds number (periodic cell, fringe inflow)", fontsize=9)
    ax.legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, path)


#: colours of the solid families in the particle views (bodies cycle through ``BODY_COLOURS``)
WALL_COLOUR, OBSTACLE_COLOUR = "0.72", "0.45"
BODY_COLOURS = ("tab:red", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
                "tab:cyan", "tab:green")
#: fragments of a broken structure (label k >= 1 of ``particles.h5`` ``fragment``), heaviest
#: first, cycling; loose particles (label 0) in ``LOOSE_COLOUR``, a family of their own
FRAGMENT_COLOURS = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02",
                    "#a6761d")  # matplotlib's Dark2: none of them a body colour
LOOSE_COLOUR = "#3f007d"  # dark purple (not a grey: the axes and text are black)
#: fragments named in the legend; the lighter ones share one entry
LEGEND_FRAGMENTS = 6


def solid_families(scn: Scenario, position, margin_m: float | None = None):
    """Label each solid particle by the scenario item whose start geometry holds it.

    Args:
        scn: the scenario (its ``body`` and ``obstacle`` lists).
        position: (n, 3) solid particle positions at the first snapshot [m].
        margin_m: tolerance around each shape [m]; default a quarter particle spacing (body
            particles sit at cell centres, >= dx/2 inside their shape, wall particles dx/2
            outside the tank, so a floor under a body stays out of it).

    Returns:
        ``(labels (n,), names)``: label k >= 0 is ``names[k]`` (bodies first, then obstacles);
        -1 are the tank walls. The first matching item wins.
    """
    import numpy as np

    p = np.asarray(position, float)
    dim = scn.dimension
    if margin_m is None:
        margin_m = 0.25 * scn.sph.particle_spacing_m
    labels = np.full(len(p), -1, dtype=np.int64)
    names = []
    items = [(b.name or f"body {i}", b.shape, b) for i, b in enumerate(scn.body)]
    items += [(o.name or f"obstacle {i}", "box", o) for i, o in enumerate(scn.obstacle)]
    for k, (name, shape, item) in enumerate(items):
        names.append(name)
        if shape in ("box", "hollow-box"):
            lo = np.asarray(item.lower_m, float) - margin_m
            hi = np.asarray(item.upper_m, float) + margin_m
            inside = np.all((p[:, :dim] >= lo) & (p[:, :dim] <= hi), axis=1)
        else:
            c = np.asarray(item.center_m, float)
            planar = 2 if shape == "cylinder" else dim
            d2 = ((p[:, :planar] - c[:planar]) ** 2).sum(axis=1)
            inside = d2 <= (item.radius_m + margin_m) ** 2
            if shape == "cylinder" and dim == 3:
                inside &= np.abs(p[:, 2] - c[2]) <= 0.5 * item.length_m + margin_m
        labels[inside & (labels < 0)] = k
    return labels, names


def _snapshot_keys(f, times: list[float] | None) -> list[str]:
    """Keys of the last snapshot, or of the snapshots nearest the given times."""
    keys = sorted(f["fluid"].keys())
    if not times:
        return keys[-1:]
    at = [float(f["fluid"][k].attrs["time_s"]) for k in keys]
    return sorted({keys[min(range(len(keys)), key=lambda i: abs(at[i] - t))] for t in times})


def write_particle_views(scn: Scenario, out_dir: Path,
                         times: list[float] | None = None) -> list[Path]:
    """Top and side views of snapshots, each particle family in its own colour.

    Fluid by speed (2nd-98th percentile colour range), tank walls light grey, obstacles dark
    grey, each body its own colour (labelled from its start geometry, followed through the
    snapshots by particle id); the particles of a broken structure by their ``fragment`` label
    (``particles.h5``), each fragment its own colour and the loose particles dark purple. 2-D runs
    have the side view only. Files: ``plots/particles_top.png`` and ``plots/particles_side.png``
    for the last snapshot, ``..._t<time>.png`` for each of ``times`` [s] (nearest snapshot).
    """
    import h5py

    path = out_dir / "particles.h5"
    if not path.exists():
        return []
    written = []
    vertical = scn.vertical_axis
    views = [("side", 0, vertical)] + ([("top", 0, 1)] if scn.dimension == 3 else [])
    with h5py.File(path) as f:
        if "fluid" not in f or not len(f["fluid"]):
            return []
        names, frames = _snapshot_frames(scn, f, _snapshot_keys(f, times))
        for t, pos, speed, spos, slab, frag in frames:
            suffix = "" if not times else f"_t{t:g}"
            for view, h, v in views:
                fig = _particle_view(scn, pos, speed, spos, slab, names, h, v, t, view, frag)
                name = f"particles_{view}{suffix}.png"
                written.append(save_figure(fig, _plot_dir(out_dir) / name))
    return written


def _snapshot_frames(scn: Scenario, f, keys: list[str]):
    """``(names, frames)``: the solid family names and, per snapshot key, ``(t, fluid position,
    fluid speed, solid position, solid family label, fragment label or None)``.

    Solid families come from the start geometry (``solid_families`` of the first snapshot's
    solids), followed by particle id.
    """
    import numpy as np

    moving = "solid_moving" in f and len(f["solid_moving"])
    if "solid" in f:  # written once, at the first snapshot (the solids did not move yet)
        first = f["solid"]
    elif moving:
        first = f["solid_moving"][sorted(f["solid_moving"].keys())[0]]
    else:
        first = None
    start = first["position"][:] if first is not None else np.zeros((0, 3))
    start_ids = first["id"][:] if first is not None else np.zeros(0, np.int64)
    labels, names = solid_families(scn, start)
    label_of = dict(zip(start_ids.tolist(), labels.tolist(), strict=True))
    frames = []
    for key in keys:
        g = f["fluid"][key]
        pos, speed = g["position"][:], np.linalg.norm(g["velocity"][:], axis=1)
        sg = f["solid_moving"][key] if moving and key in f["solid_moving"] else first
        spos = sg["position"][:] if sg is not None else np.zeros((0, 3))
        slab = (np.array([label_of.get(i, -1) for i in sg["id"][:].tolist()], np.int64)
                if sg is not None else np.zeros(0, np.int64))
        frag = sg["fragment"][:] if sg is not None and "fragment" in sg else None
        frames.append((float(g.attrs["time_s"]), pos, speed, spos, slab, frag))
    return names, frames


def chain_times(damage: dict) -> tuple[float, float, float] | None:
    """Times [s] of the three pictures of the chain of destruction from ``damage.json``.

    Before the failure (0.2 s before the hand-over, or 0), at the failure (the hand-over) and
    after the impact (0.1 s after the end of the first impact of the structure's pieces on a
    struck body, else the run's end); None without a hand-over.
    """
    ho = damage.get("handover")
    if not ho:
        return None
    t_fail = float(ho["time_s"])
    hits = [i for i in damage.get("impacts", []) if i["start_s"] >= t_fail]
    t_end = float(damage.get("time_s", t_fail))
    after = min(t_end, min((i["end_s"] for i in hits), default=t_end) + 0.1)
    return max(0.0, t_fail - 0.2), t_fail, after


def write_chain_figure(scn: Scenario, out_dir: Path,
                       times: list[float] | None = None) -> Path | None:
    """``plots/chain.png``: side views of the run at three moments, fragments coloured.

    Default moments from ``damage.json`` (``chain_times``: before the failure, at the
    hand-over, after the first impact), each the nearest snapshot of ``particles.h5`` (at or
    after the hand-over for the second); one panel per moment, as ``write_particle_views``
    draws it (fluid by speed, each fragment of the broken structure its own colour, loose
    particles dark purple). None if the run has no snapshots or no hand-over and no ``times``.
    """
    import json

    import h5py
    import numpy as np

    path = out_dir / "particles.h5"
    if not path.exists():
        return None
    captions = ["before the failure", "at the failure (hand-over)", "after the impact"]
    if times is None:
        damage = out_dir / "damage.json"
        at = chain_times(json.loads(damage.read_text())) if damage.exists() else None
        if at is None:
            return None
        times = list(at)
    else:
        captions = [f"t = {t:g} s" for t in times]
    with h5py.File(path) as f:
        if "fluid" not in f or not len(f["fluid"]):
            return None
        keys = sorted(f["fluid"].keys())
        at = np.array([float(f["fluid"][k].attrs["time_s"]) for k in keys])
        chosen = []
        for k, t in enumerate(times):
            if k == 1 and len(times) == 3 and captions[1].startswith("at the"):
                later = np.flatnonzero(at >= t - 1e-9)  # the first snapshot of the broken wall
                i = int(later[0]) if later.size else len(keys) - 1
            else:
                i = int(np.argmin(np.abs(at - t)))
            chosen.append(keys[i])
        names, frames = _snapshot_frames(scn, f, chosen)
    vertical = scn.vertical_axis
    fig, axes = plt.subplots(len(frames), 1, figsize=(9.0, 3.1 * len(frames)), squeeze=False)
    for ax, caption, (t, pos, speed, spos, slab, frag) in zip(axes[:, 0], captions, frames,
                                                              strict=True):
        _particle_view(scn, pos, speed, spos, slab, names, 0, vertical, t, "side", frag, ax=ax)
        ax.set_title(f"{scn.name}: {caption}, t = {t:.2f} s (side view)", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, _plot_dir(out_dir) / "chain.png")


def _draw_fragments(ax, spos, fragment, h, v, size) -> None:
    """Fragments (label k >= 1) in ``FRAGMENT_COLOURS``, loose particles (0) in ``LOOSE_COLOUR``."""
    import numpy as np

    loose = fragment == 0
    if loose.any():
        ax.scatter(spos[loose, h], spos[loose, v], s=size, c=LOOSE_COLOUR, marker="o", lw=0,
                   label=f"loose ({int(loose.sum())})")
    for k in np.unique(fragment[fragment > 0]):
        mine = fragment == k
        label = (f"fragment {k}" if k <= LEGEND_FRAGMENTS
                 else f"fragments > {LEGEND_FRAGMENTS}" if k == LEGEND_FRAGMENTS + 1 else None)
        ax.scatter(spos[mine, h], spos[mine, v], s=size,
                   c=FRAGMENT_COLOURS[(k - 1) % len(FRAGMENT_COLOURS)], marker="s", lw=0,
                   label=label)


def _plot_dir(out_dir: Path) -> Path:
    plot_dir = out_dir / "plots"
    plot_dir.mkdir(exist_ok=True)
    return plot_dir


def _particle_view(scn, pos, speed, spos, slab, names, h, v, t, view, fragment=None, ax=None):
    """One view: walls, then fluid by speed, then obstacles and bodies, then fragments on top.

    ``fragment``: (ns,) labels of ``particles.h5`` (-1 none, 0 loose, k >= 1 fragment k) or
    None. ``ax``: draw into this axes (no colour bar, no new figure); returns the figure.
    """
    import numpy as np

    if fragment is None:
        fragment = np.full(len(spos), -1, np.int64)
    every = np.vstack([pos, spos]) if len(spos) else pos
    pad = 2.0 * scn.sph.particle_spacing_m  # the wall layers lie outside the tank box
    lo, hi = every.min(axis=0) - pad, every.max(axis=0) + pad
    width = 9.0
    aspect = (hi[v] - lo[v]) / max(hi[h] - lo[h], 1e-12)
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(width, float(np.clip(width * aspect + 1.2, 2.5, 9.0))))
    else:
        fig = ax.figure
    n_all = max(len(pos) + len(spos), 1)
    size = max(0.3, 4000.0 / n_all ** 0.75)
    walls = slab < 0
    if spos.shape[1] == 3 and scn.dimension == 3:
        # the wall layers in front of and behind the view plane would hide everything
        depth = 3 - h - v
        walls &= ((spos[:, depth] >= scn.tank.lower_m[depth])
                  & (spos[:, depth] <= scn.tank.upper_m[depth]))
    ax.scatter(spos[walls, h], spos[walls, v], s=size, c=WALL_COLOUR, marker="s", lw=0)
    vmin, vmax = (np.percentile(speed, [2, 98]) if len(speed) else (0.0, 1.0))
    order = np.argsort(pos[:, 3 - h - v]) if view == "top" and pos.shape[1] == 3 else slice(None)
    water = matplotlib.colors.ListedColormap(plt.get_cmap("Blues")(np.linspace(0.3, 1.0, 256)))
    sc = ax.scatter(pos[order, h], pos[order, v], s=size, c=speed[order], cmap=water, lw=0,
                    vmin=vmin, vmax=max(vmax, vmin + 1e-9))
    if own:
        fig.colorbar(sc, ax=ax, label="fluid speed [m/s]", shrink=0.9)
    n_bodies = len(scn.body)
    for k, name in enumerate(names):
        mine = (slab == k) & (fragment < 0)
        if not mine.any():
            continue
        colour = BODY_COLOURS[k % len(BODY_COLOURS)] if k < n_bodies else OBSTACLE_COLOUR
        ax.scatter(spos[mine, h], spos[mine, v], s=1.5 * size, c=colour, marker="s", lw=0,
                   label=name)
    _draw_fragments(ax, spos, fragment, h, v, 1.5 * size)
    if any((slab == k).any() for k in range(len(names))) or (fragment >= 0).any():
        ax.legend(fontsize=7, loc="upper right", markerscale=max(1.0, 6.0 / size))
    ax.set_aspect("equal")
    ax.set_xlim(lo[h], hi[h])
    ax.set_ylim(lo[v], hi[v])
    ax.set_xlabel(f"{'xyz'[h]} [m]")
    ax.set_ylabel(f"{'xyz'[v]} [m]")
    ax.set_title(f"{scn.name}: t = {t:.3f} s, {view} view")
    return fig
