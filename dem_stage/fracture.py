"""Fracture of QDEM bodies: removing failed quadruples, residual strengths, fragments."""

from __future__ import annotations

import numpy as np

from .bodies import Fragment
from .errors import InputError


class Fracture:
    """Failed quadruples removed, strengths scaled, fragments labelled."""

    def _remove_elements(self, failed: np.ndarray) -> None:
        """Remove failed quadruples: unbond their edges and expose their particles to contact."""
        alive, bond_count, active = (self.host(n) for n in ("element_alive", "bond_count",
                                                            "active"))
        tetrahedra, bond_ptr, bond_partner = (self.host(n) for n in ("tetrahedra", "bond_ptr",
                                                                     "bond_partner"))
        alive[failed] = 0
        pairs = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
        for e in failed:
            t = tetrahedra[e]
            for a, b in pairs:
                for i, j in ((t[a], t[b]), (t[b], t[a])):
                    lo, hi = bond_ptr[i], bond_ptr[i + 1]
                    k = lo + int(np.searchsorted(bond_partner[lo:hi], j))
                    bond_count[k] -= 1
        active[tetrahedra[failed].ravel()] = 1
        if self.on_device:
            self.element_alive.copy_to_device(alive)
            self.bond_count.copy_to_device(bond_count)
            self.active.copy_to_device(active)
        self._alive_count = int(alive.sum())
        self._drop_spent_quadruple_limit()
        self.fracture_events.append((self.time, int(failed.size)))
        self._stale = True

    def scale_strengths(self, elements, fraction: float) -> None:
        """Multiply f_t and f_c of the quadruples ``elements`` by ``fraction`` (residual strength).

        The strengths are fixed arrays of the kernels: on the GPU the cached host copies and the
        device arrays are both updated (one upload), so both backends go on with the same values.

        Args:
            elements: quadruple indices, shape (k,).
            fraction: factor in [0, 1] [-].
        """
        self.finalize()
        if not 0.0 <= fraction <= 1.0:
            raise InputError(f"scale_strengths: fraction must be in [0, 1], got {fraction!r}")
        elements = np.asarray(elements, dtype=np.int64)
        for name in ("element_tensile_strength", "element_compressive_strength"):
            values = np.array(self.host(name), copy=True)
            values[elements] *= fraction
            self._write_static(name, values)

    def set_strengths(self, elements, tensile: float, compressive: float,
                      fracture_energy: float | None = None) -> None:
        """Give the quadruples ``elements`` other strengths (the units of a jointed body).

        Host and device arrays alike, as ``scale_strengths``; call ``set_ultimate_index`` after
        it (kappa_u follows f_t and G_f).

        Args:
            elements: quadruple indices, shape (k,).
            tensile: f_t [Pa]; compressive: f_c [Pa] (both > 0).
            fracture_energy: G_f [J/m^2] (>= 0); None keeps each quadruple's.
        """
        self.finalize()
        if not (tensile > 0.0 and compressive > 0.0 and np.isfinite(tensile)
                and np.isfinite(compressive)):
            raise InputError(f"set_strengths: f_t and f_c must be finite and > 0, got {tensile!r}, "
                             f"{compressive!r}")
        if fracture_energy is not None and not (fracture_energy >= 0.0
                                                and np.isfinite(fracture_energy)):
            raise InputError(f"set_strengths: G_f must be finite and >= 0, got "
                             f"{fracture_energy!r}")
        elements = np.asarray(elements, dtype=np.int64)
        for name, value in (("element_tensile_strength", tensile),
                            ("element_compressive_strength", compressive)):
            values = np.array(self.host(name), copy=True)
            values[elements] = value
            self._write_static(name, values)
        if fracture_energy is not None:  # host only (``set_ultimate_index`` reads it)
            self.element_fracture_energy[elements] = fracture_energy

    def _write_static(self, name: str, values: np.ndarray) -> None:
        """Replace a static array after ``finalize``: its host copy and, on the GPU, the device
        array (one upload)."""
        if self.on_device:
            self._host_static[name] = values
            getattr(self, name).copy_to_device(values)
        else:
            getattr(self, name)[:] = values

    def fragments(self) -> list[Fragment]:
        """Connected components of intact quadruples of every QDEM body (loose particles alone).

        Returns:
            Fragments sorted by body, then by lowest particle id.
        """
        self.finalize()
        label = np.arange(self.n_spheres)
        alive = self.host("tetrahedra")[self.host("element_alive") == 1]
        # Label propagation: every particle takes the smallest label of its intact quadruples.
        while alive.size:
            tet_min = label[alive].min(axis=1)
            new = label.copy()
            np.minimum.at(new, alive.ravel(), np.repeat(tet_min, 4))
            new = new[new]
            if np.array_equal(new, label):
                break
            label = new
        out = []
        n_quad = np.zeros(self.n_spheres, np.int64)
        if alive.size:
            np.add.at(n_quad, label[alive[:, 0]], 1)
        body_id, mass = self.host("body_id"), self.host("mass")
        position, velocity = self.host("position"), self.host("velocity")
        for b in np.flatnonzero(self.host("body_rigid") == 0):
            ids = np.flatnonzero(body_id == b)
            for root in np.unique(label[ids]):
                members = ids[label[ids] == root]
                m = mass[members]
                total = float(m.sum())
                out.append(
                    Fragment(
                        int(b), self.body_names[b], members, total,
                        (m[:, None] * position[members]).sum(axis=0) / total,
                        (m[:, None] * velocity[members]).sum(axis=0) / total,
                        int(n_quad[root]),
                    )
                )
        return out
