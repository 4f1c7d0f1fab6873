"""The GPU advance: sub-steps without host synchronisation, replayed from a snapshot when needed."""

from __future__ import annotations

import numpy as np

from .allocation import SNAPSHOT_ARRAYS


class DeviceReplay:
    """``advance`` on the GPU: one status read-back per advance, replay on overflow or fracture."""

    def _advance_device(self, dt: float, n_sub: int) -> None:
        """GPU advance: all sub-steps on the device, one status read-back at the end.

        Contact overflow and fracture are noted on the device (``note_overflow``,
        ``note_failure``) and read once at the end. On overflow the capacity is doubled and the
        advance repeated from a device snapshot; when a quadruple failed in sub-step k, the
        snapshot is restored, the first k + 1 sub-steps are replayed, the failed quadruples
        removed and the rest of the interval advanced the same way. The result is that of the
        CPU backend, which stops its compiled loop at the same sub-step. A pass that finds a
        failure wastes the sub-steps after it; once a quadruple has failed in an advance, the
        rest of it runs in passes of at most ``FRACTURE_PASS_SUBSTEPS`` sub-steps (a status
        read-back each), so a body that goes on breaking costs a few sub-steps per failure, not
        the rest of the advance each time. Intact bodies read back once per advance.
        """
        k = self.kernels
        remaining = n_sub
        pass_length = n_sub
        while remaining > 0:
            if self._stale:
                self._refresh_after_fracture()
            saved = {name: k.copy(getattr(self, name)) for name in SNAPSHOT_ARRAYS}
            saved_hist = [[k.copy(a) for a in pair] for pair in self._hist]
            t0, steps0 = self.time, self.steps
            run = min(remaining, pass_length)
            while True:
                k.fill_zero(self._overflow_seen)
                self._first_failure.copy_to_device(self._no_failure)
                self._assemble_loads()
                for i in range(run):
                    self._substep_drift(dt)
                    self._substep_forces(dt, deferred=True)
                    if self._has_failure:
                        k.note_failure(self.element_alive, self.element_damage, i,
                                       self._first_failure)
                status = self._read_status()
                first = int(k.to_host(self._first_failure)[0]) if self._has_failure else -1
                if not status.overflow and (first < 0 or run == first + 1):
                    break
                for name, array in saved.items():
                    getattr(self, name).copy_to_device(array)
                self._hist = [[k.copy(a) for a in pair] for pair in saved_hist]
                self.time, self.steps = t0, steps0
                if status.overflow:
                    self._grow_history()
                    saved_hist = [[k.copy(a) for a in pair] for pair in self._hist]
                else:
                    run = first + 1  # replay up to the sub-step that found the failure
            remaining -= run
            if first >= 0:
                alive = self.host("element_alive")
                self._remove_elements(np.flatnonzero(
                    (alive == 1) & (self.host("element_damage") >= 1.0)))
                pass_length = self._fracture_pass_substeps()
        self._grid_from_status()
        k.fill_zero(self.external_force)
        self._assemble_loads()
        self._update_elastic_summaries()
        if status.non_finite:
            self._check_finite(dt)
