"""``DemSystem.finalize``: the structure-of-arrays state, the quadruples and bonds, the GPU copies.

The array lists below say which arrays the kernels only read after ``finalize`` (static: on the GPU
a host copy is kept for host-side logic), which they change (state: device-only on the GPU), and
which a GPU advance snapshots to replay sub-steps after an overflow or a fracture.
"""

from __future__ import annotations

import numpy as np

from particles.motion import ELASTIC, FREE

from . import contact_math, failure_math, qdem_math, status
from .bodies import BodySpec, band_width, quaternion_momentum, matrix_to_quaternion, spheres_of
from .errors import InputError

# Arrays that never change after ``finalize``: on the GPU a host copy is kept for host-side logic.
STATIC_ARRAYS = (
    "body_motion", "body_rigid", "body_id", "radius", "mass", "body_mass", "body_inertia",
    "body_inertia_z", "body_offset", "fixed", "compliance", "shear_compliance", "inv_mass",
    "rigid_spheres", "qdem_particles", "body_sphere_ptr", "body_sphere", "plane_point",
    "plane_normal", "tetrahedra", "element_volume", "element_lambda", "element_mu",
    "element_damping_time", "element_tensile_strength", "element_compressive_strength",
    "element_criterion", "element_ultimate_index", "element_body", "element_dm_inv",
    "node_element_ptr", "node_element_slot", "bond_ptr", "bond_partner", "body_self_contact",
    "elastic_sphere_ptr", "elastic_sphere", "_kick_mass", "_contact_inv_mass",
)
# State the kernels change (device-only on the GPU; ``host(name)`` copies it back).
STATE_ARRAYS = (
    "position", "velocity", "omega", "body_position", "body_quaternion", "body_momentum",
    "body_velocity", "body_omega", "body_force", "body_torque", "external_force", "contact_force",
    "contact_torque", "total_force", "element_force", "element_stress", "element_failure_index",
    "element_damage", "element_alive", "bond_count", "active", "_cell_of", "_sorted", "_overflow",
    "_max_overlap", "_max_overlap_partner", "wall_force", "body_contact_force", "body_wall_force",
    "body_contact_peak", "body_contact_peak_run", "body_contact_peak_time",
)
# Restored when a GPU advance is repeated after a contact-list overflow or a fracture.
SNAPSHOT_ARRAYS = (
    "position", "velocity", "omega", "body_position", "body_quaternion", "body_momentum",
    "body_velocity", "body_omega", "body_force", "body_torque", "contact_force", "contact_torque",
    "total_force", "element_force", "element_stress", "element_failure_index", "element_damage",
    "wall_force", "body_contact_force", "body_wall_force", "body_contact_peak",
    "body_contact_peak_run", "body_contact_peak_time",
)


