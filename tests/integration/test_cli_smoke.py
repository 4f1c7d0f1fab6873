"""Every built-in scenario runs a few steps through the CLI and writes all outputs."""

import csv
import json
import xml.etree.ElementTree as ET

import h5py
import pytest

from pipelines.scenario import builtin_names

# Coarse spacings so each smoke run takes seconds; the physics is validated elsewhere.
COARSE = {
    "dam-break-2d": "0.0146",
    "hydrostatic-2d": "0.02",
    "dam-break-3d": "0.05",
    "spheric-2": "0.05",
    "cylinder-drag-2d": "2.0e-3",
    "sphere-drag-3d": "2.5e-3",
    # the GPU-scale chain (about 1e6 particles at its 0.032 m) at seawall-collapse's spacing
    "seawall-collapse-gpu": "0.2",
}


def check_xdmf_points_into_h5(xdmf):
    """Every HDF DataItem of the XDMF index names an existing dataset of the declared shape."""
    root = ET.parse(xdmf).getroot()
    items = root.findall(".//DataItem")
    assert items
    with h5py.File(xdmf.with_suffix(".h5")) as f:
        for item in items:
            fname, dset = item.text.strip().split(":")
            assert fname == "particles.h5"
            dims = tuple(int(d) for d in item.attrib["Dimensions"].split())
            assert f[dset].shape == dims, (dset, f[dset].shape, dims)


@pytest.mark.parametrize("name", builtin_names())
def test_builtin_scenario_smoke(cli_here, tmp_path, name):
    # in this process: the CLI's own process start is tested by the other CLI tests
    args = ["run", name, "--out", str(tmp_path), "--max-steps", "5", "--quiet", "--threads", "1"]
    if name in COARSE:
        args += ["--set", f"sph.particle_spacing_m={COARSE[name]}"]
    proc = cli_here(*args)
    assert proc.returncode == 0, proc.stderr
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["status"].startswith("stopped")
    assert info["steps"] == 5
    assert info["particles"]["fluid"] > 0
    assert info["git_revision"] and info["versions"]["numba"]
    assert info["scenario"]["name"] == name
    with (tmp_path / "probes.csv").open() as f:
        header = next(csv.reader(f))
    assert header[0] == "time_s"
    assert (tmp_path / "particles.xdmf").read_text().count("<Time ") >= 2
    check_xdmf_points_into_h5(tmp_path / "particles.xdmf")
    assert any((tmp_path / "plots").glob("*.png"))


def test_spheric2_probe_columns(cli, tmp_path):
    """SPHERIC Test 2 at 0.05 m writes P1..P8 [Pa], H1..H4 [m], then P1..P8 filtered [Pa]."""
    proc = cli("run", "spheric-2", "--out", str(tmp_path), "--max-steps", "3", "--quiet",
               "--set", "sph.particle_spacing_m=0.05")
    assert proc.returncode == 0, proc.stderr
    with (tmp_path / "probes.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == (["time_s"] + [f"P{i}" for i in range(1, 9)] + [f"H{i}" for i in range(1, 5)]
                       + [f"P{i}_filtered" for i in range(1, 9)])
    # H4 stands in the initial column: it reads the 0.55 m water depth within a spacing
    assert abs(float(rows[1][12]) - 0.55) < 0.05
    assert rows[1][1:9] == rows[1][13:]  # the first sample: the filter holds it back in time


def test_list_and_show(cli):
    out = cli("list")
    assert out.returncode == 0
    for name in builtin_names():
        assert name in out.stdout
    shown = cli("show", "dam-break-2d", "--set", "dam_break.column_height_m=0.292")
    assert shown.returncode == 0
    assert "column_height_m = 0.292" in shown.stdout
