"""Drag coefficient vs Reynolds number of the drag scenarios, one run per Re, runs in parallel.

``cylinder-drag-2d`` and ``sphere-drag-3d`` put a fixed body of solid particles in a periodic box
whose fringe band relaxes the flow to the free stream U (``coupling.drag``). ``measure_drag``
runs one Reynolds number and returns C_d, raw and corrected for the lateral blockage of the cell
(2-D: Allen & Vincenti 1944, ``coupling.drag.blockage_corrected_cd``; 3-D: none), with the
reference value and the errors; ``measure_drag_many`` runs several Reynolds numbers in separate
processes (one numba thread each: the runs are independent, and one thread per run scales better
than two threads on one run). ``write_table`` writes the rows as CSV (the input of
``pipelines.plots.plot_drag_vs_re``). ``measure_stokes_array`` is a diagnostic with an exact
reference: the sphere in a fully periodic cube (a simple cubic array) at Re << 1 against Sangani
& Acrivos (1982), with the pressure share of the drag.

The run length is the scenario's ``time.t_end_s`` unless given (in D/U); C_d is the mean over its
last ``AVERAGE_FRACTION`` (the first third is the start-up from uniform flow: the wake forms and
the impulsive start's pressure waves decay). The sound speed is chosen per Reynolds number
(``sound_speed_and_cfl``): at low Re the viscous pressure at the body's surface, ~ 3 rho U^2 / Re,
exceeds the inertial rho U^2 / 2 that the usual c0 = 10 U_max is sized for.

``sphere-drag-3d`` is a quarter of its periodic cell: mirror planes through the sphere's axis and
midway to its lateral images (``sph_core.mirror``; the wake is steady and axisymmetric below
Re = 210), so the body force column is the force on a quarter sphere and C_d uses a quarter of
the frontal area (``simulated_fraction``).

References:
    Dennis & Chang (1970), J. Fluid Mech. 42(3), 471-489, doi:10.1017/S0022112070001428.
    Clift, Grace & Weber (1978), Bubbles, Drops, and Particles, Academic Press.
    Allen & Vincenti (1944), NACA Report 782.
    Sangani & Acrivos (1982), Int. J. Multiphase Flow 8(4), 343-360,
    doi:10.1016/0301-9322(82)90047-7.
"""

from __future__ import annotations

import math
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from coupling.analytic import cubic_array_drag_factor
from coupling.drag import blockage_corrected_cd, reference_at, run_drag
from pipelines.coupled_case import build_coupled_case, round_body_diameter
from pipelines.scenario import load_scenario

#: built-in scenario of each body
SCENARIOS = {"cylinder": "cylinder-drag-2d", "sphere": "sphere-drag-3d"}
#: C_d is averaged over this last fraction of the run
AVERAGE_FRACTION = 2.0 / 3.0
#: columns of ``write_table`` (``plot_drag_vs_re`` reads Re, Cd, Cd_corrected)
COLUMNS = ("Re", "Cd", "Cd_corrected", "reference", "error", "error_corrected", "D_over_dx",
           "box_D", "fringe_D", "particles", "steps", "sound_speed_U", "cfl", "t_end_D_U",
           "average_from_D_U",
           "mean_velocity_m_s", "wall_s", "backend", "overrides")


#: sphere runs at Re <= LOW_RE: c0 / U and the CFL number (c0 = 60 U at the step of 30 U, CFL 0.2)
LOW_RE, LOW_RE_SOUND_SPEED, LOW_RE_CFL = 10.0, 60.0, 0.4


def sound_speed_and_cfl(body: str, re: float) -> tuple[float, float] | None:
    """(c0 / U, CFL number) of the drag run at ``re``; None: the scenario's.

    Sphere: c0 = 60 U at CFL 0.4 for Re <= 10 (the step of c0 = 30 U at CFL 0.2), 11 U at CFL
    0.2 above. At D/dx = 4 the low-Re drag rises with c0: Re = 1 in the scenario's cell gives
    C_d 24.55 / 25.3 / 26.0 at c0 = 30 / 45 / 60 U (-11.0 / -8.3 / -5.7 %,
    tests/validation/sphere_drag_3d/README.md); at Re = 100 the pressure is inertial and 11 U
    (density variation (U / c0)^2 < 1 %) is enough. Cylinder: the scenario's (c0 = 10 U).
    """
    if body != "sphere":
        return None
    return (LOW_RE_SOUND_SPEED, LOW_RE_CFL) if re <= LOW_RE else (11.0, 0.2)


def run_settings(body: str, re: float) -> tuple[str, ...]:
    """``sound_speed_and_cfl`` as scenario overrides."""
    settings = sound_speed_and_cfl(body, re)
    if settings is None:
        return ()
    return (f"sph.sound_speed_factor={settings[0]:g}", f"sph.cfl={settings[1]:g}")


