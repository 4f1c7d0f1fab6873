"""Bad input: one line naming file, key and expectation, exit code 2, no traceback.

The CLI runs inside the test process (``run_cli_here``: the same ``main`` that turns input
errors into one line and exit 2; any other exception would fail the test with its traceback);
the process boundary itself is tested by ``test_run_failures.py`` and the CLI scenario tests.
"""

import pytest


@pytest.fixture
def cli(cli_here):
    """This module's CLI runs in the test process (see the module docstring)."""
    return cli_here


def one_line_error(proc) -> str:
    """The single stderr line of a run refused for its input (exit 2, no traceback)."""
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


CASES = [
    (["--set", "sph.no_such_key=1"], "unknown key 'no_such_key'"),
    (["--set", "sph.particle_spacing_m='fine'"], "expected a number"),
    (["--set", "sph.particle_spacing_m=-0.01"], "expected a value > 0"),
    (["--set", "sph.particle_spacing_m=0"], "expected a value > 0"),
    (["--set", "fluid=[{lower_m=[0.0, 0.0], upper_m=[0.2, 0.9]}]"], "expected inside the tank"),
    (["--set", "dimension=4"], "dimension"),
    (["--set", "probe.0.sensor_diameter_m=-0.009"],
     "key 'probe[0].sensor_diameter_m': expected a value >= 0"),
    (["--set", "probe.0.sensor_window_s=-0.002"],
     "key 'probe[0].sensor_window_s': expected a value >= 0"),
    (["--set", "probe.0.sensor_window_s=0.004"],
     "key 'probe[0].sensor_window_s': 0.004 s expected longer than time.probe_interval_s"),
    (["--set", "probe.3.sensor_diameter_m=0.01"], "expected only on a pressure or surface probe"),
    (["--set", "fem.load_window_s=-0.01"], "key 'fem.load_window_s': expected a value >= 0"),
]


@pytest.mark.parametrize(("extra", "message"), CASES)
def test_bad_scenario_values(cli, extra, message):
    proc = cli("run", "hydrostatic-2d", "--max-steps", "1", "--quiet", *extra)
    line = one_line_error(proc)
    assert message in line
    assert "hydrostatic-2d.toml" in line or "--set" in line


def test_missing_scenario_file(cli, tmp_path):
    proc = cli("run", str(tmp_path / "nope.toml"))
    assert proc.returncode == 2
    assert "nope.toml: file not found" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_user_toml_file_works_like_builtin(cli, tmp_path):
    """A user's own TOML file is a scenario like a built-in; a mistake in it is named."""
    good = tmp_path / "my_tank.toml"
    good.write_text(
        "# my tank\nname = 'my-tank'\ndimension = 2\n[tank]\nlower_m = [0.0, 0.0]\n"
        "upper_m = [0.2, 0.2]\n[[fluid]]\nlower_m = [0.0, 0.0]\nupper_m = [0.2, 0.1]\n"
        "[sph]\nparticle_spacing_m = 0.02\n"
    )
    out = tmp_path / "out"
    proc = cli("run", str(good), "--out", str(out), "--max-steps", "2", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert (out / "run.json").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace("upper_m = [0.2, 0.1]", "upper_m = [0.2, 0.1, 3]"))
    proc = cli("run", str(bad), "--max-steps", "1", "--quiet")
    assert proc.returncode == 2
    assert "bad.toml" in proc.stderr
    assert "fluid[0].upper_m" in proc.stderr and "expected 2 numbers" in proc.stderr


def test_restart_without_checkpoint(cli, tmp_path):
    proc = cli("run", "hydrostatic-2d", "--restart", str(tmp_path / "none.npz"), "--quiet")
    assert proc.returncode == 2
    assert "checkpoint file not found" in proc.stderr


IMPACT_CASES = [
    (["--set", 'impact.structure.0.fem=""'],
     "key 'impact.structure[0].fem': struck body 'house_b' has no FEM mesh definition"),
    (["--set", 'impact.structure.0.fem="no_such_structure"'],
     "key 'impact.structure[0].fem': no_such_structure: not a built-in structure"),
    (["--set", 'impact.structure.0.body="no_such_body"'],
     "key 'impact.structure[0].body': expected the name of a [[body]]"),
    (["--set", 'impact.structure.2.fem="drift_house"'],
     "key 'impact.structure[2].fem': the FEM structure drift_house.toml is 4 x 4 x 3 m; "
     "expected the size of body 'building'"),
]


