"""Fragments of a broken QDEM body: labels, ranking, peak speeds and the ``damage.json`` list.

After a hand-over (``pipelines.handover_build``) the structure is one QDEM body; its intact
quadruples hold its particles together. A fragment is a connected component of intact quadruples
(label propagation over the quadruples, vectorised with ``np.minimum.at`` and ``bincount``); a
particle left with no intact quadruple is a loose particle. Fragments are ranked by mass, the
heaviest first: the ranking of ``damage.json``, of the snapshots' ``fragment`` field and of the
impact parts (``pipelines.impacts``).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def fragment_labels(tetrahedra: np.ndarray, alive: np.ndarray, n: int) -> np.ndarray:
    """(n,) lowest particle index of each particle's connected component of intact quadruples.

    Args:
        tetrahedra: (m, 4) particle indices of the quadruples.
        alive: (m,) 1 = intact.
        n: number of particles.
    """
    label = np.arange(n)
    tets = tetrahedra[alive == 1]
    while tets.size:
        new = label.copy()
        np.minimum.at(new, tets.ravel(), np.repeat(label[tets].min(axis=1), 4))
        new = new[new]
        if np.array_equal(new, label):
            break
        label = new
    return label


def fragment_order(mass: np.ndarray, quadruples: np.ndarray) -> np.ndarray:
    """Indices of the bonded pieces (``quadruples`` > 0), heaviest first (ties by index).

    Args:
        mass: (k,) mass of each piece [kg]; quadruples: (k,) intact quadruples in it.
    """
    bonded = np.flatnonzero(quadruples > 0)
    return bonded[np.argsort(-mass[bonded], kind="stable")]


class FragmentTracker:
    """The pieces of the handed-over QDEM body ``dem_body`` of ``dem`` over the rest of a run.

    Attributes:
        dem: the hand-over's DEM. dem_body: the QDEM body's index in it.
        start_position: (n, 3) where each particle of the body started [m]: fragment
            displacements are measured from here (a restart rebuilds the same body, so it is not
            checkpointed).
        peak_speed: (n,) peak speed of each particle's fragment so far [m/s] (checkpointed).
    """

    def __init__(self, dem, dem_body: int, start_position: np.ndarray) -> None:
        """Track ``dem_body`` of ``dem`` from ``start_position`` (n, 3) [m]."""
        self.dem = dem
        self.dem_body = dem_body
        self.start_position = start_position
        self.peak_speed = np.zeros(start_position.shape[0])
        self._parts_cache = None

    def pieces(self, system) -> tuple[np.ndarray, ...]:
        """Fragment of each particle (n,); per fragment mass, centre (k, 3), velocity (k, 3), quads
        and the centre of the same particles at the hand-over (k, 3) [m].

        Label propagation as in ``DemSystem.fragments``, vectorised over fragments (bincount).
        """
        dem = system.dem
        ids = np.flatnonzero(dem.host("body_id") == self.dem_body)
        elems = dem.host("element_body") == self.dem_body
        first = ids[0]
        tets = dem.host("tetrahedra")[elems] - first
        alive = dem.host("element_alive")[elems]
        label = fragment_labels(tets, alive, ids.size)
        _, inv = np.unique(label, return_inverse=True)
        m = dem.host("mass")[ids]
        position, velocity = dem.host("position")[ids], dem.host("velocity")[ids]
        mass = np.bincount(inv, weights=m)
        com = np.stack([np.bincount(inv, weights=m * position[:, a]) for a in range(3)], 1)
        mom = np.stack([np.bincount(inv, weights=m * velocity[:, a]) for a in range(3)], 1)
        quads = np.bincount(inv[tets[alive == 1][:, 0]], minlength=mass.size)
        start = np.stack([np.bincount(inv, weights=m * self.start_position[:, a])
                          for a in range(3)], 1)
        return inv, mass, com / mass[:, None], mom / mass[:, None], quads, start / mass[:, None]

    def sample(self, system) -> None:
        """Raise each particle's peak speed to its fragment's speed now."""
        inv, _, _, vel, _, _ = self.pieces(system)
        speed = np.linalg.norm(vel, axis=1)[inv]
        np.maximum(self.peak_speed, speed, out=self.peak_speed)

    def solid_labels(self, system, body, solid_ids: np.ndarray) -> np.ndarray:
        """Fragment rank of each solid particle (see ``DamageMonitor.solid_fragment_labels``).

        Args:
            system: the coupled system after the hand-over.
            body: the structure's ``BodySpec`` (first_id, count).
            solid_ids: (ns,) ids of the solid particles in snapshot order.
        """
        inv, mass, _, _, quads, _ = self.pieces(system)
        order = fragment_order(mass, quads)
        rank = np.zeros(mass.size, np.int64)
        rank[order] = np.arange(1, order.size + 1)
        local = np.asarray(solid_ids, np.int64) - body.first_id
        mine = (local >= 0) & (local < body.count)
        out = np.full(local.size, -1, np.int64)
        out[mine] = rank[inv[local[mine]]]
        return out

    def striker_parts(self, dem) -> tuple[np.ndarray, dict]:
        """Impact parts of the broken structure: (per-sphere label (n_spheres,), descriptions).

        The label of a particle is the lowest particle index of its fragment (stable while the
        fragment holds that particle) or -1 off the structure; each (DEM body, label) is
        described by ``kind`` ("fragment" or "loose particle"), ``rank`` (1 = the heaviest
        fragment now, as in ``damage.json``; 0 loose), ``mass_kg`` and ``particles``.
        """
        n = dem.n_spheres
        labels = np.full(n, -1, np.int64)
        if dem is not self.dem:
            return labels, {}
        key = (id(dem), len(dem.fracture_events))  # pieces change only when quadruples fail
        cached = self._parts_cache
        if cached is not None and cached[0] == key:
            return cached[1], cached[2]
        ids = np.flatnonzero(dem.host("body_id") == self.dem_body)
        elems = dem.host("element_body") == self.dem_body
        tets = dem.host("tetrahedra")[elems] - ids[0]
        alive = dem.host("element_alive")[elems]
        root = fragment_labels(tets, alive, ids.size)
        labels[ids] = root
        roots, inv = np.unique(root, return_inverse=True)
        mass = np.bincount(inv, weights=dem.host("mass")[ids])
        count = np.bincount(inv)
        quads = np.bincount(inv[tets[alive == 1][:, 0]], minlength=roots.size)
        rank = np.zeros(roots.size, np.int64)
        order = fragment_order(mass, quads)
        rank[order] = np.arange(1, order.size + 1)
        parts = {(self.dem_body, int(r)): {
            "kind": "fragment" if quads[k] > 0 else "loose particle", "rank": int(rank[k]),
            "mass_kg": float(mass[k]), "particles": int(count[k])}
            for k, r in enumerate(roots.tolist())}
        self._parts_cache = (key, labels, parts)
        return labels, parts

    def report(self, system, density_kg_m3: float) -> dict[str, Any]:
        """The pieces at the end for ``damage.json`` (after a last ``sample``), heaviest first.

        Args:
            system: the coupled system after the hand-over.
            density_kg_m3: the structure's density: a fragment's FEM volume is mass / density
                (the lattice's density is scaled to the mass).
        """
        self.sample(system)
        inv, mass, com, vel, quads, start = self.pieces(system)
        peak = np.zeros(mass.size)
        np.maximum.at(peak, inv, self.peak_speed)
        bonded = np.flatnonzero(quads > 0)
        order = fragment_order(mass, quads)
        data: dict[str, Any] = {"fragment_count": int(bonded.size),
                                "loose_particles": int(mass.size - bonded.size),
                                "loose_mass_kg": float(mass[quads == 0].sum())}
        loose = quads == 0
        if loose.any():  # particles of failed quadruples, as one debris cloud
            data["loose_center_m"] = (
                (mass[loose, None] * com[loose]).sum(axis=0) / mass[loose].sum()).tolist()
            data["loose_peak_speed_m_s"] = float(peak[loose].max())
        moved = np.linalg.norm(com - start, axis=1)
        data["fragments"] = [
            {"mass_kg": float(mass[i]), "volume_m3": float(mass[i] / density_kg_m3),
             "mass_fraction": float(mass[i] / mass.sum()),
             "start_position_m": start[i].tolist(), "final_position_m": com[i].tolist(),
             "displacement_m": float(moved[i]),
             "final_velocity_m_s": vel[i].tolist(), "peak_speed_m_s": float(peak[i]),
             "quadruples": int(quads[i])} for i in order]
        data["max_fragment_displacement_m"] = (float(moved[bonded].max()) if bonded.size
                                               else 0.0)
        return data
