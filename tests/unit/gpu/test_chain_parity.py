"""CPU/CUDA parity of the FEM -> QDEM chain across a hand-over and a fracture event (issue 14).

The run is the one ``tsunami run --backend cuda`` makes of a damage scenario: the coupled system
of ``pipelines.coupled_case`` and its ``pipelines.damage.DamageMonitor``, stepped the way the
runner steps them. A tiny 3-D flume section (periodic in x and y, dx = 0.1 m: 72 fluid, 320
solid particles): a 0.3 m reservoir held back by a weak wall 0.4 m thick and 0.4 m high. Step 1:
the FEM check of the wall under the SPH pressure and its self-weight finds failed cells, and
the hand-over replaces the wall by a QDEM body (``pipelines.handover_build``) with the
quadruples that overlap them removed; on "cuda" it builds device systems (``DemSystem``,
``FluidSystem``, ``CoupledSystem``). Step 2: the water and the wall's weight load the QDEM body,
and more quadruples fail at three of the six DEM sub-steps of its advance, found on the device
(one status read-back per pass, the failed quadruples read back only then): the first failure
inside the advance is replayed from the device snapshot, and the rest of the advance runs in
passes of ``FRACTURE_PASS_SUBSTEPS`` sub-steps (set to 1 here, so that the shortened passes run).

Tolerance 1e-10 relative on float64 (issue 14, acceptance 5): the two backends differ only by
the order of floating-point sums (the SPH steps alone differ by ~1e-15 relative; a few steps and
the DEM sub-steps multiply that by at most a few hundred). The discrete outcomes (failed FEM
cells, removed quadruples, the quadruples of each fracture event) must be equal.

Material (not a real one, chosen so the chain happens within two steps at 6 DEM sub-steps a
step): E = 0.7 GPa, f_t = 80 Pa, f_c = 1.6 kPa, far below the stresses of the wall's own weight
(7.5 kPa at its base) and of the water, so the first FEM check fails 120 cells (Mohr-Coulomb in
all, Rankine in 75) and the hand-over removes 22 quadruples; the QDEM takes the same criterion
and strengths from the FEM material.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sph_cases import by_id, relative_difference

from pipelines.coupled_case import build_coupled_case
from pipelines.damage import DamageMonitor
from pipelines.scenario import load_scenario

pytestmark = pytest.mark.cuda

TOL = 1e-10
STEPS = 2  # hand-over after step 1, quadruples fail inside the DEM advance of step 2

CASE = """
name = "chain-parity"
dimension = 3
[tank]
lower_m = [0.0, 0.0, 0.0]
upper_m = [0.8, 0.8, 0.6]
periodic = [true, true, false]
[tsunami]
kind = "reservoir"
height_m = 0.3
reservoir_length_m = 0.3
still_water_m = 0.0
sink_x_m = 0.75
[structure]
kind = "wall"
lower_m = [0.3, 0.0, 0.0]
upper_m = [0.7, 0.8, 0.4]
density_kg_m3 = 1900.0
youngs_modulus_pa = 7.0e8
poisson_ratio = 0.2
tensile_strength_pa = 80.0
compressive_strength_pa = 1600.0
fracture = true
[fem]
check_interval_steps = 1
mesh_size_m = 0.2
support_radius_factor = 2.0
[sph]
particle_spacing_m = 0.1
expected_max_speed_m_s = 20.0
[time]
t_end_s = 0.1
"""

# hand-over report entries that are timings or bookkeeping of this process, not results
_NOT_RESULTS = ("wall_s", "phase_seconds_before")


def _run(scn, backend: str):
    system = build_coupled_case(scn).system(backend=backend)
    monitor = DamageMonitor(scn, system)
    dts = []
    for _ in range(STEPS):
        dts.append(system.step())
        system = monitor.after_step(system)  # the runner's order
    return system, monitor, dts


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    import dem_stage.system

    path = tmp_path_factory.mktemp("chain") / "chain-parity.toml"
    path.write_text(CASE)
    scn = load_scenario(str(path))
    with pytest.MonkeyPatch.context() as mp:  # passes of one sub-step after a failure
        mp.setattr(dem_stage.system, "FRACTURE_PASS_SUBSTEPS", 1)
        return _run(scn, "cpu"), _run(scn, "cuda")


def test_chain_agrees_across_handover_and_fracture(runs):
    (cpu, mon_cpu, dt_cpu), (gpu, mon_gpu, dt_gpu) = runs
    assert gpu.sph.backend == "cuda" and gpu.dem.backend == "cuda" and gpu.on_device
    assert dt_gpu == pytest.approx(dt_cpu, rel=TOL)

    # the hand-over: the same FEM failure map, the same QDEM body, the same report
    rep_cpu, rep_gpu = mon_cpu.handover, mon_gpu.handover
    assert rep_cpu is not None and rep_gpu is not None, "no hand-over"
    assert rep_cpu["step"] == rep_gpu["step"] == 1
    assert rep_cpu["quadruples_removed"] > 0, "the hand-over removed no quadruple"
    assert rep_cpu["mass_error"] < 1e-12  # issue 14 acceptance 2: mass through the hand-over
    for key, value in rep_cpu.items():
        if key in _NOT_RESULTS:
            continue
        other = rep_gpu[key]
        if isinstance(value, float) and not isinstance(other, bool):
            assert other == pytest.approx(value, rel=TOL, abs=TOL * 1e-6), key
        else:
            assert other == value, key
    np.testing.assert_array_equal(mon_cpu.failed_cells, mon_gpu.failed_cells)

    # after the hand-over: fluid, solid particles, QDEM state
    pairs = {f"fluid.{k}": (by_id(cpu, "fluid", k), by_id(gpu, "fluid", k))
             for k in ("position", "velocity", "density")}
    for k in ("position", "velocity"):
        pairs[f"solids.{k}"] = (by_id(cpu, "solids", k), by_id(gpu, "solids", k))
    for k in ("position", "velocity", "element_stress", "body_position", "body_velocity"):
        pairs[f"dem.{k}"] = (cpu.dem.host(k), gpu.dem.host(k))
    pairs["body_force"] = (cpu.body_force, gpu.body_force)
    report = {k: relative_difference(a, b) for k, (a, b) in pairs.items()}
    print("relative differences:", {k: f"{v:.1e}" for k, v in report.items()})
    assert all(d <= TOL for d in report.values()), report

    # the fracture event inside the DEM sub-steps on the device: same quadruples, same times
    np.testing.assert_array_equal(cpu.dem.element_alive, gpu.dem.host("element_alive"))
    events_cpu, events_gpu = cpu.dem.fracture_events, gpu.dem.fracture_events
    assert len(events_cpu) >= 3, f"fewer than two fracture events after the hand-over: {events_cpu}"
    # a failure inside the advance (the DEM clock starts at the hand-over; the advance is step 2's)
    assert any(0.0 < t < 0.99 * dt_cpu[1] for t, _ in events_cpu[1:]), events_cpu
    assert [n for _, n in events_gpu] == [n for _, n in events_cpu]
    assert [t for t, _ in events_gpu] == pytest.approx([t for t, _ in events_cpu], rel=TOL)
    broken = sum(n for _, n in events_cpu)
    assert broken > rep_cpu["quadruples_removed"]

    # the outflow sink's test on the device (one integer back): the fluid past x = 0.2 m
    from coupling.system import load_backend

    x_cpu = by_id(cpu, "fluid", "position")[0]
    past = int(np.sum(x_cpu > 0.2))
    assert past > 0
    assert load_backend("cuda").count_beyond(gpu.sph.fluid.position, 0, 0.2) == past
    assert load_backend("cpu").count_beyond(cpu.sph.fluid.position, 0, 0.2) == past
    assert math.isclose(cpu.dem.host("mass").sum(), gpu.dem.host("mass").sum(), rel_tol=1e-15)


# ---- impact bookkeeping on the device -----------------------------------------------------------
# A rigid striker (one sphere, 2000 kg at 1 m/s) hits a fixed post (a clump of 3 spheres) on a
# linear spring k_n = 8e5 N/m: the contact lasts pi sqrt(m / k) = 0.157 s, sampled 6 times.
# The impact record (``coupling.impact.ImpactRecorder``) is built from the contact rows that
# ``DemSystem.struck_contacts`` compacts on the device; it must equal the CPU's to 1e-10.
POST_DX, STRIKER_MASS, STRIKER_SPEED, K_N = 0.5, 2000.0, 1.0, 8.0e5


def _impact(backend: str):
    from coupling.impact import ImpactRecorder
    from dem_stage import ContactModel, DemSystem

    contact_time = math.pi * math.sqrt(STRIKER_MASS / K_N)
    # one DEM sub-step per sample (the simulator's cost is per kernel launch)
    dem = DemSystem(ContactModel(law="linear", normal_stiffness=K_N, restitution=1.0,
                                 friction=0.0), gravity=[0.0, 0.0, 0.0], dt=contact_time / 6,
                    backend=backend)
    z = (np.arange(3) + 0.5) * POST_DX
    post = np.stack([np.full(3, 0.25), np.full(3, 0.25), z], axis=1)
    dem.add_clump(post, np.full(3, 0.5 * POST_DX), density=2300.0, motion="fixed", name="post")
    dem.add_sphere([-0.27, 0.25, 1.25], 0.5 * POST_DX, mass=STRIKER_MASS,
                   velocity=(STRIKER_SPEED, 0.0, 0.0), name="striker")
    recorder = ImpactRecorder(dem, ["post"], 0.0)
    dt, t, ended, rows = contact_time / 6, 0.0, [], []
    while not ended and t < 3.0 * contact_time:
        dem.advance(dt)
        t += dt
        rows.append(dem.struck_contacts(0))
        ended = recorder.sample(dem, t)
    assert len(ended) == 1, "no impact ended"
    return ended[0].to_json(history=True), rows


def test_impact_record_reduced_on_the_device():
    (imp_cpu, rows_cpu), (imp_gpu, rows_gpu) = _impact("cpu"), _impact("cuda")
    assert imp_cpu["striker"] == imp_gpu["striker"] == "striker"
    assert imp_cpu["samples"] == imp_gpu["samples"] >= 4
    for key, value in imp_cpu.items():
        if isinstance(value, (float, list)) and value is not None:
            a, b = np.asarray(value, dtype=float), np.asarray(imp_gpu[key], dtype=float)
            assert relative_difference(a, b) <= TOL, key
        else:
            assert imp_gpu[key] == value, key
    assert len(rows_cpu) == len(rows_gpu)
    for a, b in zip(rows_cpu, rows_gpu, strict=True):
        np.testing.assert_array_equal(a["sphere"], b["sphere"])
        np.testing.assert_array_equal(a["partner"], b["partner"])
        for key in ("force", "position", "partner_position", "velocity", "radius"):
            assert relative_difference(a[key], b[key]) <= TOL, key
    assert any(r["sphere"].size for r in rows_cpu), "the striker never touched the post"
    # the undamped spring's half-sine of peak u sqrt(k m) (fixed post), sampled every sixth of
    # the contact: the nearest sample lies within 1/12 of it from the top, >= cos(pi/12) = 0.966;
    # velocity Verlet at w dt = pi/6 keeps v^2 + w^2 x^2 (1 - w^2 dt^2 / 4), so its amplitude is
    # at most 1 / sqrt(1 - (pi/6)^2 / 4) = 1.036 of the exact one
    peak = STRIKER_SPEED * math.sqrt(K_N * STRIKER_MASS)
    assert 0.966 * peak < imp_cpu["peak_force_magnitude_n"] < 1.036 * peak


def _qdem_block(backend: str):
    """A finalised 2 x 2 x 2-cell QDEM block (Hertz contacts, Mohr-Coulomb) on ``backend``."""
    from dem_stage import ContactModel, DemSystem, FailureCriterion, box_lattice

    dem = DemSystem(ContactModel(law="hertz", restitution=0.5, friction=0.5, reference_speed=1.0),
                    gravity=(0.0, 0.0, -9.81), backend=backend)
    dem.add_qdem_body(box_lattice([0.0, 0.0, 0.05], [0.1, 0.1, 0.15], 0.05), density=2000.0,
                      youngs_modulus=1e6, poisson_ratio=0.2,
                      failure=FailureCriterion("mohr_coulomb", 30.0, 600.0, 5.0), name="block")
    dem.finalize()
    return dem


def test_residual_strength_on_the_device():
    """``fem.residual_strength_fraction`` on cuda: the hand-over scales f_t and f_c of failed
    quadruples (``DemSystem.scale_strengths``) and kappa_u follows; the kernels' device arrays
    and the host copies hold the same values as the CPU system's."""
    out = {}
    for backend in ("cpu", "cuda"):
        dem = _qdem_block(backend)
        before = np.array(dem.host("element_tensile_strength"), copy=True)
        kappa_before = np.array(dem.host("element_ultimate_index"), copy=True)
        dem.scale_strengths([0, 2], 0.25)
        dem.set_ultimate_index()
        names = ("element_tensile_strength", "element_compressive_strength",
                 "element_ultimate_index")
        out[backend] = {n: np.array(dem.host(n), copy=True) for n in names}
        kernel_side = {n: dem.kernels.to_host(getattr(dem, n)) for n in names}
        for n in names:  # what the kernels read is the host copy
            np.testing.assert_array_equal(kernel_side[n], out[backend][n])
        assert out[backend]["element_tensile_strength"][0] == 0.25 * before[0]
        assert out[backend]["element_tensile_strength"][1] == before[1]
        # kappa_u = 2 G_f E / (f_t^2 h): 16 times larger where f_t was scaled by 1/4
        kappa = out[backend]["element_ultimate_index"]
        assert kappa[0] == pytest.approx(16.0 * kappa_before[0], rel=1e-12)
        assert kappa[1] == kappa_before[1]
    for n, values in out["cpu"].items():
        np.testing.assert_array_equal(out["cuda"][n], values)


