"""Outflow sink of the tsunami cases: fluid particles past ``tsunami.sink_x_m`` leave the run.

After every step the fluid particles with x > ``sink_x`` (or a non-finite x) are deleted; the fluid
arrays shrink and ``FluidSystem`` re-sizes its per-particle buffers and cell lists to the count.
The test for a particle past the sink runs on the system's backend, so a GPU returns one integer a
step, not the fluid positions.
"""

from __future__ import annotations

import numpy as np

from sph_core.system import ParticleSet

PARTICLE_FIELDS = ("position", "velocity", "acceleration", "density", "mass", "volume",
                   "pressure", "ids", "tag")


def subset(ps: ParticleSet, keep: np.ndarray) -> ParticleSet:
    """The particles of ``ps`` where ``keep`` (bool (n,)) is True (host arrays)."""
    arrays = {}
    for name in PARTICLE_FIELDS:
        a = getattr(ps, name)
        arrays[name] = np.ascontiguousarray(a[:, keep] if a.ndim == 2 else a[keep])
    return ParticleSet(**arrays)


class OutflowSink:
    """Deletes the fluid past ``sink_x`` [m]; ``removed`` counts the particles deleted."""

    def __init__(self, sink_x: float) -> None:
        """Sink at x = ``sink_x`` [m]."""
        self.sink_x = sink_x
        self.removed = 0

    def after_step(self, system) -> None:
        """Delete the fluid particles past the sink (through host copies, rarely on a device)."""
        if not self._past_sink(system):
            return
        keep = system.host("fluid", "position")[0] <= self.sink_x
        if not keep.all():
            self.removed += int(keep.size - keep.sum())
            k = system.kernels
            system.fluid = subset(system.fluid.on_host(k), keep).converted(k, system.dtype)

    def _past_sink(self, system) -> bool:
        """Whether a fluid particle is past ``sink_x`` (or not finite), counted on the backend."""
        from coupling.system import load_backend

        position = system.fluid.position
        if position.dtype != np.float64:  # a float32 fluid: the host test (one kernel signature)
            return not bool(np.all(system.host("fluid", "position")[0] <= self.sink_x))
        return load_backend(system.backend).count_beyond(position, 0, float(self.sink_x)) > 0