@pytest.mark.parametrize(("extra", "message"), IMPACT_CASES)
def test_impact_check_needs_a_fem_mesh(cli, extra, message):
    """An impact check on a struck structure without (or with a wrong) FEM mesh definition."""
    proc = cli("run", "house-drift", "--max-steps", "1", "--quiet", *extra)
    line = one_line_error(proc)
    assert message in line and "house-drift.toml" in line


@pytest.mark.parametrize("value", ["1.0", "-0.1"])
def test_residual_strength_fraction_outside_0_1(cli, value):
    """fem.residual_strength_fraction outside [0, 1): one line naming the key, exit 2."""
    proc = cli("run", "breakwater-fracture", "--max-steps", "1", "--quiet",
               "--set", f"fem.residual_strength_fraction={value}")
    line = one_line_error(proc)
    assert "key 'fem.residual_strength_fraction': expected a value" in line


# (scenario, --set, the message's key and expectation): every key kind - types, bounds,
# non-finite values, geometry, probes, bodies, the structure and its material (issue 14
# acceptance 6, issue 18 item 5)
MORE_CASES = [
    ("hydrostatic-2d", 'dimension="two"', "key 'dimension': expected an integer"),
    ("hydrostatic-2d", "sph.particle_spacing_m=nan",
     "key 'sph.particle_spacing_m': expected a finite number"),
    ("hydrostatic-2d", "time.t_end_s=inf", "key 'time.t_end_s': expected a finite number"),
    ("hydrostatic-2d", "sph.gravity_m_s2=inf", "key 'sph.gravity_m_s2': expected a finite number"),
    ("hydrostatic-2d", "time.output_interval_s=0",
     "key 'time.output_interval_s': expected a value > 0"),
    ("hydrostatic-2d", "sph.kinematic_viscosity_m2_s=-1",
     "key 'sph.kinematic_viscosity_m2_s': expected a value >= 0"),
    ("hydrostatic-2d", "sph.sound_speed_factor=0",
     "key 'sph.sound_speed_factor': expected a value > 0"),
    ("hydrostatic-2d", "sph.cfl=2.0", "key 'sph.cfl': expected a value <= 1"),
    ("hydrostatic-2d", "tank.upper_m=[0.0,0.2]",
     "key 'tank.upper_m': expected every upper bound above lower bound"),
    ("hydrostatic-2d", 'probe.0.kind="laser"', "key 'probe[0].kind': expected one of"),
    ("hydrostatic-2d", "probe.0.position_m=[5.0,0.1]",
     "key 'probe[0].position_m': [5.0, 0.1] expected inside the tank"),
    ("breakwater-fracture", "structure.upper_m=[13.5,1.6,1.2]",
     "key 'structure': caisson [6.5, 0.0, 0.4]..[13.5, 1.6, 1.2] expected inside the tank"),
    ("breakwater-fracture", "structure.upper_m=[6.0,1.6,1.2]",
     "key 'structure.upper_m': expected above lower_m"),
    ("breakwater-fracture", 'structure.kind="pyramid"', "key 'structure.kind': expected one of"),
    ("breakwater-fracture", "structure.tensile_strength_pa=0",
     "key 'structure.tensile_strength_pa': expected a value > 0"),
    ("breakwater-fracture", "structure.tensile_strength_pa=-1e4",
     "key 'structure.tensile_strength_pa': expected a value > 0"),
    ("breakwater-fracture", "structure.compressive_strength_pa=0",
     "key 'structure.compressive_strength_pa': expected a value > 0"),
    ("breakwater-fracture", "structure.youngs_modulus_pa=nan",
     "key 'structure.youngs_modulus_pa': expected a finite number"),
    ("breakwater-fracture", "structure.poisson_ratio=0.5",
     "key 'structure.poisson_ratio': expected a value < 0.5"),
    ("breakwater-fracture", "structure.density_kg_m3=-1",
     "key 'structure.density_kg_m3': expected a value > 0"),
    ("breakwater-fracture", "fem.mesh_size_m=0", "key 'fem.mesh_size_m': expected a value > 0"),
    ("breakwater-fracture", "fem.check_interval_steps=0",
     "key 'fem.check_interval_steps': expected a value >= 1"),
    ("breakwater-fracture", "fem.qdem_mass_scale=0.5",
     "key 'fem.qdem_mass_scale': expected a value >= 1"),
    ("breakwater-fracture", 'body=[{name="log", shape="box", lower_m=[4.6,0.4,0.2], '
     'upper_m=[5.0,1.2,0.6], motion="free", density_kg_m3=500.0}]',
     "key 'structure.fracture': the hand-over builds the DEM of the broken structure"),
    ("breakwater-fracture", 'body=[{name="box", shape="box", lower_m=[7.0,0.2,0.5], '
     'upper_m=[7.5,0.6,1.0], motion="fixed"}]',
     "key 'body[0]': 'box' overlaps the structure"),
    ("house-drift", "body.1.lower_m=[17.0,2.0,1.0]",
     "key 'body[1]': 'house_b' overlaps body 'house_a' (body[0])"),
    ("house-drift", "body.0.upper_m=[19.0,9.0,4.0]",
     "key 'body[0]': 'house_a' [15.0, 2.0, 1.0]..[19.0, 9.0, 4.0] expected inside the tank"),
    ("house-drift", "body.0.mass_kg=-6000", "key 'body[0].mass_kg': expected a value >= 0"),
    ("house-drift", 'body.0.motion="flying"', "key 'body[0].motion': expected one of"),
    ("house-drift", "coupling.friction=-0.5", "key 'coupling.friction': expected a value >= 0"),
    ("house-drift", "coupling.restitution=1.5",
     "key 'coupling.restitution': expected a value <= 1"),
    ("house-drift", "impact.min_peak_force_n=-1",
     "key 'impact.min_peak_force_n': expected a value >= 0"),
    ("hydrostatic-2d", 'sph.density_diffusion="antuono"',
     "key 'sph.density_diffusion': expected one of none, molteni, fourtakas"),
    ("hydrostatic-2d", "sph.shifting_coefficient=0",
     "key 'sph.shifting_coefficient': expected a value > 0"),
    ("hydrostatic-2d", "sph.particle_shifting=1",
     "key 'sph.particle_shifting': expected true or false"),
    ("breakwater-fracture", "structure.mound.d_min_m=-0.05",
     "key 'structure.mound.d_min_m': expected a value > 0"),
    ("breakwater-fracture", "structure.mound.d_min_m=0.3",
     "key 'structure.mound.d_min_m': 0.3 expected <= d_max_m"),
    ("breakwater-fracture", "structure.mound.crest_width_m=9.0",
     "key 'structure.mound': the mound from x = 2.4 m to 12.6 m"),
    ("breakwater-fracture", "structure.mound.d85_d15=0.8",
     "key 'structure.mound.d85_d15': expected a value >= 1"),
    ("breakwater-mound-safe", "structure.mound.d_max_m=0",
     "key 'structure.mound.d_max_m': expected a value > 0"),
    ("breakwater-mound-safe", "structure.mound.d50_m=-0.3",
     "key 'structure.mound.d50_m': expected a value > 0"),
    ("breakwater-mound-safe", "structure.mound.d_max_m=0.9",
     "key 'structure.mound.d_max_m': the flume width 1.6 m expected at least two largest"),
    ("breakwater-mound-safe", "structure.mound.crest_center_x_m=11.0",
     "key 'structure.mound': the mound from x = 8.45 m to 13.55 m"),
    ("breakwater-mound-safe", 'structure.motion="sliding"',
     "key 'structure.motion': expected one of fixed, free"),
    ("breakwater-mound-safe", 'porous_zone=[{shape="mound"}]',
     "key 'structure.mound.pore_flow': 'unresolved' makes the mound a porous zone already"),
    ("breakwater-mound-safe", "structure.mound.level_crest=false",
     "key 'structure.mound.levelling_layer_m': a levelling layer expects level_crest = true"),
    ("breakwater-mound-safe", 'structure.mound.pore_flow="resolved"',
     "key 'structure.mound.pore_flow': expected one of"),
    ("hydrostatic-2d", 'probe.0.kind="runup"',
     "key 'probe[0].kind': a runup probe reads the highest wet point on a slope; expected a "
     "[beach] table"),
    ("solitary-runup-2d", "tsunami.height_m=0.2",
     "key 'tsunami.height_m': H = 0.2 m is above 0.6 x the depth h = 0.298 m"),
    ("solitary-runup-2d", "beach.toe_x_m=9.0",
     "key 'beach.toe_x_m': 9.0 m expected inside the tank x range"),
    ("solitary-runup-2d", "beach.slope=0", "key 'beach.slope': expected a value > 0"),
    ("seawall-collapse", "structure.joints.spacing_m=[0.0,-0.8,0.6667]",
     "key 'structure.joints.spacing_m': expected block sizes >= 0 m"),
    ("seawall-collapse", "structure.joints.spacing_m=[0.0,nan,0.6667]",
     "key 'structure.joints.spacing_m': expected a finite number"),
    ("seawall-collapse", "structure.joints.spacing_m=[0.0,0.8]",
     "key 'structure.joints.spacing_m': expected 3 numbers"),
    ("seawall-collapse", "structure.joints.spacing_m=[0.0,0.0,0.0]",
     "key 'structure.joints.spacing_m': expected at least one block size > 0 m"),
    ("seawall-collapse", "structure.joints.spacing_m=[0.0,0.8,2.5]",
     "key 'structure.joints.spacing_m': entry 2 = 2.5 m expected below the structure's size"),
    ("seawall-collapse", "structure.joints.offset_m=[0.0,0.4,0.1]",
     "key 'structure.joints.offset_m': the z entry expected 0"),
    ("seawall-collapse", "structure.joints.unit_tensile_strength_pa=0",
     "key 'structure.joints.unit_tensile_strength_pa': expected a value > 0"),
    ("seawall-collapse", "structure.joints.unit_compressive_strength_pa=-30e6",
     "key 'structure.joints.unit_compressive_strength_pa': expected a value > 0"),
    ("seawall-collapse", "structure.joints.unit_tensile_strength_pa=inf",
     "key 'structure.joints.unit_tensile_strength_pa': expected a finite number"),
    ("seawall-collapse", "structure.joints.unit_tensile_strength_pa=5e4",
     "key 'structure.joints.unit_tensile_strength_pa': 50000.0 expected >= "
     "structure.tensile_strength_pa"),
    ("seawall-collapse", "structure.joints.unit_fracture_energy_j_m2=-1",
     "key 'structure.joints.unit_fracture_energy_j_m2': expected a value >= 0"),
    ("seawall-collapse", "structure.fracture=false",
     "key 'structure.joints': the joints are strengths of the QDEM body after the hand-over"),
]


