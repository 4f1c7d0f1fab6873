"""Host access, checkpoints and conserved quantities of a ``DemSystem``."""

from __future__ import annotations

import numpy as np

from particles.motion import FREE

from .allocation import STATE_ARRAYS, STATIC_ARRAYS
from .bodies import quaternion_to_matrix
from .errors import InputError


class StateIO:
    """Arrays on the host, ``get_state`` / ``set_state`` checkpoints, momentum and energy."""

    def host(self, name: str) -> np.ndarray:
        """One array on the host, e.g. ``host("position")`` (n, 3) [m].

        On the CPU backend this is the array itself. On the GPU the static arrays come from a
        cached host copy (do not modify it) and the state arrays are fresh copies; the rows of
        QDEM bodies in ``body_position``/``body_velocity`` are their centre of mass and mean
        velocity, as after a CPU ``advance``.
        """
        if not self.on_device:
            return getattr(self, name)
        if name in self._host_static:
            return self._host_static[name]
        return self.kernels.to_host(getattr(self, name))

    def to_host(self) -> dict[str, np.ndarray]:
        """Every static and state array by name, on the host (copies on the GPU)."""
        self.finalize()
        return {name: self.host(name) for name in (*STATIC_ARRAYS, *STATE_ARRAYS)}

    def set_host(self, name: str, values) -> None:
        """Overwrite a state array from host values, e.g. ``body_velocity`` of prescribed bodies.

        Args:
            name: attribute name (one of the state arrays).
            values: array of the attribute's shape.
        """
        self.finalize()
        if name in STATIC_ARRAYS:
            raise InputError(f"DemSystem.set_host: {name!r} is fixed after finalize")
        array = getattr(self, name)
        host = np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=array.dtype),
                                                    array.shape))
        if self.on_device:
            array.copy_to_device(host)
        else:
            array[...] = host

    def get_state(self) -> dict[str, np.ndarray]:
        """Everything the future of the run depends on, as host arrays (a checkpoint).

        The state arrays (``STATE_ARRAYS``), both tangential-history buffers
        (``hist<k>_count`` (n,), ``hist<k>_partner`` (n, cap), ``hist<k>_xi`` (n, cap, 3) [m];
        buffer 0 is the one the next contact evaluation reads), the clock (``time`` [s],
        ``steps``), the fracture events (``fracture_events`` (k, 2): time [s], number of
        quadruples) and the pending-refresh flag. The static arrays are rebuilt by the same
        construction, so they are not stored.
        """
        self.finalize()
        k = self.kernels
        out = {name: np.array(self.host(name), copy=True) for name in STATE_ARRAYS}
        for i, (count, partner, xi) in enumerate(self._hist):
            out[f"hist{i}_count"] = np.array(k.to_host(count), copy=True)
            out[f"hist{i}_partner"] = np.array(k.to_host(partner), copy=True)
            out[f"hist{i}_xi"] = np.array(k.to_host(xi), copy=True)
        out["clock"] = np.array([self.time, float(self.steps), float(self._stale)])
        out["fracture_events"] = np.array(self.fracture_events, dtype=np.float64).reshape(-1, 2)
        return out

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore a ``get_state`` of a system built the same way (same bodies, planes, model).

        Raises:
            InputError: an array is missing or has another shape than this system's.
        """
        self.finalize()
        for name in STATE_ARRAYS:
            if name not in state:
                raise InputError(f"DemSystem.set_state: {name!r} missing")
            if np.shape(state[name]) != tuple(self.host(name).shape):
                raise InputError(f"DemSystem.set_state: {name!r} has shape "
                                 f"{np.shape(state[name])}, expected {self.host(name).shape}")
            self.set_host(name, state[name])
        k = self.kernels
        hist = []
        for i in range(2):
            pair = [np.ascontiguousarray(state[f"hist{i}_{part}"], dtype=dtype)
                    for part, dtype in (("count", np.int64), ("partner", np.int64),
                                        ("xi", np.float64))]
            if pair[0].shape != (self.n_spheres,):
                raise InputError("DemSystem.set_state: contact history of another system")
            hist.append([k.to_device(a) for a in pair] if self.on_device else pair)
        self._hist = hist
        t, steps, stale = (float(x) for x in state["clock"])
        self.time, self.steps, self._stale = t, int(steps), bool(stale)
        self.fracture_events = [(float(a), int(b)) for a, b in state["fracture_events"]]
        self._alive_count = int(self.host("element_alive").sum())
        self._drop_spent_quadruple_limit()
        if self.on_device:
            self._grid = None  # the next advance sizes its cell grid from the restored spheres

    def body_angular_momentum_space(self) -> np.ndarray:
        """Angular momentum of every rigid body about its centre of mass, space frame, (nb, 3)."""
        out = np.zeros((self.n_bodies, 3))
        rigid, quaternion, omega = (self.host(n) for n in ("body_rigid", "body_quaternion",
                                                            "body_omega"))
        inertia = self.host("body_inertia")
        for b in range(self.n_bodies):
            if rigid[b] == 0:
                continue
            r = quaternion_to_matrix(quaternion[b])
            out[b] = r @ (inertia[b] * (r.T @ omega[b]))
        return out

    def kinetic_energy(self) -> float:
        """Total kinetic energy [J] (rigid: translation + rotation; QDEM: particles)."""
        rigid, motion, quaternion, omega, body_velocity, body_mass, inertia, mass, velocity = (
            self.host(n) for n in ("body_rigid", "body_motion", "body_quaternion", "body_omega",
                                   "body_velocity", "body_mass", "body_inertia", "mass",
                                   "velocity"))
        e = 0.0
        for b in range(self.n_bodies):
            if rigid[b] == 1 and motion[b] == FREE:
                r = quaternion_to_matrix(quaternion[b])
                w_body = r.T @ omega[b]
                e += 0.5 * body_mass[b] * float(body_velocity[b] @ body_velocity[b])
                e += 0.5 * float(np.sum(inertia[b] * w_body**2))
        q = self.host("qdem_particles")
        e += 0.5 * float(np.sum(mass[q] * np.sum(velocity[q] ** 2, axis=1)))
        return e

    def linear_momentum(self) -> np.ndarray:
        """Total linear momentum of free bodies and QDEM particles, (3,) [kg m/s]."""
        rigid, motion, body_mass, mass = (self.host(n) for n in ("body_rigid", "body_motion",
                                                                 "body_mass", "mass"))
        body_velocity = self.kernels.to_host(self.body_velocity)  # rigid rows only
        velocity = self.host("velocity")
        free = (rigid == 1) & (motion == FREE)
        p = (body_mass[free, None] * body_velocity[free]).sum(axis=0)
        q = self.host("qdem_particles")
        return p + (mass[q, None] * velocity[q]).sum(axis=0)

    def add_external_force(self, spheres, forces) -> None:
        """Accumulate forces on spheres for the next ``advance``.

        Args:
            spheres: sphere ids, shape (k,); forces: shape (k, 3) [N].
        """
        self.finalize()
        external = self.host("external_force")
        np.add.at(external, np.asarray(spheres, dtype=np.int64), np.asarray(forces,
            dtype=np.float64))
        if self.on_device:
            self.external_force.copy_to_device(external)
