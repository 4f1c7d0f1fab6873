"""``DemSystem``: the DEM stage orchestrator (rigid clumps, QDEM elastic bodies, walls, fracture).

Build a system with ``add_sphere`` / ``add_clump`` / ``add_qdem_body`` / ``add_plane``; the first
call to ``advance`` (or ``finalize``) validates everything once, allocates the structure-of-arrays
state and then only launches kernels of ``backends.cpu``. Time integration is velocity Verlet
(kick-drift-kick) for translation and the NO_SQUISH splitting for rotation (Miller et al. 2002,
doi:10.1063/1.1473654); ``advance(dt_outer)`` takes as many equal sub-steps of at most
``stable_dt()`` as needed (DEM is stiffer than the fluid it is coupled to).

Interfaces used by the coupling (all SI, positions always 3-D):
    position, velocity, radius, mass, body_id: per sphere (n, 3) / (n,); for clump spheres
        ``velocity = v_g + omega x r``.
    external_force: (n, 3) [N] the caller fills before ``advance``; applied to the owning rigid body
        (force and torque about its centre of mass) or QDEM particle, then cleared.
    body_position, body_velocity, body_quaternion, body_omega, body_mass, body_inertia: per body.
    element_stress (ne, 6), element_failure_index (ne,), element_damage (ne,), fragments().

Checkpoints: ``get_state()`` returns every array the future depends on (state arrays, tangential
contact history, clock, fracture events) and ``set_state`` loads it into a system built the same
way; the continuation is bitwise identical on the CPU backend.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from . import contact_math, failure_math, qdem_math, time_step
from .backends import cpu
from .errors import InputError
from .lattice import Lattice

_MOTIONS = {"free": cpu.FREE, "fixed": cpu.FIXED, "prescribed": cpu.PRESCRIBED}

#: backend names accepted by ``DemSystem``.
BACKENDS = ("cpu", "cuda")


def load_backend(name: str):
    """The kernel module of backend ``name``; ``numba.cuda`` is imported only for "cuda"."""
    if name == "cpu":
        return cpu
    if name == "cuda":
        from .backends import cuda

        return cuda
    raise InputError(f"backend: expected one of {BACKENDS}, got {name!r}")


# Arrays that never change after ``finalize``: on the GPU a host copy is kept for host-side logic.
_STATIC = (
    "body_motion", "body_rigid", "body_id", "radius", "mass", "body_mass", "body_inertia",
    "body_inertia_z", "body_offset", "fixed", "compliance", "shear_compliance", "inv_mass",
    "rigid_spheres", "qdem_particles", "body_sphere_ptr", "body_sphere", "plane_point",
    "plane_normal", "tetrahedra", "element_volume", "element_lambda", "element_mu",
    "element_damping_time", "element_tensile_strength", "element_compressive_strength",
    "element_criterion", "element_ultimate_index", "element_body", "element_dm_inv",
    "node_element_ptr",
    "node_element_slot", "bond_ptr", "bond_partner", "body_self_contact", "elastic_sphere_ptr",
    "elastic_sphere", "_kick_mass", "_contact_inv_mass",
)
# State the kernels change (device-only on the GPU; ``host(name)`` copies it back).
_STATE = (
    "position", "velocity", "omega", "body_position", "body_quaternion", "body_momentum",
    "body_velocity", "body_omega", "body_force", "body_torque", "external_force", "contact_force",
    "contact_torque", "total_force", "element_force", "element_stress", "element_failure_index",
    "element_damage", "element_alive", "bond_count", "active", "_cell_of", "_sorted", "_overflow", "_max_overlap",
    "_max_overlap_partner", "wall_force", "body_contact_force", "body_wall_force",
    "body_contact_peak", "body_contact_peak_run", "body_contact_peak_time",
)
#: GPU: sub-steps per pass for the rest of an advance in which a quadruple failed
#: (``DemSystem._advance_device``).
FRACTURE_PASS_SUBSTEPS = 4
# Restored when a GPU advance is repeated after a contact-list overflow.
#: Fields of the device status array (``kernels.sphere_status``) that the host reads.
STATUS_NON_FINITE = 7
STATUS_OVERFLOW = 8

_SNAPSHOT = (
    "position", "velocity", "omega", "body_position", "body_quaternion", "body_momentum",
    "body_velocity", "body_omega", "body_force", "body_torque", "contact_force", "contact_torque",
    "total_force", "element_force", "element_stress", "element_failure_index", "element_damage",
    "wall_force",
    "body_contact_force", "body_wall_force", "body_contact_peak", "body_contact_peak_run",
    "body_contact_peak_time",
)


@dataclass(frozen=True)
class ContactModel:
    """Contact parameters shared by all sphere pairs and walls.

    Attributes:
        law: "hertz" (Hertz-Mindlin with Tsuji damping) or "linear" (spring-dashpot).
        restitution: normal coefficient of restitution e, 0 < e <= 1 [-].
        friction: Coulomb coefficient mu >= 0 [-].
        normal_stiffness: k_n of the linear law [N/m] (ignored by hertz).
        tangential_stiffness_ratio: k_t/k_n of the linear law [-] (2/7 gives equal normal and
            tangential frequencies for a rolling sphere).
        reference_speed: largest expected impact speed, sets the Hertz stiffness in ``stable_dt``
            [m/s].
        history_capacity: initial contacts per sphere; grows automatically.
    """

    law: str = "hertz"
    restitution: float = 0.5
    friction: float = 0.5
    normal_stiffness: float = 0.0
    tangential_stiffness_ratio: float = 2.0 / 7.0
    reference_speed: float = 1.0
    history_capacity: int = 16


@dataclass(frozen=True)
class FailureCriterion:
    """Quadruple failure criterion (same formulas as the FEM stage, see ``failure_math``).

    A quadruple whose index reaches 1 is removed at once (brittle, ``fracture_energy`` 0) or
    softens linearly over the crack band of its own width (Bazant & Oh 1983, doi:
    10.1007/BF02486267; ``failure_math.softening_damage``) and is removed when its damage
    reaches 1, having dissipated G_f per unit crack area.

    Attributes:
        name: "rankine" or "mohr_coulomb".
        tensile_strength: f_t > 0 [Pa].
        compressive_strength: f_c > 0 [Pa] (Mohr-Coulomb only).
        fracture_energy: mode-I fracture energy G_f >= 0 [J/m^2] (0: brittle).
    """

    name: str
    tensile_strength: float
    compressive_strength: float = math.inf
    fracture_energy: float = 0.0


@dataclass(frozen=True)
class Fragment:
    """A connected component of intact quadruples (or a loose particle) of a QDEM body.

    Attributes:
        body: body index; name: body name; particles: particle (sphere) ids, shape (k,).
        mass [kg]; center: centre of mass (3,) [m]; velocity: mean velocity (3,) [m/s];
        quadruples: number of intact quadruples in the fragment.
    """

    body: int
    name: str
    particles: np.ndarray
    mass: float
    center: np.ndarray
    velocity: np.ndarray
    quadruples: int


@dataclass
class _Body:
    name: str
    kind: int
    centers: np.ndarray
    radii: np.ndarray
    sphere_mass: np.ndarray
    mass: float
    com: np.ndarray
    principal: np.ndarray
    axes: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    youngs_modulus: float
    poisson_ratio: float
    lattice: Lattice | None = None
    density: float = 0.0
    damping_time: float = 0.0
    fixed_mask: np.ndarray | None = None
    failure: FailureCriterion | None = None
    extra: dict = field(default_factory=dict)


def _band_width(corners: np.ndarray, volume: np.ndarray) -> np.ndarray:
    """Crack band width of each quadruple: its height over its largest face, ``3 V / A_max`` [m].

    The width of the element normal to the crack that runs along its largest face (for a lattice
    quadruple, about the spacing of the lattice planes); Bazant & Oh (1983) take the element
    width across the band. ``corners`` (m, 4, 3) [m], ``volume`` (m,) [m^3].
    """
    faces = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))
    area = np.stack([0.5 * np.linalg.norm(np.cross(corners[:, b] - corners[:, a],
                                                   corners[:, c] - corners[:, a]), axis=1)
                     for a, b, c in faces], axis=1)
    return 3.0 * volume / area.max(axis=1)


def _vec3(value, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{what} must be a finite 3-vector, got {value!r}")
    return arr


def _positive(value, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number > 0, got {value!r}") from None
    if not (number > 0.0 and math.isfinite(number)):
        raise InputError(f"{what} must be > 0, got {value!r}")
    return number


def _check_poisson(nu, what: str) -> float:
    try:
        number = float(nu)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {nu!r}") from None
    if not (-1.0 < number < 0.5):
        raise InputError(f"{what} must satisfy -1 < nu < 0.5, got {nu!r}")
    return number


def _matrix_to_quaternion(m: np.ndarray) -> np.ndarray:
    """Unit quaternion of a proper rotation matrix (Shepperd's method)."""
    t = np.trace(m)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2.0
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2.0
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2.0
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2.0
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> space) of a unit quaternion (q0, q1, q2, q3)."""
    q0, q1, q2, q3 = q
    return np.array(
        [
            [1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
            [2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)],
            [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)],
        ]
    )


def _quaternion_momentum(q: np.ndarray, body_l: np.ndarray) -> np.ndarray:
    """p = 2 S(q) (0, L_body) (Miller et al. 2002)."""
    q0, q1, q2, q3 = q
    p1 = np.array([-q1, q0, q3, -q2])
    p2 = np.array([-q2, -q3, q0, q1])
    p3 = np.array([-q3, q2, -q1, q0])
    return 2.0 * (body_l[0] * p1 + body_l[1] * p2 + body_l[2] * p3)


def _spheres_of(selected: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CSR (ptr (nb + 1,), sphere ids) of the spheres of the ``selected`` bodies (others empty);
    body b's spheres are ``counts[:b].sum() ..`` (the sphere order of ``finalize``)."""
    ptr = np.zeros(counts.size + 1, dtype=np.int64)
    ptr[1:] = np.cumsum(np.where(selected, counts, 0))
    first = np.concatenate([[0], np.cumsum(counts)])
    ids = [np.arange(first[k], first[k + 1]) for k in np.flatnonzero(selected)]
    return ptr, np.concatenate([*ids, np.zeros(0, np.int64)]).astype(np.int64)