def simulated_fraction(params, center) -> float:
    """Fraction of a body centred at ``center`` (3,) inside the domain of ``params`` [-].

    1/2 per symmetry plane (``SphParameters.mirror_planes``) through its centre; its force
    column is the force on that part.
    """
    return 0.5 ** sum(abs(center[k] - at) < 1e-12 for k, _, at in params.mirror_planes)


def lateral_period(scn) -> float:
    """Lateral (y) period of the cell [m]: the box, or twice it between two symmetry planes."""
    width = scn.tank.upper_m[1] - scn.tank.lower_m[1]
    return 2.0 * width if {"y_min", "y_max"} <= set(scn.tank.symmetry) else width


def measure_drag(body: str, re: float, overrides: tuple[str, ...] = (),
                 t_end_units: float | None = None, backend: str = "cpu", log=None,
                 average_from_units: float | None = None) -> dict:
    """One run of the ``body`` scenario at Reynolds number ``re``; returns a ``COLUMNS`` row.

    Args:
        body: "cylinder" or "sphere".
        re: Reynolds number U D / nu (``coupling.reynolds_number``).
        overrides: scenario ``--set`` strings (cell, spacing ...; after ``run_settings``, so
            ``sph.sound_speed_factor=...`` here wins).
        t_end_units: run length in D/U (None: the scenario's ``time.t_end_s``).
        backend: "cpu" or "cuda" (the whole coupled step on the GPU).
        log: optional callable(t, C_d of the window so far), as in ``run_drag``.
        average_from_units: start of the averaging window [D/U] (None: the last
            ``AVERAGE_FRACTION`` of the run).
    """
    scn = load_scenario(SCENARIOS[body], [f"coupling.reynolds_number={re}",
                                          *run_settings(body, re), *overrides])
    system = build_coupled_case(scn).system(backend=backend)
    d = round_body_diameter(scn)
    u = abs(scn.coupling.hold_mean_velocity_m_s[0])
    t_end = scn.time.t_end_s if t_end_units is None else t_end_units * d / u
    average_from = ((1.0 - AVERAGE_FRACTION) * t_end if average_from_units is None
                    else average_from_units * d / u)
    k = [b.name for b in system.bodies].index(scn.body[0].name)
    start = time.perf_counter()
    r = run_drag(system, k, d, u, scn.sph.rho0_kg_m3, t_end, average_from, log=log,
                 body_fraction=simulated_fraction(system.params, system.bodies[k].center))
    box = [hi - lo for lo, hi in zip(scn.tank.lower_m, scn.tank.upper_m, strict=True)]
    # 2-D: the lateral period W acts as a slip channel of width W (coupling.drag)
    corrected = (blockage_corrected_cd(r["cd"], d, lateral_period(scn)) if scn.dimension == 2
                 else r["cd"])
    reference = reference_at(re, scn.dimension)
    return {
        "Re": re, "Cd": r["cd"], "Cd_corrected": corrected, "reference": reference,
        "error": r["cd"] / reference - 1.0, "error_corrected": corrected / reference - 1.0,
        "D_over_dx": d / scn.sph.particle_spacing_m,
        "box_D": "x".join(f"{b / d:g}" for b in box),
        "fringe_D": scn.coupling.fringe_length_m / d,
        "particles": system.fluid.count + system.solids.count, "steps": r["steps"],
        "sound_speed_U": scn.sph.sound_speed_factor * scn.expected_max_speed() / u,
        "cfl": scn.sph.cfl,
        "t_end_D_U": t_end * u / d, "average_from_D_U": average_from * u / d,
        "mean_velocity_m_s": r["mean_velocity"], "wall_s": time.perf_counter() - start,
        "overrides": " ".join(overrides), "backend": backend,
    }


#: defaults of the low-Re cell (see the module docstring)
LOW_RE_SETTINGS = ("sph.sound_speed_factor=10", "sph.cfl=0.2", "sph.expected_max_speed_m_s=0.03",
                   "sph.delta_sph=0.1")


