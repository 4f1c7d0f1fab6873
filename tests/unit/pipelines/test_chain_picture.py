"""``tsunami render RUN``: the chain picture (before, at the failure, after the impact) from
particles.h5 with the fragments of the broken structure coloured (pipelines.plots).

The run directory is written by hand (SnapshotWriter, as the runner writes it): the wall's
solids fixed in the first snapshot, then moving with ``fragment`` labels, two fragments and
loose particles. The picture must show each fragment in its colour, and the moments must be
those of damage.json. Run in a subprocess: h5py cannot load after dolfinx in one process.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

SCRIPT = r'''
import json, sys
from pathlib import Path

import pytest
import matplotlib.colors, matplotlib.image
import numpy as np
from pipelines import plots
from pipelines.cli import main
from pipelines.config import to_dict
from pipelines.output import SnapshotWriter
from pipelines.scenario import load_scenario
from sph_core.system import make_particles

out = Path(sys.argv[1])
scn = load_scenario("seawall-collapse", [])
dx = scn.sph.particle_spacing_m
lo, hi = np.array(scn.structure.lower_m), np.array(scn.structure.upper_m)
wall = np.array([[x, y, z] for x in np.arange(lo[0] + dx / 2, hi[0], dx)
                 for y in np.arange(dx / 2, hi[1], dx) for z in np.arange(dx / 2, hi[2], dx)])
n = len(wall)
rng = np.random.default_rng(2)
fluid_x = rng.uniform([0, 0, 0], [3, 1.6, 3], (600, 3))

def particles(x, first_id):
    return make_particles(np.ascontiguousarray(x.T), volume=np.full(len(x), dx**3),
                          density=np.full(len(x), 1000.0), first_id=first_id)

# pieces after the failure: the lower half (fragment 1), the upper half minus its top row
# (fragment 2), the top row loose; they move landward and the top piece falls
frag = np.where(wall[:, 2] < 1.0, 1, np.where(wall[:, 2] < hi[2] - dx, 2, 0))
snaps = SnapshotWriter(out, 3)
for t, shift in ((0.1, None), (0.3, None), (0.4, 0.1), (1.4, 2.0)):
    moving = shift is not None
    x = wall if not moving else wall + [shift, 0, 0] + (frag == 2)[:, None] * [0.0, 0, -0.9]
    snaps.write(t, particles(fluid_x + [t, 0, 0], 0), particles(x, 10000), moving,
                solid_extra={"fragment": frag} if moving else None)
(out / "run.json").write_text(json.dumps({"scenario": to_dict(scn), "status": "completed"}))
(out / "damage.json").write_text(json.dumps({
    "time_s": 2.0, "handover": {"time_s": 0.35},
    "impacts": [{"start_s": 1.2, "end_s": 1.25, "striker": "wall", "struck": "house"}]}))
code = main(["render", str(out)])
rgb = matplotlib.image.imread(out / "plots" / "chain.png")[..., :3]
def count(colour):
    c = np.array(matplotlib.colors.to_rgb(colour))
    return int((np.abs(rgb - c).max(axis=-1) < 0.02).sum())
third = rgb.shape[0] // 3
def count_in(colour, k):
    c = np.array(matplotlib.colors.to_rgb(colour))
    part = rgb[k * third:(k + 1) * third]
    return int((np.abs(part - c).max(axis=-1) < 0.02).sum())
print(json.dumps({
    "code": code, "times": plots.chain_times(json.loads((out / "damage.json").read_text())),
    "fragment": [count_in(plots.FRAGMENT_COLOURS[0], k) for k in range(3)],
    "fragment2": [count_in(plots.FRAGMENT_COLOURS[1], k) for k in range(3)],
    "loose": [count_in(plots.LOOSE_COLOUR, k) for k in range(3)],
    "wall_body": [count_in(plots.BODY_COLOURS[1], k) for k in range(3)],
    "names": plots.solid_families(scn, wall)[1]}))
'''


def test_render_chain_picture_colours_fragments(tmp_path):
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["code"] == 0 and (tmp_path / "plots" / "chain.png").is_file()
    # before: 0.2 s before the hand-over; at it; 0.1 s after the first impact's end
    assert got["times"] == pytest.approx([0.35 - 0.2, 0.35, 1.25 + 0.1], abs=1e-12)
    # the first panel (t = 0.1, intact: the wall in its body colour) has no fragment colour;
    # the second (t = 0.4, the first snapshot at or after the hand-over) and the third do
    assert got["fragment"][0] == 0 and got["fragment"][1] > 0 and got["fragment"][2] > 0
    assert got["fragment2"][0] == 0 and got["fragment2"][1] > 0 and got["fragment2"][2] > 0
    assert got["loose"][0] == 0 and got["loose"][1] > 0
    assert got["names"].index("wall") == 1 and got["wall_body"][0] > 0


def test_render_refuses_a_directory_without_a_run(tmp_path, cli_here):
    proc = cli_here("render", str(tmp_path))
    assert proc.returncode == 2 and "expected a run directory" in proc.stderr
    assert "Traceback" not in proc.stderr
