"""CPU/CUDA parity of the porous-zone drag (sph_core.porous): the kernel and a full step."""

from __future__ import annotations

import numpy as np
import pytest
from sph_cases import both_backends, by_id, relative_difference, walled_box_2d

from sph_core.backends import cpu as cpu_kernels
from sph_core.porous import UNBOUNDED, PorousZone, PorousZones

pytestmark = pytest.mark.cuda

TOL = 1e-12


def _zones() -> PorousZones:
    """A box over the left half of the walled box and a trapezoid over the right (2-D)."""
    box = PorousZone((0.0, 0.0, -UNBOUNDED), (0.05, 0.03, UNBOUNDED), 800.0, 5.0e3)
    trapezoid = PorousZone((0.05, 0.0, -UNBOUNDED), (0.1, 0.06, UNBOUNDED), 30.0, 3.0e4,
                           profile=((0.05, 0.06), (0.07, 0.06), (0.1, 0.0)))
    return PorousZones([box, trapezoid], 2)


def test_drag_kernel_agrees():
    """One call on random points and velocities: the same velocities; outside untouched."""
    from sph_core.backends import cuda as gpu_kernels

    rng = np.random.default_rng(7)
    n = 64
    pos = np.vstack([rng.uniform(-0.01, 0.11, n), rng.uniform(-0.01, 0.08, n), np.zeros(n)])
    vel = rng.normal(0.0, 0.5, (3, n))
    tag = np.zeros(n, dtype=np.int64)
    zones = _zones()
    out_cpu = vel.copy()
    cpu_kernels.apply_porous_drag(pos, out_cpu, tag, zones.box, zones.profile, zones.vertices,
                                  zones.coef, zones.vertical, 1e-3)
    box, profile, vertices, coef = zones.arrays(gpu_kernels, np.float64)
    vel_gpu = gpu_kernels.to_device(vel)
    gpu_kernels.apply_porous_drag(gpu_kernels.to_device(pos), vel_gpu, gpu_kernels.to_device(tag),
                                  box, profile, vertices, coef, zones.vertical, 1e-3)
    out_gpu = gpu_kernels.to_host(vel_gpu)
    inside = zones.membership(pos) >= 0
    assert 0 < inside.sum() < n
    assert np.all(out_cpu[:, ~inside] == vel[:, ~inside])
    assert np.all(np.abs(out_cpu[:, inside]) < np.abs(vel[:, inside]))
    assert relative_difference(out_cpu, out_gpu) <= TOL


def test_two_steps_with_zones_agree():
    """Two full steps of the walled box with both zones: velocities agree by particle id."""
    cpu, gpu = both_backends(walled_box_2d())
    plain = both_backends(walled_box_2d())[0]  # CPU, no zones
    for s in (cpu, gpu):
        s.porous_zones = _zones()
    for _ in range(2):
        for s in (cpu, gpu, plain):
            s.step()
    a, b = by_id(cpu, "fluid", "velocity"), by_id(gpu, "fluid", "velocity")
    assert relative_difference(a, b) <= TOL
    assert relative_difference(by_id(plain, "fluid", "velocity"), a) > 1e-3  # the drag acted
