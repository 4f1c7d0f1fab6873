"""Drag coefficient vs Reynolds number of the drag scenarios, one run per Re, runs in parallel.

``cylinder-drag-2d`` and ``sphere-drag-3d`` put a fixed body of solid particles in a periodic box
whose fringe band relaxes the flow to the free stream U (``coupling.drag``). ``measure_drag``
runs one Reynolds number and returns C_d, raw and corrected for the lateral blockage of the cell
(2-D: Allen & Vincenti 1944, ``coupling.drag.blockage_corrected_cd``; 3-D: none), with the
reference value and the errors; ``measure_drag_many`` runs several Reynolds numbers in separate
processes (one numba thread each: the runs are independent, and one thread per run scales better
than two threads on one run). ``write_table`` writes the rows as CSV (the input of
``pipelines.plots.plot_drag_vs_re``).

The run length is the scenario's ``time.t_end_s`` unless given (in D/U); C_d is the mean over its
last ``AVERAGE_FRACTION`` (the first third is the start-up from uniform flow: the wake forms and
the impulsive start's pressure waves decay).

References:
    Dennis & Chang (1970), J. Fluid Mech. 42(3), 471-489, doi:10.1017/S0022112070001428.
    Clift, Grace & Weber (1978), Bubbles, Drops, and Particles, Academic Press.
    Allen & Vincenti (1944), NACA Report 782.
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from coupling.drag import blockage_corrected_cd, reference_at, run_drag
from pipelines.coupled_case import build_coupled_case, round_body_diameter
from pipelines.scenario import load_scenario

#: built-in scenario of each body
SCENARIOS = {"cylinder": "cylinder-drag-2d", "sphere": "sphere-drag-3d"}
#: C_d is averaged over this last fraction of the run
AVERAGE_FRACTION = 2.0 / 3.0
#: columns of ``write_table`` (``plot_drag_vs_re`` reads Re, Cd, Cd_corrected)
COLUMNS = ("Re", "Cd", "Cd_corrected", "reference", "error", "error_corrected", "D_over_dx",
           "box_D", "fringe_D", "particles", "steps", "t_end_D_U", "average_from_D_U",
           "mean_velocity_m_s", "wall_s", "backend", "overrides")


def measure_drag(body: str, re: float, overrides: tuple[str, ...] = (),
                 t_end_units: float | None = None, backend: str = "cpu", log=None) -> dict:
    """One run of the ``body`` scenario at Reynolds number ``re``; returns a ``COLUMNS`` row.

    Args:
        body: "cylinder" or "sphere".
        re: Reynolds number U D / nu (``coupling.reynolds_number``).
        overrides: scenario ``--set`` strings (cell, spacing ...).
        t_end_units: run length in D/U (None: the scenario's ``time.t_end_s``).
        backend: "cpu" or "cuda" (the whole coupled step on the GPU).
        log: optional callable(t, C_d of the window so far), as in ``run_drag``.
    """
    scn = load_scenario(SCENARIOS[body], [f"coupling.reynolds_number={re}", *overrides])
    system = build_coupled_case(scn).system(backend=backend)
    d = round_body_diameter(scn)
    u = abs(scn.coupling.hold_mean_velocity_m_s[0])
    t_end = scn.time.t_end_s if t_end_units is None else t_end_units * d / u
    average_from = (1.0 - AVERAGE_FRACTION) * t_end
    k = [b.name for b in system.bodies].index(scn.body[0].name)
    start = time.perf_counter()
    r = run_drag(system, k, d, u, scn.sph.rho0_kg_m3, t_end, average_from, log=log)
    box = [hi - lo for lo, hi in zip(scn.tank.lower_m, scn.tank.upper_m, strict=True)]
    # 2-D: the lateral period W acts as a slip channel of width W (coupling.drag)
    corrected = blockage_corrected_cd(r["cd"], d, box[1]) if scn.dimension == 2 else r["cd"]
    reference = reference_at(re, scn.dimension)
    return {
        "Re": re, "Cd": r["cd"], "Cd_corrected": corrected, "reference": reference,
        "error": r["cd"] / reference - 1.0, "error_corrected": corrected / reference - 1.0,
        "D_over_dx": d / scn.sph.particle_spacing_m,
        "box_D": "x".join(f"{b / d:g}" for b in box),
        "fringe_D": scn.coupling.fringe_length_m / d,
        "particles": system.fluid.count + system.solids.count, "steps": r["steps"],
        "t_end_D_U": t_end * u / d, "average_from_D_U": average_from * u / d,
        "mean_velocity_m_s": r["mean_velocity"], "wall_s": time.perf_counter() - start,
        "overrides": " ".join(overrides), "backend": backend,
    }


def _one_thread() -> None:
    import numba

    numba.set_num_threads(1)


def _measure_job(job: tuple) -> dict:
    return measure_drag(*job)


def measure_drag_many(body: str, reynolds: list[float], overrides: tuple[str, ...] = (),
                      t_end_units: float | None = None, workers: int = 1,
                      backend: str = "cpu") -> list[dict]:
    """``measure_drag`` at every Reynolds number, ``workers`` runs at a time; rows in order.

    With ``workers`` > 1 the runs go to fresh (spawned) processes with one numba thread each;
    the results do not depend on it (the SPH step is thread-count independent).
    """
    jobs = [(body, float(re), tuple(overrides), t_end_units, backend) for re in reynolds]
    if workers <= 1 or len(jobs) == 1:
        return [_measure_job(j) for j in jobs]
    context = multiprocessing.get_context("spawn")  # no fork of a process with numba threads
    try:
        pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=context,
                                   initializer=_one_thread)
    except (OSError, NotImplementedError):  # no process support here (e.g. no /dev/shm)
        return [_measure_job(j) for j in jobs]
    with pool:
        return list(pool.map(_measure_job, jobs))


def write_table(rows: list[dict], path: Path, append: bool = False) -> Path:
    """Write ``rows`` as CSV with the ``COLUMNS`` header; returns ``path``.

    ``append``: after the rows already in ``path``. Atomic: a temporary file renamed over it.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    old = path.read_text() if append and path.exists() else ",".join(COLUMNS) + "\n"
    lines = [",".join(_cell(r[c]) for c in COLUMNS) + "\n" for r in rows]
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(old + "".join(lines))
    tmp.replace(path)
    return path


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)