class DemSystem:
    """Spheres, rigid clumps, QDEM elastic bodies and wall planes advanced in time together.

    Args:
        contact: contact model shared by all pairs.
        gravity: gravitational acceleration, shape (3,) [m/s^2].
        planar: constrain every body to the x-y plane (no z translation, rotation about z only).
        dt_safety: contact limit ``dt = dt_safety * sqrt(m_min / k_max)`` [-] (``time_step``).
        quadruple_dt_fraction: quadruple limit as a fraction of the critical step of the
            lattice's highest mode, Kelvin-Voigt damping included [-], in (0, 1).
        particle_damping: mass-proportional drag on QDEM particles [1/s] (for quasi-static runs).
        initial_overlap_tolerance: largest overlap between bodies at start, relative to the smaller
            radius [-]; more is an input error.
        dt: fixed sub-step [s] overriding the estimate (None: use the estimate).
        backend: "cpu" (numba threads) or "cuda" (numba-cuda). On "cuda" every array the kernels
            touch lives on the device from ``finalize`` on; the attributes are device arrays, read
            them with ``host(name)`` / ``to_host()`` and write them with ``set_host``.
    """

    def __init__(
        self,
        contact: ContactModel | None = None,
        gravity=(0.0, 0.0, -9.81),
        planar: bool = False,
        dt_safety: float = 0.2,
        quadruple_dt_fraction: float = 0.5,
        qdem_mass_scale: float = 1.0,
        particle_damping: float = 0.0,
        initial_overlap_tolerance: float = 0.01,
        dt: float | None = None,
        backend: str = "cpu",
    ) -> None:
        self.kernels = load_backend(backend)
        self.backend = backend
        self.on_device = backend != "cpu"
        self._host_static: dict[str, np.ndarray] = {}
        self.contact = contact if contact is not None else ContactModel()
        self.gravity = _vec3(gravity, "gravity")
        self.planar = bool(planar)
        self.dt_safety = _positive(dt_safety, "dt_safety")
        self.quadruple_dt_fraction = _positive(quadruple_dt_fraction, "quadruple_dt_fraction")
        if self.quadruple_dt_fraction >= 1.0:
            raise InputError("quadruple_dt_fraction must be < 1 (a fraction of the critical "
                             f"step), got {quadruple_dt_fraction!r}")
        if not (qdem_mass_scale >= 1.0 and math.isfinite(qdem_mass_scale)):
            raise InputError(f"qdem_mass_scale must be a finite number >= 1, got "
                             f"{qdem_mass_scale!r}")
        self.qdem_mass_scale = float(qdem_mass_scale)
        if not (particle_damping >= 0.0):
            raise InputError(f"particle_damping must be >= 0, got {particle_damping!r}")
        self.particle_damping = float(particle_damping)
        self.initial_overlap_tolerance = float(initial_overlap_tolerance)
        self._dt_fixed = None if dt is None else _positive(dt, "dt")
        self._bodies: list[_Body] = []
        self._planes: list[tuple[np.ndarray, np.ndarray, str]] = []
        self._final = False
        self.time = 0.0
        self.steps = 0
        self.fracture_events: list[tuple[float, int]] = []
        # Wall time per named phase [s] and work counters (contact pairs, quadruples evaluated).
        self.timers: dict[str, float] = defaultdict(float)
        self.counters: dict[str, int] = defaultdict(int)
        self._check_contact()

    # ------------------------------------------------------------------ building
    def _check_contact(self) -> None:
        c = self.contact
        if c.law not in contact_math.CONTACT_LAWS:
            raise InputError(f"contact.law must be 'linear' or 'hertz', got {c.law!r}")
        if not (0.0 < c.restitution <= 1.0):
            raise InputError(f"contact.restitution must be in (0, 1], got {c.restitution!r}")
        if not (c.friction >= 0.0):
            raise InputError(f"contact.friction must be >= 0, got {c.friction!r}")
        if c.law == "linear":
            _positive(c.normal_stiffness, "contact.normal_stiffness (linear law)")
        if not (c.tangential_stiffness_ratio >= 0.0):
            raise InputError(
                "contact.tangential_stiffness_ratio must be >= 0, got "
                f"{c.tangential_stiffness_ratio!r}"
            )
        _positive(c.reference_speed, "contact.reference_speed")

    def _require_open(self) -> None:
        if self._final:
            raise InputError("bodies and planes must be added before the first advance/finalize")

    def add_plane(self, point, normal, name: str | None = None) -> int:
        """Add a rigid wall plane.

        Args:
            point: a point of the plane, shape (3,) [m].
            normal: normal pointing to the side where the spheres are, shape (3,).
            name: label for messages.

        Returns:
            Plane index.
        """
        self._require_open()
        label = name or f"plane {len(self._planes)}"
        p = _vec3(point, f"{label}: point")
        n = _vec3(normal, f"{label}: normal")
        norm = np.linalg.norm(n)
        if norm == 0.0:
            raise InputError(f"{label}: normal must be non-zero, got {normal!r}")
        self._planes.append((p, n / norm, label))
        return len(self._planes) - 1

    def add_sphere(self, center, radius: float, **kwargs) -> int:
        """Add a single sphere as a rigid body; keyword arguments as in ``add_clump``."""
        return self.add_clump(np.asarray([center], dtype=np.float64), [radius], **kwargs)

    def add_clump(
        self,
        centers,
        radii,
        *,
        density: float | None = None,
        mass: float | None = None,
        inertia=None,
        center_of_mass=None,
        velocity=(0.0, 0.0, 0.0),
        omega=(0.0, 0.0, 0.0),
        youngs_modulus: float = 1.0e9,
        poisson_ratio: float = 0.3,
        motion: str = "free",
        name: str | None = None,
    ) -> int:
        """Add a rigid macro-particle body (clump) of spheres.

        Mass and inertia are computed from the spheres (overlapping parts are counted once per
        sphere) unless given: ``mass`` with ``density=None`` scales the sphere-based values;
        ``inertia`` (3, 3) [kg m^2] about ``center_of_mass`` in the space frame (e.g. from the
        body's true volume) replaces them.

        Args:
            centers: sphere centres, shape (k, 3) [m]; radii: shape (k,) [m].
            density: [kg/m^3]; mass: [kg] (one of the two).
            inertia: optional inertia tensor about the centre of mass, shape (3, 3) [kg m^2].
            center_of_mass: optional, shape (3,) [m] (default: from the spheres).
            velocity: of the centre of mass, shape (3,) [m/s]; omega: space frame, shape (3,)
                [rad/s].
            youngs_modulus, poisson_ratio: contact elasticity of the spheres [Pa], [-].
            motion: "free", "fixed" or "prescribed" (velocity/omega imposed; set ``body_velocity`` /
                ``body_omega`` between advances to change them).
            name: body name for messages.

        Returns:
            Body index.
        """
        self._require_open()
        label = name or f"body {len(self._bodies)}"
        c = np.asarray(centers, dtype=np.float64)
        r = np.asarray(radii, dtype=np.float64).reshape(-1)
        if c.ndim != 2 or c.shape[1] != 3 or len(c) == 0 or len(r) != len(c):
            raise InputError(
                f"{label}: centers must be (k, 3) with k radii, got {c.shape} and {r.shape}"
            )
        if not np.all(np.isfinite(c)):
            raise InputError(f"{label}: sphere centres must be finite")
        bad = np.flatnonzero(~(r > 0.0) | ~np.isfinite(r))
        if len(bad):
            raise InputError(
                f"{label}: sphere radius must be > 0, got {r[bad[0]]!r} (sphere {bad[0]})"
            )
        if motion not in _MOTIONS:
            raise InputError(f"{label}: motion must be free, fixed or prescribed, got {motion!r}")
        e_mod = _positive(youngs_modulus, f"{label}: youngs_modulus")
        nu = _check_poisson(poisson_ratio, f"{label}: poisson_ratio")
        volume = 4.0 / 3.0 * math.pi * r**3
        if (density is None) == (mass is None):
            raise InputError(f"{label}: give exactly one of density or mass")
        if density is not None:
            rho = _positive(density, f"{label}: density")
            sphere_mass = rho * volume
        else:
            total = _positive(mass, f"{label}: mass")
            sphere_mass = total * volume / volume.sum()
        m = float(sphere_mass.sum())
        com = (
            _vec3(center_of_mass, f"{label}: center_of_mass")
            if center_of_mass is not None
            else (sphere_mass[:, None] * c).sum(axis=0) / m
        )
        if inertia is None:
            d = c - com
            tensor = np.zeros((3, 3))
            for k in range(len(c)):
                tensor += sphere_mass[k] * (
                    0.4 * r[k] ** 2 * np.eye(3) + (d[k] @ d[k]) * np.eye(3) - np.outer(d[k], d[k])
                )
        else:
            tensor = np.asarray(inertia, dtype=np.float64)
            if tensor.shape != (3, 3) or not np.allclose(tensor, tensor.T, rtol=1e-10, atol=0.0):
                raise InputError(
                    f"{label}: inertia must be a symmetric (3, 3) tensor, got {inertia!r}"
                )
        principal, axes = np.linalg.eigh(0.5 * (tensor + tensor.T))
        if not np.all(principal > 0.0):
            raise InputError(f"{label}: inertia must be positive definite, got moments {principal}")
        if np.linalg.det(axes) < 0.0:
            axes[:, 2] = -axes[:, 2]
        self._bodies.append(
            _Body(
                label, _MOTIONS[motion], c, r, sphere_mass, m, com, principal, axes,
                _vec3(velocity, f"{label}: velocity"), _vec3(omega, f"{label}: omega"), e_mod, nu,
                extra={"inertia_tensor": tensor},
            )
        )
        return len(self._bodies) - 1

    def add_qdem_body(
        self,
        lattice: Lattice,
        *,
        density: float,
        youngs_modulus: float,
        poisson_ratio: float,
        damping_time: float = 0.0,
        velocity=(0.0, 0.0, 0.0),
        fixed=None,
        failure: FailureCriterion | None = None,
        name: str | None = None,
    ) -> int:
        """Add a QDEM elastic body (Nishiura, Sakaguchi & Aikawa 2017, doi:10.3390/ma10060615).

        Args:
            lattice: particles and quadruples (``lattice.box_lattice`` etc.); particle radius d/2.
            density: [kg/m^3]; lumped masses are rho V_e / 4 per quadruple vertex.
            youngs_modulus: E [Pa]; poisson_ratio: nu, -1 < nu < 0.5 [-].
            damping_time: Kelvin-Voigt retardation time tau [s] (stress += tau * C : strain rate).
            velocity: initial velocity of all particles, shape (3,) [m/s].
            fixed: particles held in place: bool mask (n,) or a callable positions (n, 3) -> mask.
            failure: failure criterion of the quadruples (None: unbreakable).
            name: body name for messages.

        Returns:
            Body index.
        """
        self._require_open()
        label = name or f"body {len(self._bodies)}"
        if not isinstance(lattice, Lattice):
            raise InputError(
                f"{label}: lattice must be a dem_stage.lattice.Lattice, got {type(lattice)}"
            )
        if len(lattice.positions) == 0 or len(lattice.tetrahedra) == 0:
            raise InputError(f"{label}: the lattice is empty (0 particles or 0 quadruples)")
        rho = _positive(density, f"{label}: density")
        e_mod = _positive(youngs_modulus, f"{label}: youngs_modulus")
        nu = _check_poisson(poisson_ratio, f"{label}: poisson_ratio")
        if not (damping_time >= 0.0):
            raise InputError(f"{label}: damping_time must be >= 0, got {damping_time!r}")
        if failure is not None:
            if failure.name not in failure_math.CRITERION_CODES:
                raise InputError(
                    f"{label}: failure criterion must be rankine or mohr_coulomb, got "
                    f"{failure.name!r}"
                )
            _positive(failure.tensile_strength, f"{label}: failure tensile_strength")
            if failure.name == "mohr_coulomb":
                _positive(failure.compressive_strength, f"{label}: failure compressive_strength")
            g_f = failure.fracture_energy
            if not (math.isfinite(g_f) and g_f >= 0.0):
                raise InputError(f"{label}: failure fracture_energy must be >= 0 J/m^2, got "
                                 f"{g_f!r}")
        pos = np.asarray(lattice.positions, dtype=np.float64)
        tets = np.asarray(lattice.tetrahedra, dtype=np.int64)
        x = pos[tets]
        edges = x[:, 1:] - x[:, :1]
        vol = np.einsum("ij,ij->i", edges[:, 0], np.cross(edges[:, 1], edges[:, 2])) / 6.0
        if np.any(vol <= 0.0):
            raise InputError(
                f"{label}: lattice has {int(np.sum(vol <= 0))} inverted or flat quadruples"
            )
        sphere_mass = np.zeros(len(pos))
        np.add.at(sphere_mass, tets.ravel(), np.repeat(rho * vol / 4.0, 4))
        if np.any(sphere_mass <= 0.0):
            raise InputError(f"{label}: lattice has particles in no quadruple (mass 0)")
        if fixed is None:
            mask = np.zeros(len(pos), dtype=bool)
        elif callable(fixed):
            mask = np.asarray(fixed(pos), dtype=bool)
        else:
            mask = np.asarray(fixed, dtype=bool)
        if mask.shape != (len(pos),):
            raise InputError(f"{label}: fixed mask must have shape ({len(pos)},), got {mask.shape}")
        m = float(sphere_mass.sum())
        self._bodies.append(
            _Body(
                label, cpu.ELASTIC, pos, np.full(len(pos), 0.5 * lattice.spacing), sphere_mass, m,
                (sphere_mass[:, None] * pos).sum(axis=0) / m, np.ones(3), np.eye(3),
                _vec3(velocity, f"{label}: velocity"), np.zeros(3), e_mod, nu, lattice, rho,
                float(damping_time), mask, failure,
                extra={"volume": vol},
            )
        )
        return len(self._bodies) - 1

    # ------------------------------------------------------------------ allocation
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
        self.body_rigid = (self.body_motion != cpu.ELASTIC).astype(np.uint8)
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
            if b.kind == cpu.ELASTIC:
                self.position[sl] = b.centers
                self.velocity[sl] = b.velocity
                if self.planar:
                    self.velocity[sl, 2] = 0.0
                self.fixed[sl] = b.fixed_mask.astype(np.uint8)
                inv_body_mass[sl] = np.where(b.fixed_mask, 0.0, 1.0 / b.sphere_mass)
                self.active[sl] = b.lattice.surface.astype(np.uint8)
                self.body_quaternion[k] = [1.0, 0.0, 0.0, 0.0]
                continue
            q = _matrix_to_quaternion(b.axes)
            self.body_quaternion[k] = q
            self.body_offset[sl] = (b.centers - b.com) @ b.axes
            body_l = b.principal * (b.axes.T @ self.body_omega[k])
            self.body_momentum[k] = _quaternion_momentum(q, body_l)
            self.body_inertia_z[k] = float(b.extra["inertia_tensor"][2, 2])
            inv_body_mass[sl] = 1.0 / b.mass if b.kind == cpu.FREE else 0.0
        self.inv_mass = inv_body_mass
        self.rigid_spheres = np.flatnonzero(self.body_rigid[self.body_id] == 1).astype(np.int64)
        self.qdem_particles = np.flatnonzero(self.body_rigid[self.body_id] == 0).astype(np.int64)
        self.body_sphere_ptr, self.body_sphere = _spheres_of(self.body_rigid == 1, counts)
        self.elastic_sphere_ptr, self.elastic_sphere = _spheres_of(self.body_rigid == 0, counts)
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
        for name in _STATIC:
            self._host_static[name] = getattr(self, name)
            setattr(self, name, k.to_device(getattr(self, name)))
        for name in _STATE:
            setattr(self, name, k.to_device(getattr(self, name)))
        self._hist = [[k.to_device(a) for a in pair] for pair in self._hist]
        self._gravity = k.to_device(self.gravity)
        self._qdem_gravity = k.to_device(self._qdem_gravity)
        self._overflow_seen = k.zeros(1)
        self._first_failure = k.to_device(np.full(1, -1, dtype=np.int64))
        self._no_failure = np.full(1, -1, dtype=np.int64)
        self._status = k.zeros(9)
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

    def _build_elements(self, bodies: list[_Body], first: np.ndarray) -> None:
        tets, vols, lam, mu, tau, f_t, f_c, crit, owner = [], [], [], [], [], [], [], [], []
        g_f, width = [], []
        for k, b in enumerate(bodies):
            if b.kind != cpu.ELASTIC:
                continue
            t = np.asarray(b.lattice.tetrahedra, dtype=np.int64) + first[k]
            ne = len(t)
            tets.append(t)
            vols.append(b.extra["volume"])
            la, m = qdem_math.lame_parameters(b.youngs_modulus, b.poisson_ratio)
            lam.append(np.full(ne, la))
            mu.append(np.full(ne, m))
            tau.append(np.full(ne, b.damping_time))
            width.append(_band_width(b.centers[b.lattice.tetrahedra], b.extra["volume"]))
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

    # ------------------------------------------------------------------ time step
    def _estimate_dt(self) -> float:
        """The smaller of the contact and quadruple limits of ``time_step`` (``dt_limits``)."""
        limits: dict[str, float] = {}
        if self._needs_contacts:
            limits["contacts"] = time_step.contact_step(
                self._law, self.contact, self.compliance, self.radius, self._contact_inv_mass,
                self.dt_safety)
        if len(self.tetrahedra):
            free = np.zeros(self.n_spheres, dtype=bool)
            free[self.qdem_particles] = self.fixed[self.qdem_particles] == 0
            omega = time_step.lattice_max_frequency(self._lattice_stiffness_times(),
                                                    self._kick_mass, free)
            tau = float(np.max(self.element_damping_time))
            limits["quadruples"] = (self.quadruple_dt_fraction
                                    * time_step.critical_step(omega, tau))
        self.dt_limits = {k: v for k, v in limits.items() if math.isfinite(v)}
        return min(self.dt_limits.values(), default=1.0)

    def _lattice_stiffness_times(self):
        """``u -> K u`` of the intact quadruples at the current positions (host, CPU kernels).

        The element kernel itself, at a displacement of 1e-6 of the smallest particle radius and
        without Kelvin-Voigt damping, so the time step sees the stiffness the sub-steps integrate.
        """
        n = self.n_spheres
        zeros = np.zeros((n, 3))
        no_damping = np.zeros_like(self.element_damping_time)
        forces = np.zeros_like(self.element_force)
        stress = np.zeros_like(self.element_stress)
        index = np.zeros_like(self.element_failure_index)
        undamaged = np.zeros_like(self.element_failure_index)
        total = np.zeros((n, 3))
        scale = 1e-6 * float(np.min(self.radius[self.qdem_particles]))

        def restoring(x: np.ndarray) -> np.ndarray:
            cpu.compute_element_forces(
                x, zeros, self.tetrahedra, self.element_alive, self.element_dm_inv,
                self.element_volume, self.element_lambda, self.element_mu, no_damping,
                self.element_tensile_strength, self.element_compressive_strength,
                self.element_criterion, self.element_ultimate_index, undamaged, forces, stress,
                index)
            undamaged[:] = 0.0  # the stiffness of the undamaged lattice (the upper bound)
            cpu.gather_particle_forces(self.qdem_particles, self.node_element_ptr,
                                       self.node_element_slot, self.element_alive, forces, zeros,
                                       zeros, total)
            return total.copy()

        at_rest = restoring(self.position)

        def stiffness_times(u: np.ndarray) -> np.ndarray:
            step = scale / max(float(np.max(np.abs(u))), 1e-300)
            return (at_rest - restoring(self.position + step * u)) / step

        return stiffness_times

    def stable_dt(self) -> float:
        """DEM sub-step [s]: ``dt_safety * sqrt(m_min / k_max)`` over contacts and quadruples."""
        self.finalize()
        return self._dt_fixed if self._dt_fixed is not None else self._dt_estimate

    # ------------------------------------------------------------------ kernels
    def _grid_from_status(self) -> None:
        """Cell grid of the next GPU advance from the device status (bounding box, radius).

        The grid is padded by one cell on each side and kept over the sub-steps of an advance; a
        sphere that leaves it is clamped to the edge cell, which keeps every neighbour within one
        cell (cells are >= the largest contact reach), and contacts are evaluated in partner-id
        order, so the result does not depend on the grid.
        """
        st = self._status_host
        lo, hi, rmax = st[0:3], st[3:6], float(st[6])
        if not (rmax > 0.0 and np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            self._grid = (1, 1, 1, np.zeros(3), 1.0)
            return
        cell = 2.0 * rmax
        n_active = max(int(self._host_static["fixed"].shape[0]), 1)
        limit = 4 * n_active + 64
        while np.prod(np.floor((hi - lo) / cell) + 3) > limit:
            cell *= 1.5
        dims = (np.floor((hi - lo) / cell) + 3).astype(np.int64)
        self._grid = (int(dims[0]), int(dims[1]), int(dims[2]), lo - cell, cell)

    def _read_status(self) -> np.ndarray:
        """One small device-to-host copy: bounding box, largest radius, non-finite, overflow."""
        k = self.kernels
        k.sphere_status(self.position, self.velocity, self.active, self.radius,
                        self._overflow_seen, self._status)
        self._status_host = k.to_host(self._status)
        return self._status_host

    def _build_cells_device(self) -> tuple[int, int, int, np.ndarray]:
        k = self.kernels
        if self._grid is None:
            self._read_status()
            self._grid_from_status()
        nx, ny, nz, lo, cell = self._grid
        if getattr(self, "_grid_lo", None) is None or not np.array_equal(self._grid_lo_host, lo):
            self._grid_lo = k.to_device(lo)
            self._grid_lo_host = lo
        k.compute_cell_index(self.position, self.active, self._grid_lo, 1.0 / cell, nx, ny, nz,
                             self._cell_of)
        n_cells = nx * ny * nz + 1
        if getattr(self, "_cell_start", None) is None or self._cell_start.shape[0] != n_cells:
            self._cell_start = k.zeros(n_cells, np.int64)
            self._cell_fill = k.zeros(n_cells, np.int64)
        k.sort_by_cell(self._cell_of, self._cell_start, self._cell_fill, self._sorted)
        return nx, ny, nz, lo

    def _build_cells(self) -> tuple[int, int, int, np.ndarray]:
        if self.on_device:
            return self._build_cells_device()
        # the steps of ``cpu.bin_spheres``, launched one by one
        nx, ny, nz, inv_cell, status = cpu.fit_cell_grid(
            self.position, self.active, self.radius, self._needs_pairs, self._grid_origin)
        if status == 2:
            raise FloatingPointError(f"DEM: non-finite sphere position at t = {self.time:.6g} s")
        if status == 1:
            self._cell_of[:] = -1
            self._cell_start[:] = 0
        else:
            cpu.compute_cell_index(self.position, self.active, self._grid_origin, inv_cell,
                                   nx, ny, nz, self._cell_of)
            cpu.sort_by_cell(self._cell_of, self._cell_start, self._cell_fill, self._sorted)
        return nx, ny, nz, self._grid_origin

    def _compute_forces(self, dt_spring: float, deferred: bool = False) -> None:
        """Contacts (with history update) and quadruple forces at the current state.

        Args:
            dt_spring: time step of the tangential spring increment [s].
            deferred: GPU only: do not read the overflow flags back now; ``note_overflow`` keeps
                a device flag that ``advance`` checks once at its end (and then repeats itself).
        """
        if self._needs_contacts:
            start = time.perf_counter()
            self._compute_contacts(dt_spring, deferred)
            self.timers["contacts"] += time.perf_counter() - start
            if not self.on_device:  # a per-step device reduction is not worth a counter
                self.counters["contacts"] += int(self._hist[0][0].sum())
        if self.tetrahedra.shape[0]:
            start = time.perf_counter()
            self.kernels.compute_element_forces(
                self.position, self.velocity, self.tetrahedra, self.element_alive,
                self.element_dm_inv, self.element_volume, self.element_lambda, self.element_mu,
                self.element_damping_time,
                self.element_tensile_strength, self.element_compressive_strength,
                self.element_criterion, self.element_ultimate_index, self.element_damage,
                self.element_force, self.element_stress, self.element_failure_index,
            )
            self.timers["quadruples"] += time.perf_counter() - start
            self.counters["quadruples"] += self._alive_count

    def _compute_contacts(self, dt_spring: float, deferred: bool = False) -> None:
        nx, ny, nz, _ = self._build_cells()
        while True:
            old, new = self._hist[0], self._hist[1]
            self.kernels.compute_contact_forces(
                self.position, self.velocity, self.omega, self.radius, self._contact_inv_mass,
                self.compliance, self.shear_compliance, self.body_id, self.body_self_contact,
                self.active, self.bond_ptr, self.bond_partner, self.bond_count, self._cell_of,
                self._cell_start, self._sorted, nx, ny, nz, self.plane_point, self.plane_normal,
                self._law,
                float(self.contact.normal_stiffness), float(self._damping),
                float(self.contact.tangential_stiffness_ratio), float(self.contact.friction),
                float(dt_spring), old[0], old[1], old[2], new[0], new[1], new[2],
                self.contact_force, self.contact_torque, self._overflow, self._max_overlap,
                self._max_overlap_partner, self.wall_force,
            )
            if deferred:
                self.kernels.note_overflow(self._overflow, self._overflow_seen)
                break
            if not np.any(self.host("_overflow")):
                break
            self._grow_history()
        self._hist = [new, old]

    def _assemble_loads(self) -> None:
        """Per-body force/torque and per-particle totals, including the current external force."""
        self.kernels.reduce_body_loads(
            self.body_sphere_ptr, self.body_sphere, self.position, self.contact_force,
            self.contact_torque, self.external_force, self.body_position, self.body_force,
            self.body_torque,
        )
        if self.qdem_particles.size:
            self.kernels.gather_particle_forces(
                self.qdem_particles, self.node_element_ptr, self.node_element_slot,
                self.element_alive, self.element_force, self.contact_force, self.external_force,
                self.total_force,
            )

    def _reduce_contacts(self) -> None:
        """Per-body contact force from other bodies / from the walls and their running peaks."""
        self.kernels.reduce_body_contact_forces(
            self.body_sphere_ptr, self.body_sphere, self.contact_force, self.wall_force,
            float(self.time), self.body_contact_force, self.body_wall_force,
            self.body_contact_peak, self.body_contact_peak_run, self.body_contact_peak_time,
        )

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

    def _kick(self, dt_half: float) -> None:
        self.kernels.kick_bodies(
            self.body_motion, self.body_force, self.body_torque, self.body_mass, self.body_inertia,
            self.body_inertia_z, self._gravity, dt_half, self.planar, self.body_quaternion,
            self.body_momentum, self.body_velocity, self.body_omega,
        )
        if self.qdem_particles.size:
            self.kernels.kick_particles(
                self.qdem_particles, self.fixed, self.total_force, self._kick_mass,
                self._qdem_gravity,
                self.particle_damping, dt_half, self.planar, self.velocity,
            )

    def _sync_spheres(self) -> None:
        self.kernels.update_body_spheres(
            self.rigid_spheres, self.body_id, self.body_offset, self.body_position,
            self.body_quaternion, self.body_velocity, self.body_omega,
            self.position, self.velocity, self.omega,
        )

    def _substep(self, dt: float, deferred: bool = False) -> None:
        """One sub-step from Python, kernel by kernel (the GPU path; the CPU runs
        ``cpu.advance_substeps``, the same sequence compiled)."""
        if self._stale:
            self._refresh_after_fracture()
        self._substep_drift(dt)
        self._substep_forces(dt, deferred)

    def _refresh_after_fracture(self) -> None:
        # Quadruples were removed after the last evaluation: their forces must not act again.
        self._compute_forces(0.0)
        self._assemble_loads()
        self._stale = False

    def _substep_drift(self, dt: float) -> None:
        """First half of a sub-step: half kick and drift at the current loads."""
        self._kick(0.5 * dt)
        self.kernels.drift_bodies(
            self.body_motion, self.body_inertia, dt, self.planar, self.body_position,
            self.body_quaternion, self.body_momentum, self.body_velocity, self.body_omega,
        )
        if self.qdem_particles.size:
            self.kernels.drift_particles(self.qdem_particles, self.fixed, self.velocity, dt,
                                         self.position)
        self._sync_spheres()

    def _substep_forces(self, dt: float, deferred: bool = False) -> None:
        """Second half of a sub-step: forces at the drifted state, half kick, fracture check."""
        self._compute_forces(dt, deferred)
        self._assemble_loads()
        self.time += dt
        self._reduce_contacts()
        self._kick(0.5 * dt)
        self._sync_spheres()
        self.steps += 1
        if self._has_failure and not deferred:
            alive = self.host("element_alive")
            failed = np.flatnonzero((alive == 1) & (self.host("element_damage") >= 1.0))
            if failed.size:
                self._remove_elements(failed)

    def advance(self, dt_outer: float) -> int:
        """Advance by ``dt_outer`` in equal sub-steps of at most ``stable_dt()``.

        The external force is held constant over the interval and cleared at the end. On the CPU
        all sub-steps run in one compiled loop (``cpu.advance_substeps``), which hands back to
        Python only when quadruples fail or a contact list overflows.

        Args:
            dt_outer: interval [s], > 0.

        Returns:
            Number of sub-steps taken.
        """
        self.finalize()
        dt_outer = _positive(dt_outer, "advance: dt_outer")
        n_sub = max(1, math.ceil(dt_outer / self.stable_dt() * (1.0 - 1e-12)))
        dt = dt_outer / n_sub
        self.counters["advances"] += 1
        self.counters["sub_steps"] += n_sub
        if self.on_device:
            self._advance_device(dt, n_sub)
            return n_sub
        if not np.all(np.isfinite(self.external_force)):
            raise InputError("external_force contains non-finite values")
        self._assemble_loads()
        remaining = n_sub
        while remaining > 0:
            if self._stale:
                self._refresh_after_fracture()
            start = time.perf_counter()
            done, stop, swaps, contacts, self.time = cpu.advance_substeps(
                remaining, dt, self.time, self._needs_contacts, self._needs_pairs,
                self._has_failure, *self._substep_arrays(),
            )
            self.timers["substeps"] += time.perf_counter() - start
            self.steps += done
            remaining -= done
            self.counters["contacts"] += int(contacts)
            self.counters["quadruples"] += done * self._alive_count if self.tetrahedra.size else 0
            if swaps % 2:
                self._hist.reverse()
            if stop == cpu.SUBSTEPS_FRACTURE:
                alive = self.element_alive
                self._remove_elements(
                    np.flatnonzero((alive == 1) & (self.element_damage >= 1.0)))
            elif stop == cpu.SUBSTEPS_OVERFLOW:
                # the sub-step stopped after its drift: grow the lists and finish it from Python
                self._grow_history()
                self._substep_forces(dt)
                remaining -= 1
            elif stop == cpu.SUBSTEPS_NON_FINITE:
                raise FloatingPointError(
                    f"DEM: non-finite sphere position at t = {self.time:.6g} s")
        self.external_force[:] = 0.0
        self._assemble_loads()
        self._update_elastic_summaries()
        self._check_finite(dt)
        return n_sub

    def _substep_arrays(self) -> tuple:
        """The arrays of ``cpu.advance_substeps`` after its flags, in its order (read each call:
        a restart or a grown history replaces arrays)."""
        (count_a, partner_a, xi_a), (count_b, partner_b, xi_b) = self._hist
        return (
            self.position, self.velocity, self.omega, self.radius, self._kick_mass,
            self._contact_inv_mass,
            self.compliance, self.shear_compliance, self.body_id, self.body_self_contact,
            self.active, self.fixed, self.body_offset, self.rigid_spheres, self.external_force,
            self.contact_force, self.contact_torque, self.wall_force, self.total_force,
            self._law, float(self.contact.normal_stiffness), float(self._damping),
            float(self.contact.tangential_stiffness_ratio), float(self.contact.friction),
            self.plane_point, self.plane_normal, self.bond_ptr, self.bond_partner,
            self.bond_count,
            self._grid_origin, self._cell_of, self._cell_start, self._cell_fill, self._sorted,
            count_a, partner_a, xi_a, count_b, partner_b, xi_b, self._overflow,
            self._max_overlap, self._max_overlap_partner,
            self.qdem_particles, self.particle_damping, self.tetrahedra, self.element_alive,
            self.element_dm_inv, self.element_volume, self.element_lambda, self.element_mu,
            self.element_damping_time, self.element_tensile_strength,
            self.element_compressive_strength, self.element_criterion,
            self.element_ultimate_index, self.element_damage, self.element_force,
            self.element_stress, self.element_failure_index, self.node_element_ptr,
            self.node_element_slot,
            self.body_sphere_ptr, self.body_sphere, self.body_motion, self.body_mass,
            self.body_inertia, self.body_inertia_z, self._gravity, self._qdem_gravity,
            self.planar,
            self.body_position, self.body_quaternion, self.body_momentum, self.body_velocity,
            self.body_omega, self.body_force, self.body_torque, self.body_contact_force,
            self.body_wall_force, self.body_contact_peak, self.body_contact_peak_run,
            self.body_contact_peak_time,
        )

    def _check_finite(self, dt: float) -> None:
        position, velocity = self.host("position"), self.host("velocity")
        if not (np.isfinite(position).all() and np.isfinite(velocity).all()):
            bad = int(np.flatnonzero(~np.isfinite(position + velocity).all(axis=1))[0])
            body_id = self.host("body_id")
            raise FloatingPointError(
                f"DEM: non-finite state of body '{self.body_names[body_id[bad]]}' "
                f"(sphere {bad}) at t = {self.time:.6g} s; time step {dt:.3g} s vs stable estimate "
                f"{self._dt_estimate:.3g} s"
            )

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
            saved = {name: k.copy(getattr(self, name)) for name in _SNAPSHOT}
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
                if status[STATUS_OVERFLOW] == 0.0 and (first < 0 or run == first + 1):
                    break
                for name, array in saved.items():
                    getattr(self, name).copy_to_device(array)
                self._hist = [[k.copy(a) for a in pair] for pair in saved_hist]
                self.time, self.steps = t0, steps0
                if status[STATUS_OVERFLOW] != 0.0:
                    self._grow_history()
                    saved_hist = [[k.copy(a) for a in pair] for pair in self._hist]
                else:
                    run = first + 1  # replay up to the sub-step that found the failure
            remaining -= run
            if first >= 0:
                alive = self.host("element_alive")
                self._remove_elements(np.flatnonzero(
                    (alive == 1) & (self.host("element_damage") >= 1.0)))
                pass_length = FRACTURE_PASS_SUBSTEPS
        self._grid_from_status()
        k.fill_zero(self.external_force)
        self._assemble_loads()
        self._update_elastic_summaries()
        if status[STATUS_NON_FINITE] != 0.0:
            self._check_finite(dt)

    def compute_forces(self) -> None:
        """Re-evaluate contacts, quadruple stresses and loads at the current state (no time step).

        Use after editing ``position``/``velocity`` of QDEM particles directly. The tangential
        springs are carried over unchanged (zero increment).
        """
        self.finalize()
        self._compute_forces(0.0)
        self._assemble_loads()
        if self.on_device:
            self._read_status()
            self._grid_from_status()

    _stale = False

    # ------------------------------------------------------------------ fracture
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
        self.fracture_events.append((self.time, int(failed.size)))
        self._stale = True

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
            values = self.host(name)
            if self.on_device:
                values = values.copy()
            values[elements] *= fraction
            if self.on_device:
                self._host_static[name] = values
                getattr(self, name).copy_to_device(values)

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

    # ------------------------------------------------------------------ checks and summaries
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

    def _update_elastic_summaries(self) -> None:
        """Rows of QDEM bodies in ``body_position``/``body_velocity``: centre of mass and mean
        velocity (on the device too, so the coupling reads them there)."""
        self.kernels.reduce_elastic_bodies(
            self.elastic_sphere_ptr, self.elastic_sphere, self.mass, self.body_mass,
            self.position, self.velocity, self.body_position, self.body_velocity)

    # ------------------------------------------------------------------ host access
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
        return {name: self.host(name) for name in (*_STATIC, *_STATE)}

    def set_host(self, name: str, values) -> None:
        """Overwrite a state array from host values, e.g. ``body_velocity`` of prescribed bodies.

        Args:
            name: attribute name (one of the state arrays).
            values: array of the attribute's shape.
        """
        self.finalize()
        if name in _STATIC:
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

        The state arrays (``_STATE``), both tangential-history buffers (``hist<k>_count`` (n,),
        ``hist<k>_partner`` (n, cap), ``hist<k>_xi`` (n, cap, 3) [m]; buffer 0 is the one the next
        contact evaluation reads), the clock (``time`` [s], ``steps``), the fracture events
        (``fracture_events`` (k, 2): time [s], number of quadruples) and the pending-refresh
        flag. The static arrays are rebuilt by the same construction, so they are not stored.
        """
        self.finalize()
        k = self.kernels
        out = {name: np.array(self.host(name), copy=True) for name in _STATE}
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
        for name in _STATE:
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
            if rigid[b] == 1 and motion[b] == cpu.FREE:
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
        free = (rigid == 1) & (motion == cpu.FREE)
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
