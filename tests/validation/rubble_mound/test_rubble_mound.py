"""Rubble mound by gravity deposition: porosity of a narrow gradation and a still mound (README.md).

Issue 19, acceptance 1. A mound of four-sphere clump stones (0.045-0.055 m, D85/D15 = 1.15; 2160
placed, about 970 kept) is settled by ``pipelines.mound.deposit`` (85,000 DEM sub-steps), then
left alone for 2 s in a system rebuilt from the settled state, as a run would load it: ``slow``
(16 min wall on the shared 2-core VM).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.mound import Flume, MoundConfig, deposit, system_of

CFG = MoundConfig(shape="clump4", d_min_m=0.045, d_max_m=0.055, crest_height_m=0.35,
                  crest_width_m=0.3, crest_center_x_m=1.0, seaward_slope=1.5, harbour_slope=1.5,
                  seed=0)
FLUME = Flume((0.0, 0.0, 0.0), (2.0, 0.4, 1.0))
#: random loose to random close packing of spheres (Scott & Kilgour 1969), friction and the
#: clumps' shape within it: the band of issue 19, acceptance 1.
POROSITY_BAND = (0.35, 0.45)
#: a settled mound left alone: no stone moves more than this many of its diameters in 2 s.
STILL_DIAMETERS = 0.1


@pytest.fixture(scope="module")
def mound():
    return deposit(CFG, 1.0, FLUME)


@pytest.mark.slow
def test_porosity_of_a_narrow_gradation(mound, record_validation):
    d = mound
    assert d.settled, f"not settled: kinetic energy {d.kinetic_energy_j:.3g} J"
    lo, hi = np.array(d.porosity["box_lower_m"]), np.array(d.porosity["box_upper_m"])
    assert np.all(hi - lo >= 2.0 * CFG.d_max_m), "the measurement box is too small"
    n = d.porosity["porosity_box"]
    print("rubble_mound:", d.summary())
    record_validation("rubble_mound", "porosity in the interior box, D85/D15 = 1.15",
                      n, 0.40, 0.05, error="absolute")
    assert POROSITY_BAND[0] <= n <= POROSITY_BAND[1]
    # mass books of the trim: placed = kept + removed
    assert d.placed_mass_kg == pytest.approx(float(d.stones.mass.sum()) + d.removed_mass_kg,
                                             rel=1e-12)


@pytest.mark.slow
def test_settled_mound_stays_still(mound, record_validation):
    dem = system_of(CFG, FLUME, mound.stones)
    start = np.array(dem.host("body_position"), copy=True)
    for _ in range(20):
        dem.advance(0.1)
    moved = np.linalg.norm(dem.host("body_position") - start, axis=1) / mound.stones.diameter
    record_validation("rubble_mound", "largest stone displacement in 2 s [d]", float(moved.max()),
                      0.0, STILL_DIAMETERS, error="value")
    worst = int(np.argmax(moved))
    print(f"rubble_mound: largest move {moved[worst]:.3g} d of the stone at {start[worst]}; "
          f"99th percentile {np.quantile(moved, 0.99):.3g} d")
    assert moved.max() < STILL_DIAMETERS, f"stone at {start[worst]} moved {moved[worst]:.3g} d"
