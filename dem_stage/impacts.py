"""What the impact bookkeeping reads: contact-force peaks and the contact rows of a struck body."""

from __future__ import annotations

import numpy as np


class Impacts:
    """Running contact-force peaks per body and the contacts of one body with the others."""

    def contact_peaks(self, reset: bool = True) -> np.ndarray:
        """(nb, 2) peak |contact force| of every rigid body since the last reset [N].

        Column 0: from other bodies' spheres (collisions, impacts on fixed clumps); column 1:
        from the planes (floor, walls). Evaluated after every sub-step (``_reduce_contacts``), so
        impacts shorter than the caller's step are not missed. QDEM bodies read 0.

        Args:
            reset: zero the running peaks after reading them (the next call covers the interval
                from now on).
        """
        self.finalize()
        peaks = np.array(self.host("body_contact_peak"), copy=True)
        if reset:
            self.kernels.fill_zero(self.body_contact_peak)
        return peaks

    def struck_contacts(self, body: int) -> dict[str, np.ndarray]:
        """Sphere contacts of body ``body`` with other bodies' spheres, from the last evaluation.

        One row per (sphere of the body whose contact force less its wall force is not zero,
        current contact partner of another body), ordered by the sphere's place in the body and
        the contact's slot in its list. On the GPU a kernel compacts the rows on the device
        (``collect_struck_contacts``), so the host reads a counter and the k rows rather than
        the state of every sphere; the rows are the same on both backends.

        Args:
            body: the body's index.

        Returns:
            ``sphere``, ``partner`` (k,) sphere indices; ``force`` (k, 3) the sphere's contact
            force less its wall force [N]; ``position``, ``partner_position`` (k, 3) [m];
            ``velocity``, ``partner_velocity`` (k, 3) [m/s]; ``radius``, ``partner_radius``
            (k,) [m].
        """
        self.finalize()
        ptr = self.host("body_sphere_ptr")
        mine = self.host("body_sphere")[ptr[body]:ptr[body + 1]]
        count, partner = self._hist[0][0], self._hist[0][1]
        if self.on_device:
            rows_int, rows_float = self._collect_struck_contacts(body, mine, count, partner)
            order = np.lexsort((rows_int[:, 1], rows_int[:, 0]))
            rows_int, rows_float = rows_int[order], rows_float[order]
            s, p = rows_int[:, 2], rows_int[:, 3]
            f = rows_float
            return {"sphere": s, "partner": p, "force": f[:, 0:3], "position": f[:, 3:6],
                    "partner_position": f[:, 6:9], "velocity": f[:, 9:12],
                    "partner_velocity": f[:, 12:15], "radius": f[:, 15],
                    "partner_radius": f[:, 16]}
        force = self.contact_force[mine] - self.wall_force[mine]
        hit = np.flatnonzero(np.any(force != 0.0, axis=1))
        spheres, force = mine[hit], force[hit]
        cap = partner.shape[1]
        rows = np.repeat(np.arange(spheres.size), cap)
        cols = np.tile(np.arange(cap), spheres.size)
        p = partner[spheres][rows, cols]
        keep = (cols < count[spheres][rows]) & (p >= 0)
        rows, p = rows[keep], p[keep]
        keep = self.body_id[p] != body
        rows, p = rows[keep], p[keep]
        s = spheres[rows]
        return {"sphere": s, "partner": p, "force": force[rows], "position": self.position[s],
                "partner_position": self.position[p], "velocity": self.velocity[s],
                "partner_velocity": self.velocity[p], "radius": self.radius[s],
                "partner_radius": self.radius[p]}

    def _collect_struck_contacts(self, body: int, mine: np.ndarray, count, partner):
        """Device rows of ``struck_contacts`` (host copies of the k rows found)."""
        k = self.kernels
        cache = getattr(self, "_struck_buffers", None)
        if cache is None:
            cache = self._struck_buffers = {"counter": k.zeros(1, np.int64), "spheres": {}}
        if body not in cache["spheres"]:
            cache["spheres"][body] = k.to_device(mine)
        capacity = cache.get("capacity", 64)
        while True:
            if cache.get("capacity") != capacity:
                cache["capacity"] = capacity
                cache["int"] = k.zeros((capacity, 4), np.int64)
                cache["float"] = k.zeros((capacity, k.STRUCK_FLOAT_COLUMNS))
            cache["counter"].copy_to_device(np.zeros(1, np.int64))  # (fill_zero: float arrays)
            k.collect_struck_contacts(
                cache["spheres"][body], body, self.contact_force, self.wall_force, count,
                partner, self.body_id, self.position, self.velocity, self.radius,
                cache["counter"], cache["int"], cache["float"])
            found = int(k.to_host(cache["counter"])[0])
            if found <= capacity:
                break
            capacity = 2 * found
        if found == 0:
            return np.zeros((0, 4), np.int64), np.zeros((0, k.STRUCK_FLOAT_COLUMNS))
        return k.to_host(cache["int"][:found]), k.to_host(cache["float"][:found])
