"""Run-directory outputs: atomic files, probes.csv, ParaView snapshots (XDMF + HDF5), checkpoints.

Every file a user reads is written atomically (temporary file in the same directory, then rename),
so a killed run never leaves a half-written run.json, XDMF index or checkpoint. ``particles.h5``
grows snapshot by snapshot; the XDMF index lists only snapshots that were completely written.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from sph_core.system import ParticleSet


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """Atomic text write."""
    atomic_write_bytes(path, text.encode())


def atomic_write_json(path: Path, data: Any) -> None:
    """Atomic JSON write (indented, keys in insertion order)."""
    atomic_write_text(path, json.dumps(data, indent=2, default=_json_default) + "\n")


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def provenance() -> dict[str, Any]:
    """Git revision of the source tree and versions of the packages a result depends on."""
    root = Path(__file__).resolve().parent.parent
    try:
        rev = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
            timeout=10, check=False,
        ).stdout.strip() or "unknown"
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=False,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev, dirty = "unknown", ""
    versions = {}
    for pkg in ("tsunami-damage", "numpy", "numba", "h5py", "dolfinx-solver-real", "gmsh",
                "mpi4py", "meshio", "matplotlib", "rich", "numba-cuda"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            continue
    return {"git_revision": rev, "git_dirty": bool(dirty), "versions": versions}


class ProbeLog:
    """``probes.csv``: ``time_s`` then one column per probe, one row per sample, SI units.

    On a resume (``resume_time`` given) the rows up to that time are kept, or exactly the first
    ``keep_rows`` rows when the checkpoint recorded how many had been written (a run stopped
    after the checkpoint may have appended a last sample at its stop time). ``rows`` counts the
    data rows in the file.
    """

    def __init__(self, path: Path, names: list[str], resume_time: float | None = None,
                 keep_rows: int | None = None) -> None:
        self.path = path
        header = ["time_s", *names]
        kept = []
        if resume_time is not None and path.exists() and keep_rows is not None:
            # verbatim, and never parsing what a kill may have left half-written after them
            with path.open() as f:
                kept = f.readlines()[1:1 + keep_rows]
            atomic_write_text(path, ",".join(header) + "\n" + "".join(kept))
        elif resume_time is not None and path.exists():
            rows = self.read(path)
            kept = [r for r in rows if r[0] <= resume_time + 1e-12]
            text = ",".join(header) + "\n" + "".join(_csv_row(r) for r in kept)
            atomic_write_text(path, text)
        else:
            atomic_write_text(path, ",".join(header) + "\n")
        self.rows = len(kept)
        self._file = path.open("a", newline="")

    @staticmethod
    def read(path: Path) -> list[list[float]]:
        """All data rows of a probes.csv."""
        with Path(path).open() as f:
            reader = csv.reader(f)
            next(reader, None)
            return [[float(x) for x in row] for row in reader if row]

    def write(self, time_s: float, values: list[float]) -> None:
        """Append one sample (flushed, so an interrupted run keeps its rows)."""
        self._file.write(_csv_row([time_s, *values]))
        self._file.flush()
        self.rows += 1

    def close(self) -> None:
        """Close the file."""
        self._file.close()


def _csv_row(values: list[float]) -> str:
    return ",".join(repr(float(v)) for v in values) + "\n"


class SnapshotWriter:
    """Particle snapshots in ``particles.h5`` with a ``particles.xdmf`` index for ParaView.

    Layout: ``/fluid/<k>/{position,velocity,density,pressure,id}`` per snapshot k and
    ``/solid/{position,id}`` once (fixed solids) or per snapshot (moving solids,
    ``/solid_moving/<k>/...``, with per-solid extras such as ``fragment``: the fragment label of
    a broken structure, ``DamageMonitor.solid_fragment_labels``). A resume keeps the snapshots up
    to ``resume_time``, or exactly the first ``keep_count`` when given. The XDMF index gives
    each snapshot its own particle counts (the sink deletes fluid).
    """

    def __init__(self, out_dir: Path, dim: int, resume_time: float | None = None,
                 keep_count: int | None = None) -> None:
        self.h5_path = out_dir / "particles.h5"
        self.xdmf_path = out_dir / "particles.xdmf"
        self.dim = dim
        self.times: list[float] = []
        # per snapshot: (fluid count, solid count, solid group, solid extras) for the index
        self.grids: list[tuple[int, int, str, tuple[str, ...]]] = []
        if resume_time is not None and self.h5_path.exists():
            try:
                self._trim(resume_time, keep_count)
            except OSError:
                # killed while a snapshot was being written: HDF5 cannot always reopen the file;
                # keep it aside and go on with a new one (the run state is in the checkpoint)
                os.replace(self.h5_path, self.h5_path.with_suffix(".h5.damaged"))
                self.times = []
                self.grids = []
        elif self.h5_path.exists():
            self.h5_path.unlink()

    def _trim(self, resume_time: float, keep_count: int | None) -> None:
        """Drop the snapshots a resumed run writes again; ``times`` lists the kept ones."""
        with h5py.File(self.h5_path, "a") as f:
            def stale(key: str, group: str) -> bool:
                if keep_count is not None:
                    return int(key) >= keep_count
                return float(f[group][key].attrs["time_s"]) > resume_time + 1e-12

            for key in list(f.get("solid_moving", {}).keys()):
                if stale(key, "solid_moving"):
                    del f["solid_moving"][key]
            kept = []
            for key in list(f.get("fluid", {}).keys()):
                if stale(key, "fluid"):
                    del f["fluid"][key]
                else:
                    kept.append((float(f["fluid"][key].attrs["time_s"]), key))
            for t, key in sorted(kept):
                self.times.append(t)
                moving = f.get("solid_moving", {})
                sg = f"solid_moving/{key}" if key in moving else "solid"
                ns = len(f[sg]["id"]) if sg in f else 0
                extras = tuple(n for n in SOLID_EXTRAS if sg in f and n in f[sg])
                self.grids.append((len(f["fluid"][key]["id"]), ns, sg, extras))

    def write(self, time_s: float, fluid: ParticleSet, solids: ParticleSet, solids_move: bool,
              extra: dict[str, np.ndarray] | None = None,
              solid_extra: dict[str, np.ndarray] | None = None) -> None:
        """Append one snapshot and rewrite the XDMF index atomically.

        Args:
            time_s: snapshot time [s]; fluid, solids: host particle sets.
            solids_move: solids are written with every snapshot (else once).
            extra: per-fluid-particle arrays, (nf,) each.
            solid_extra: per-solid-particle arrays of moving solids, (ns,) each, names from
                ``SOLID_EXTRAS``.
        """
        k = len(self.times)
        name = f"{k:06d}"
        with h5py.File(self.h5_path, "a") as f:
            g = f.require_group("fluid").create_group(name)
            g.attrs["time_s"] = time_s
            g["position"] = fluid.position.T
            g["velocity"] = fluid.velocity.T
            g["density"] = fluid.density
            g["pressure"] = fluid.pressure
            g["id"] = fluid.ids
            for key, arr in (extra or {}).items():
                g[key] = arr
            solid_group = "solid"
            extras: tuple[str, ...] = ()
            if solids_move:
                sg = f.require_group("solid_moving").create_group(name)
                sg.attrs["time_s"] = time_s
                sg["position"] = solids.position.T
                sg["velocity"] = solids.velocity.T
                sg["pressure"] = solids.pressure
                sg["id"] = solids.ids
                for key, arr in (solid_extra or {}).items():
                    assert key in SOLID_EXTRAS and len(arr) == solids.count, key
                    sg[key] = arr
                solid_group = f"solid_moving/{name}"
                extras = tuple(solid_extra or {})
            elif "solid" not in f:
                sg = f.create_group("solid")
                sg["position"] = solids.position.T
                sg["pressure"] = solids.pressure
                sg["id"] = solids.ids
            f.flush()
        self.times.append(time_s)
        self.grids.append((fluid.count, solids.count, solid_group, extras))
        self._write_index(extra or {})

    def _write_index(self, extra: dict) -> None:
        h5 = self.h5_path.name
        steps = []
        for k, (t, (nf, ns, sgroup, sextra)) in enumerate(zip(self.times, self.grids,
                                                              strict=True)):
            name = f"{k:06d}"
            fluid_attrs = "".join(
                _attr(n, f"fluid/{name}/{n}", nf, c)
                for n, c in (("velocity", 3), ("density", 1), ("pressure", 1), ("id", 1))
            ) + "".join(_attr(n, f"fluid/{name}/{n}", nf, 1) for n in extra)
            steps.append(
                f'    <Grid Name="t{name}" GridType="Collection" CollectionType="Spatial">\n'
                f'      <Time Value="{t!r}"/>\n'
                + _grid("fluid", f"fluid/{name}/position", nf, h5, fluid_attrs)
                + _grid("solid", f"{sgroup}/position", ns, h5,
                        _attr("pressure", f"{sgroup}/pressure", ns, 1)
                        + "".join(_attr(n, f"{sgroup}/{n}", ns, 1) for n in sextra))
                + "    </Grid>\n"
            )
        text = (
            '<?xml version="1.0" ?>\n<Xdmf Version="3.0">\n <Domain>\n'
            '  <Grid Name="particles" GridType="Collection" CollectionType="Temporal">\n'
            + "".join(steps)
            + "  </Grid>\n </Domain>\n</Xdmf>\n"
        )
        atomic_write_text(self.xdmf_path, text.replace("@H5@", h5))


#: per-solid-particle arrays a snapshot of moving solids may carry (integer labels)
SOLID_EXTRAS = ("fragment",)


def _grid(name: str, pos: str, n: int, h5: str, attrs: str) -> str:
    return (
        f'      <Grid Name="{name}" GridType="Uniform">\n'
        f'        <Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>\n'
        f'        <Geometry GeometryType="XYZ">\n'
        f'          <DataItem Dimensions="{n} 3" NumberType="Float" Precision="8" Format="HDF">'
        f"@H5@:/{pos}</DataItem>\n"
        f"        </Geometry>\n{attrs}      </Grid>\n"
    )


def _attr(name: str, path: str, n: int, comps: int) -> str:
    kind = "Vector" if comps == 3 else "Scalar"
    dims = f"{n} 3" if comps == 3 else f"{n}"
    number = "Int" if name in ("id", *SOLID_EXTRAS) else "Float"
    return (
        f'        <Attribute Name="{name}" AttributeType="{kind}" Center="Node">\n'
        f'          <DataItem Dimensions="{dims}" NumberType="{number}" Precision="8" Format="HDF">'
        f"@H5@:/{path}</DataItem>\n        </Attribute>\n"
    )


#: layout of ``checkpoint.npz``; a checkpoint of another version is refused on ``--restart``.
#: 2: coupling, DEM and damage-monitor state, probe/snapshot counts, scenario fingerprint.
CHECKPOINT_VERSION = 2


def scenario_fingerprint(scenario: dict[str, Any]) -> str:
    """SHA-256 of the resolved scenario (canonical JSON), stored in every checkpoint."""
    import hashlib

    text = json.dumps(scenario, sort_keys=True, default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()


def save_checkpoint(path: Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Atomically write a checkpoint: named arrays and a JSON-able ``meta`` dict.

    Floats in ``meta`` go through ``repr`` (JSON), so they read back bitwise.
    """
    import io

    buf = io.BytesIO()
    text = json.dumps(meta, default=_json_default)
    np.savez(buf, __meta__=np.frombuffer(text.encode(), dtype=np.uint8), **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Arrays and meta of a checkpoint written by ``save_checkpoint``."""
    with np.load(path) as data:
        meta = json.loads(bytes(data["__meta__"]).decode())
        arrays = {k: data[k].copy() for k in data.files if k != "__meta__"}
    return arrays, meta