class Allocation:
    """The state laid out once, the quadruples, bonds and contact history, device copies."""

    def finalize(self) -> None:
        """Validate the whole input once, allocate the state and evaluate the initial forces."""
        if self._final:
            return
        if not self._bodies:
            raise InputError("the DEM system has no bodies")
        bodies = self._bodies
        nb = len(bodies)
        counts = np.array([len(b.centers) for b in bodies])
        first = np.concatenate([[0], np.cumsum(counts)])
        n = int(first[-1])
        self.n_spheres = n
        self.n_bodies = nb
        self.body_names = [b.name for b in bodies]
        self.body_motion = np.array([b.kind for b in bodies], dtype=np.int64)
        self.body_rigid = (self.body_motion != ELASTIC).astype(np.uint8)
        self.body_id = np.repeat(np.arange(nb, dtype=np.int64), counts)
        self.radius = np.concatenate([b.radii for b in bodies]).astype(np.float64)
        self.mass = np.concatenate([b.sphere_mass for b in bodies]).astype(np.float64)
        self.body_mass = np.array([b.mass for b in bodies])
        self.body_inertia = np.array([b.principal for b in bodies])
        self.body_position = np.array([b.com for b in bodies])
        self.body_velocity = np.array([b.velocity for b in bodies])
        self.body_omega = np.array([b.omega for b in bodies])
        if self.planar:
            self.body_velocity[:, 2] = 0.0
            self.body_omega[:, :2] = 0.0
        self.body_quaternion = np.zeros((nb, 4))
        self.body_momentum = np.zeros((nb, 4))
        self.body_inertia_z = np.ones(nb)
        self.body_force = np.zeros((nb, 3))
        self.body_torque = np.zeros((nb, 3))
        self.position = np.zeros((n, 3))
        self.velocity = np.zeros((n, 3))
        self.omega = np.zeros((n, 3))
        self.body_offset = np.zeros((n, 3))
        self.fixed = np.zeros(n, dtype=np.uint8)
        self.active = np.ones(n, dtype=np.uint8)
        inv_body_mass = np.zeros(n)
        e_mod = np.repeat([b.youngs_modulus for b in bodies], counts)
        nu = np.repeat([b.poisson_ratio for b in bodies], counts)
        shear = e_mod / (2.0 * (1.0 + nu))
        self.compliance = (1.0 - nu**2) / e_mod
        self.shear_compliance = (2.0 - nu) / shear
        for k, b in enumerate(bodies):
            sl = slice(first[k], first[k + 1])
            if b.kind == ELASTIC:
                self.position[sl] = b.centers
                self.velocity[sl] = b.velocity
                if self.planar:
                    self.velocity[sl, 2] = 0.0
                self.fixed[sl] = b.fixed_mask.astype(np.uint8)
                inv_body_mass[sl] = np.where(b.fixed_mask, 0.0, 1.0 / b.sphere_mass)
                self.active[sl] = b.lattice.surface.astype(np.uint8)
                self.body_quaternion[k] = [1.0, 0.0, 0.0, 0.0]
                continue
            q = matrix_to_quaternion(b.axes)
            self.body_quaternion[k] = q
            self.body_offset[sl] = (b.centers - b.com) @ b.axes
            body_l = b.principal * (b.axes.T @ self.body_omega[k])
            self.body_momentum[k] = quaternion_momentum(q, body_l)
            self.body_inertia_z[k] = float(b.extra["inertia_tensor"][2, 2])
            inv_body_mass[sl] = 1.0 / b.mass if b.kind == FREE else 0.0
        self.inv_mass = inv_body_mass
        self.rigid_spheres = np.flatnonzero(self.body_rigid[self.body_id] == 1).astype(np.int64)
        self.qdem_particles = np.flatnonzero(self.body_rigid[self.body_id] == 0).astype(np.int64)
        self.body_sphere_ptr, self.body_sphere = spheres_of(self.body_rigid == 1, counts)
        self.elastic_sphere_ptr, self.elastic_sphere = spheres_of(self.body_rigid == 0, counts)
        self._build_elements(bodies, first)
        if self._planes:
            self.plane_point = np.array([p[0] for p in self._planes])
            self.plane_normal = np.array([p[1] for p in self._planes])
        else:
            self.plane_point = np.zeros((0, 3))
            self.plane_normal = np.zeros((0, 3))
        self.external_force = np.zeros((n, 3))
        self.contact_force = np.zeros((n, 3))
        self.contact_torque = np.zeros((n, 3))
        self.wall_force = np.zeros((n, 3))
        self.body_contact_force = np.zeros((nb, 3))
        self.body_wall_force = np.zeros((nb, 3))
        self.body_contact_peak = np.zeros((nb, 2))
        self.body_contact_peak_run = np.zeros((nb, 2))
        self.body_contact_peak_time = np.zeros(nb)
        self.total_force = np.zeros((n, 3))
        self._cell_of = np.zeros(n, dtype=np.int64)
        self._sorted = np.zeros(n, dtype=np.int64)
        if not self.on_device:
            # the CPU grid has at most 4 n_active + 64 cells (``cpu.bin_spheres``)
            self._cell_start = np.zeros(4 * n + 66, dtype=np.int64)
            self._cell_fill = np.zeros(4 * n + 66, dtype=np.int64)
            self._grid_origin = np.zeros(3)
        self._overflow = np.zeros(n, dtype=np.uint8)
        self._max_overlap = np.zeros(n)
        self._max_overlap_partner = np.zeros(n, dtype=np.int64)
        self._allocate_history(max(int(self.contact.history_capacity), 1))
        # Contact detection is skipped when nothing can touch: one body, no walls, no fracture.
        self._needs_contacts = bool(nb > 1 or self._planes or np.any(self.body_self_contact))
        # Sphere pairs can only touch between bodies or inside a breakable one; else planes only.
        self._needs_pairs = bool(nb > 1 or np.any(self.body_self_contact))
        law = contact_math.CONTACT_LAWS[self.contact.law]
        self._law = law
        e = float(self.contact.restitution)
        self._damping = (
            contact_math.linear_damping_ratio(e)
            if law == contact_math.LINEAR
            else contact_math.tsuji_alpha(e)
        )
        self._alive_count = int(self.element_alive.sum())
        self._gravity = self.gravity
        self._scale_qdem_inertia()
        self._dt_estimate = self._estimate_dt()
        if self.on_device:
            self._move_to_device()
        self._sync_spheres()
        self._final = True
        self._compute_forces(0.0)
        self._reduce_contacts()
        self._check_initial_overlap()
        self._assemble_loads()
        self._update_elastic_summaries()

    def _scale_qdem_inertia(self) -> None:
        """Mass scaling of the QDEM particles (``qdem_mass_scale`` s >= 1; off at s = 1).

        The kick and the contact dashpots see the inertial mass s m of every QDEM particle,
        gravity acts on it as g / s (the weight stays m g) and every force is unchanged, so
        a = (F + m g) / (s m): the static equilibrium, hence the static deflection and stress, is
        exactly that of s = 1; every natural frequency is divided by sqrt(s) and the stable
        sub-step (``time_step``) multiplied by sqrt(s). The dynamics is slowed: use it where the
        structure's response is quasi-static (the load rises over many scaled periods
        sqrt(s) T_1), not for drifting fragments, whose acceleration by the flow it divides by s.
        ``mass`` and every report keep the physical mass.

        References:
            Thornton, C. (2000). Numerical simulations of deviatoric shear deformation of
            granular media. Geotechnique 50(1), 43-53, doi:10.1680/geot.2000.50.1.43 (density
            scaling of quasi-static DEM).
        """
        scale = self.qdem_mass_scale
        self._kick_mass, self._contact_inv_mass = self.mass, self.inv_mass
        self._qdem_gravity = self.gravity
        if scale != 1.0:
            elastic = self.body_rigid[self.body_id] == 0
            self._kick_mass = np.where(elastic, scale * self.mass, self.mass)
            self._contact_inv_mass = np.where(elastic, self.inv_mass / scale, self.inv_mass)
            self._qdem_gravity = self.gravity / scale

    def _allocate_history(self, capacity: int) -> None:
        n = self.n_spheres
        self._hist = [
            [np.zeros(n, np.int64), np.zeros((n, capacity), np.int64), np.zeros((n, capacity, 3))]
            for _ in range(2)
        ]

    def _move_to_device(self) -> None:
        """Replace every kernel array by a device copy (host copies kept for the static ones)."""
        k = self.kernels
        for name in STATIC_ARRAYS:
            self._host_static[name] = getattr(self, name)
            setattr(self, name, k.to_device(getattr(self, name)))
        for name in STATE_ARRAYS:
            setattr(self, name, k.to_device(getattr(self, name)))
        self._hist = [[k.to_device(a) for a in pair] for pair in self._hist]
        self._gravity = k.to_device(self.gravity)
        self._qdem_gravity = k.to_device(self._qdem_gravity)
        self._overflow_seen = k.zeros(1)
        self._first_failure = k.to_device(np.full(1, -1, dtype=np.int64))
        self._no_failure = np.full(1, -1, dtype=np.int64)
        self._status = k.zeros(status.SIZE)
        self._grid = None

    def _grow_history(self) -> None:
        if self.on_device:
            k = self.kernels
            self._hist = [[k.to_host(a) for a in pair] for pair in self._hist]
            self._grow_history_host()
            self._hist = [[k.to_device(a) for a in pair] for pair in self._hist]
            return
        self._grow_history_host()

    def _grow_history_host(self) -> None:
        old_cap = self._hist[0][1].shape[1]
        new_cap = 2 * old_cap
        grown = []
        for count, partner, xi in self._hist:
            p = np.zeros((self.n_spheres, new_cap), np.int64)
            x = np.zeros((self.n_spheres, new_cap, 3))
            p[:, :old_cap] = partner
            x[:, :old_cap] = xi
            grown.append([count, p, x])
        self._hist = grown

    def _build_elements(self, bodies: list[BodySpec], first: np.ndarray) -> None:
        tets, vols, lam, mu, tau, f_t, f_c, crit, owner = [], [], [], [], [], [], [], [], []
        g_f, width = [], []
        for k, b in enumerate(bodies):
            if b.kind != ELASTIC:
                continue
            t = np.asarray(b.lattice.tetrahedra, dtype=np.int64) + first[k]
            ne = len(t)
            tets.append(t)
            vols.append(b.extra["volume"])
            la, m = qdem_math.lame_parameters(b.youngs_modulus, b.poisson_ratio)
            lam.append(np.full(ne, la))
            mu.append(np.full(ne, m))
            tau.append(np.full(ne, b.damping_time))
            width.append(band_width(b.centers[b.lattice.tetrahedra], b.extra["volume"]))
            if b.failure is None:
                crit.append(np.full(ne, -1, np.int64))
                f_t.append(np.ones(ne))
                f_c.append(np.ones(ne))
                g_f.append(np.zeros(ne))
            else:
                crit.append(np.full(ne, failure_math.CRITERION_CODES[b.failure.name], np.int64))
                f_t.append(np.full(ne, float(b.failure.tensile_strength)))
                f_c.append(np.full(ne, float(b.failure.compressive_strength)))
                g_f.append(np.full(ne, float(b.failure.fracture_energy)))
            owner.append(np.full(ne, k, np.int64))
        n = self.n_spheres
        if tets:
            self.tetrahedra = np.concatenate(tets)
            self.element_volume = np.concatenate(vols)
            self.element_lambda = np.concatenate(lam)
            self.element_mu = np.concatenate(mu)
            self.element_damping_time = np.concatenate(tau)
            self.element_tensile_strength = np.concatenate(f_t)
            self.element_compressive_strength = np.concatenate(f_c)
            self.element_criterion = np.concatenate(crit)
            self.element_fracture_energy = np.concatenate(g_f)
            self.element_band_width = np.concatenate(width)
            self.element_body = np.concatenate(owner)
        else:
            self.tetrahedra = np.zeros((0, 4), np.int64)
            self.element_volume = np.zeros(0)
            self.element_lambda = np.zeros(0)
            self.element_mu = np.zeros(0)
            self.element_damping_time = np.zeros(0)
            self.element_tensile_strength = np.zeros(0)
            self.element_compressive_strength = np.zeros(0)
            self.element_criterion = np.zeros(0, np.int64)
            self.element_fracture_energy = np.zeros(0)
            self.element_band_width = np.zeros(0)
            self.element_body = np.zeros(0, np.int64)
        self.set_ultimate_index()
        ne = len(self.tetrahedra)
        x = self.position[self.tetrahedra]
        dm = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=2)
        self.element_dm_inv = np.linalg.inv(dm) if ne else np.zeros((0, 3, 3))
        self.element_alive = np.ones(ne, dtype=np.uint8)
        self._has_failure = bool(np.any(self.element_criterion >= 0))
        # Same-body contact only where quadruples can break (rigid and unbreakable bodies: never).
        breakable = np.zeros(len(bodies), dtype=np.uint8)
        breakable[np.unique(self.element_body[self.element_criterion >= 0])] = 1
        self.body_self_contact = breakable
        self.element_force = np.zeros((ne, 4, 3))
        self.element_stress = np.zeros((ne, 6))
        self.element_failure_index = np.zeros(ne)
        self.element_damage = np.zeros(ne)
        # Transposed index node -> (element, local node), in ascending element order.
        slots = np.arange(4 * ne, dtype=np.int64)
        nodes = self.tetrahedra.ravel()
        order = np.lexsort((slots, nodes))
        local = np.full(n, -1, dtype=np.int64)
        local[self.qdem_particles] = np.arange(len(self.qdem_particles))
        per_node = np.bincount(local[nodes], minlength=len(self.qdem_particles))
        self.node_element_ptr = np.concatenate([[0], np.cumsum(per_node)]).astype(np.int64)
        self.node_element_slot = slots[order].astype(np.int64)
        # Bonds: lattice edges with the number of intact quadruples sharing them.
        if ne:
            pairs = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
            a = self.tetrahedra[:, pairs[:, 0]].ravel()
            b = self.tetrahedra[:, pairs[:, 1]].ravel()
            directed = np.stack([np.concatenate([a, b]), np.concatenate([b, a])], axis=1)
            uniq, cnt = np.unique(directed, axis=0, return_counts=True)
        else:
            uniq = np.zeros((0, 2), np.int64)
            cnt = np.zeros(0, np.int64)
        self.bond_partner = uniq[:, 1].astype(np.int64)
        self.bond_count = cnt.astype(np.int64)
        self.bond_ptr = np.concatenate([[0], np.cumsum(np.bincount(uniq[:, 0],
            minlength=n))]).astype(np.int64)

    def set_ultimate_index(self) -> None:
        """``element_ultimate_index`` kappa_u from each quadruple's G_f, E, f_t and band width
        (``failure_math.ultimate_index``); again after a strength is changed (a residual
        strength at the hand-over), on the GPU into the device array and its host copy."""
        final = self._final
        get = self.host if final else (lambda name: getattr(self, name))
        lam, mu = get("element_lambda"), get("element_mu")
        e_mod = mu * (3.0 * lam + 2.0 * mu) / (lam + mu) if len(mu) else np.zeros(0)
        values = np.array([
            failure_math.ultimate_index(float(g), float(e), float(f), float(h))
            for g, e, f, h in zip(self.element_fracture_energy, e_mod,
                                  get("element_tensile_strength"), self.element_band_width,
                                  strict=True)], dtype=np.float64)
        if not final:
            self.element_ultimate_index = values
        elif self.on_device:
            self._host_static["element_ultimate_index"] = values
            self.element_ultimate_index.copy_to_device(values)
        else:
            self.element_ultimate_index[:] = values

    def _check_initial_overlap(self) -> None:
        max_overlap = self.host("_max_overlap")
        body_id = self.host("body_id")
        worst = int(np.argmax(max_overlap))
        if max_overlap[worst] > self.initial_overlap_tolerance:
            partner = int(self.host("_max_overlap_partner")[worst])
            other = (
                self._planes[-1 - partner][2]
                if partner < 0
                else f"'{self.body_names[body_id[partner]]}'"
            )
            raise InputError(
                f"body '{self.body_names[body_id[worst]]}' overlaps {other} at start by "
                f"{max_overlap[worst]:.3g} of the radius (tolerance "
                f"{self.initial_overlap_tolerance})"
            )