@pytest.mark.parametrize(("scenario", "setting", "message"), MORE_CASES,
                         ids=[c[1][:40] for c in MORE_CASES])
def test_bad_values_of_every_kind(cli, scenario, setting, message):
    """One line naming the scenario file, the key and what was expected; exit 2."""
    proc = cli("run", scenario, "--max-steps", "1", "--quiet", "--set", setting)
    line = one_line_error(proc)
    assert message in line and f"{scenario}.toml" in line


#: [[porous_zone]] (pipelines.porous_tables): a zone of gravel over the floor of the 0.4 m tank.
ZONE = "lower_m=[0.1, 0.0], upper_m=[0.3, 0.1]"
POROUS_CASES = [
    (f"porous_zone=[{{{ZONE}, porosity=1.2, stone_diameter_m=0.01}}]",
     "key 'porous_zone[0].porosity': expected a value < 1"),
    (f"porous_zone=[{{{ZONE}, porosity=0.0, stone_diameter_m=0.01}}]",
     "key 'porous_zone[0].porosity': expected a value > 0"),
    (f"porous_zone=[{{{ZONE}, stone_diameter_m=-0.01}}]",
     "key 'porous_zone[0].stone_diameter_m': expected a value > 0"),
    (f"porous_zone=[{{{ZONE}}}]",
     "key 'porous_zone[0].stone_diameter_m': expected a stone diameter > 0 m"),
    ("porous_zone=[{lower_m=[0.1, 0.0], upper_m=[0.5, 0.1], stone_diameter_m=0.01}]",
     "key 'porous_zone[0]': the zone [0.1, 0.0]..[0.5, 0.1] expected inside the tank"),
    ('porous_zone=[{shape="mound"}]',
     "key 'porous_zone[0].shape': 'mound' expects a [structure.mound] table"),
    (f'porous_zone=[{{{ZONE}, shape="profile", profile_x_m=[0.1, 0.3], '
     'profile_height_m=[0.0, 0.2], stone_diameter_m=0.01}]',
     "key 'porous_zone[0].profile_height_m': expected heights from 0 up to"),
]


@pytest.mark.parametrize(("setting", "message"), POROUS_CASES,
                         ids=[m.split("'")[1] + str(i) for i, (_, m) in enumerate(POROUS_CASES)])
def test_bad_porous_zone(cli, setting, message):
    """A bad [[porous_zone]] is refused before anything is built: one line naming the key."""
    proc = cli("run", "hydrostatic-2d", "--max-steps", "1", "--quiet", "--set", setting)
    line = one_line_error(proc)
    assert message in line and "hydrostatic-2d.toml" in line


def test_good_porous_zone_runs(cli, tmp_path):
    """The same zone with valid values runs (the cases above fail on their own key only)."""
    proc = cli("run", "hydrostatic-2d", "--max-steps", "2", "--quiet", "--no-pictures",
               "--out", str(tmp_path / "run"),
               "--set", f"porous_zone=[{{{ZONE}, porosity=0.4, stone_diameter_m=0.01}}]")
    assert proc.returncode == 0, proc.stderr