def measure_stokes_array(ratio: float, pitch: float, re: float, t_end_units: float,
                         average_from_units: float, overrides: tuple[str, ...] = ()) -> dict:
    """Stokes drag of the ``sphere-drag-3d`` sphere in a simple cubic array (periodic cube).

    The cube's side is ``pitch`` D, without the fringe band: the mean-velocity feedback alone
    drives the flow. Reference C_d = 24 / Re * K(c), c = pi / (6 pitch^3) (Sangani & Acrivos
    1982, ``coupling.analytic.cubic_array_drag_factor``; meaningful for Re << 1). The force is
    time-averaged over [average_from_units, t_end_units] D/U, with its pressure part
    (``FluidSystem.solid_pressure_forces``).

    Args:
        ratio: D/dx.
        pitch: cube side / D.
        re: Reynolds number U D / nu.
        t_end_units: run length [D/U].
        average_from_units: start of the averaging window [D/U].
        overrides: further scenario ``--set`` strings (after ``LOW_RE_SETTINGS``).

    Returns:
        {"ratio", "cd", "reference", "error", "volume_diameter" (D_v / D), "reference_volume",
        "error_volume" (the reference for a sphere of the particles' volume), "pressure_share",
        "particles", "steps", "wall_s"}.
    """
    base = load_scenario("sphere-drag-3d")
    d = round_body_diameter(base)
    side = pitch * d
    cube = ("tank.lower_m=[0,0,0]", "fluid.water.lower_m=[0,0,0]", "tank.symmetry=[]",
            "tank.periodic=[true,true,true]",
            f"tank.upper_m=[{side},{side},{side}]", f"fluid.water.upper_m=[{side},{side},{side}]",
            f"body.sphere.center_m=[{side / 2},{side / 2},{side / 2}]",
            "coupling.fringe_length_m=0", f"sph.particle_spacing_m={d / ratio}",
            f"coupling.reynolds_number={re}", *LOW_RE_SETTINGS, *overrides)
    scn = load_scenario("sphere-drag-3d", list(cube))
    system = build_coupled_case(scn).system()
    u = abs(scn.coupling.hold_mean_velocity_m_s[0])
    body = [b.name for b in system.bodies].index(scn.body[0].name)
    start = time.perf_counter()
    r = run_drag(system, body, d, u, scn.sph.rho0_kg_m3, t_end_units * d / u,
                 average_from_units * d / u, pressure_share=True)
    cd = r["cd"]
    fraction = math.pi / 6.0 / pitch**3
    reference = 24.0 / re * cubic_array_drag_factor(fraction)
    # the lattice sphere's volume-equivalent diameter D_v = (6 n dx^3 / pi)^(1/3): the same
    # reference for a sphere of that volume, C_d still on D (F = 3 pi mu D_v U K(c_v))
    n_body = int(np.count_nonzero(system.host("solids", "tag") == body))
    d_v = (6.0 * n_body * scn.sph.particle_spacing_m**3 / math.pi) ** (1.0 / 3.0)
    reference_volume = (24.0 / re * d_v / d
                        * cubic_array_drag_factor(fraction * (d_v / d) ** 3))
    return {"ratio": ratio, "cd": cd, "reference": reference, "error": cd / reference - 1.0,
            "volume_diameter": d_v / d, "reference_volume": reference_volume,
            "error_volume": cd / reference_volume - 1.0,
            "pressure_share": r["pressure_share"], "particles": system.fluid.count
            + system.solids.count, "steps": r["steps"],
            "wall_s": time.perf_counter() - start}


def _one_thread() -> None:
    import numba

    numba.set_num_threads(1)


def _measure_job(job: tuple) -> dict:
    body, re, overrides, t_end, backend, average_from = job
    return measure_drag(body, re, overrides, t_end, backend, average_from_units=average_from)


def _per_run(value, n: int) -> list:
    return list(value) if isinstance(value, list | tuple) else [value] * n


def measure_drag_many(body: str, reynolds: list[float], overrides: tuple[str, ...] = (),
                      t_end_units=None, workers: int = 1, backend: str = "cpu",
                      average_from_units=None) -> list[dict]:
    """``measure_drag`` at every Reynolds number, ``workers`` runs at a time; rows in order.

    ``t_end_units``, ``average_from_units``: one value [D/U] for all runs, one per Reynolds
    number, or None (``measure_drag``'s defaults). With ``workers`` > 1 the runs go to fresh
    (spawned) processes with one numba thread each; the results do not depend on it (the SPH
    step is thread-count independent). Jobs are started longest first (the pool then finishes
    soonest).
    """
    n = len(reynolds)
    jobs = [(body, float(re), tuple(overrides), t, backend, a) for re, t, a in
            zip(reynolds, _per_run(t_end_units, n), _per_run(average_from_units, n), strict=True)]
    if workers <= 1 or len(jobs) == 1:
        return [_measure_job(j) for j in jobs]
    context = multiprocessing.get_context("spawn")  # no fork of a process with numba threads
    try:
        pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=context,
                                   initializer=_one_thread)
    except (OSError, NotImplementedError):  # no process support here (e.g. no /dev/shm)
        return [_measure_job(j) for j in jobs]
    def cost(job) -> float:  # ~ steps ~ run length x c0 / CFL
        c0, cfl = sound_speed_and_cfl(body, job[1]) or (1.0, 1.0)
        return (job[3] or 1.0) * c0 / cfl

    order = sorted(range(len(jobs)), key=lambda i: -cost(jobs[i]))
    with pool:
        rows = list(pool.map(_measure_job, [jobs[i] for i in order]))
    out: list[dict] = [{}] * len(jobs)
    for i, row in zip(order, rows, strict=True):
        out[i] = row
    return out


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
