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

Modules: ``bodies`` (input types, checks), ``building`` (``add_*``), ``allocation`` (``finalize``,
the array lists), ``cells`` (cell lists), ``integration`` (``stable_dt``, forces, ``advance``),
``device_replay`` (the GPU advance), ``fracture`` (quadruple removal, fragments), ``impacts``
(contact peaks, struck contacts), ``state`` (host access, checkpoints, momentum and energy);
``DemSystem`` is their facade and the one name callers import.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from .allocation import SNAPSHOT_ARRAYS, STATE_ARRAYS, STATIC_ARRAYS  # noqa: F401 (re-exported)
from .allocation import Allocation
from .backends import cpu
from .bodies import (  # noqa: F401 (re-exported: the public types and helpers of the stage)
    BodySpec,
    ContactModel,
    FailureCriterion,
    Fragment,
    band_width,
    positive,
    quaternion_to_matrix,
    vec3,
)
from .building import BodyBuilding
from .cells import CellLists
from .device_replay import DeviceReplay
from .errors import InputError
from .fracture import Fracture
from .impacts import Impacts
from .integration import Integration
from .state import StateIO

#: backend names accepted by ``DemSystem``.
BACKENDS = ("cpu", "cuda")
#: GPU: sub-steps per pass for the rest of an advance in which a quadruple failed
#: (``DeviceReplay._advance_device``).
FRACTURE_PASS_SUBSTEPS = 4
#: CPU: systems of fewer spheres take their sub-steps on one thread. A sub-step is about 15
#: parallel regions, each paying the OpenMP fork and join (10-35 us on the 2-core VM) whatever its
#: size. ``bench/dem_threads.py`` (loose spheres, 2-core VM with two other busy processes), one
#: thread against two: 245 spheres 187 us / 978 us a sub-step, 2,000: 1.7 / 2.9 ms, 18,000: 14.8 /
#: 21.1 ms, 50,000: 35 / 46 ms. Above 20,000 the parallel kernels stay on, where a machine of its
#: own gains from them. The results do not depend on the thread count: only the speed changes.
PARALLEL_MIN_SPHERES = 20_000


def load_backend(name: str):
    """The kernel module of backend ``name``; ``numba.cuda`` is imported only for "cuda"."""
    if name == "cpu":
        return cpu
    if name == "cuda":
        from .backends import cuda

        return cuda
    raise InputError(f"backend: expected one of {BACKENDS}, got {name!r}")


class DemSystem(BodyBuilding, Allocation, CellLists, Integration, DeviceReplay, Fracture, Impacts,
                StateIO):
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
        self.gravity = vec3(gravity, "gravity")
        self.planar = bool(planar)
        self.dt_safety = positive(dt_safety, "dt_safety")
        self.quadruple_dt_fraction = positive(quadruple_dt_fraction, "quadruple_dt_fraction")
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
        self._dt_fixed = None if dt is None else positive(dt, "dt")
        #: below this many spheres the CPU sub-steps run on one thread (``Integration.advance``)
        self.parallel_min_spheres = PARALLEL_MIN_SPHERES
        self._bodies: list[BodySpec] = []
        self._planes: list[tuple[np.ndarray, np.ndarray, str]] = []
        self._final = False
        self.time = 0.0
        self.steps = 0
        self.fracture_events: list[tuple[float, int]] = []
        # Wall time per named phase [s] and work counters (contact pairs, quadruples evaluated).
        self.timers: dict[str, float] = defaultdict(float)
        self.counters: dict[str, int] = defaultdict(int)
        self._check_contact()

    _stale = False

    def _fracture_pass_substeps(self) -> int:
        """``FRACTURE_PASS_SUBSTEPS`` of this module, read at each call (a test may change it)."""
        return FRACTURE_PASS_SUBSTEPS