def test_unit_strengths_on_the_device():
    """``[structure.joints]`` on cuda: the hand-over gives the quadruples inside a block the
    units' f_t, f_c and G_f (``DemSystem.set_strengths``) and kappa_u follows; the kernels'
    device arrays and the host copies hold the same values as the CPU system's."""
    out = {}
    for backend in ("cpu", "cuda"):
        dem = _qdem_block(backend)
        kappa_before = np.array(dem.host("element_ultimate_index"), copy=True)
        dem.set_strengths([0, 2], 60.0, 1200.0, 20.0)
        dem.set_ultimate_index()
        names = ("element_tensile_strength", "element_compressive_strength",
                 "element_ultimate_index")
        out[backend] = {n: np.array(dem.host(n), copy=True) for n in names}
        kernel_side = {n: dem.kernels.to_host(getattr(dem, n)) for n in names}
        for n in names:  # what the kernels read is the host copy
            np.testing.assert_array_equal(kernel_side[n], out[backend][n])
        f_t = out[backend]["element_tensile_strength"]
        assert f_t[0] == f_t[2] == 60.0 and f_t[1] == 30.0
        assert out[backend]["element_compressive_strength"][2] == 1200.0
        # kappa_u = 2 G_f E / (f_t^2 h) (here > 1): G_f x 4 and f_t x 2 leave it unchanged
        kappa = out[backend]["element_ultimate_index"]
        assert kappa_before[0] > 1.0
        assert kappa[0] == pytest.approx(kappa_before[0], rel=1e-12)
        assert kappa[1] == kappa_before[1]
    for n, values in out["cpu"].items():
        np.testing.assert_array_equal(out["cuda"][n], values)
