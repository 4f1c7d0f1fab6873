"""Linear elasticity of a structure under self-weight, pressure loads and supports (dolfinx 0.11).

Weak form, for u in [P_k]^3 (k = 1 or 2) and all v::

    int sigma(u) : eps(v) dx + int_support (k_n (u.n)(v.n) + k_t u_t . v_t) ds
        = int rho g . v dx - sum_terms int p (n . v) ds

with sigma = 2 mu eps + lambda tr(eps) I. Supports are a fixed group (u = 0) or Winkler springs
on a group. Small systems are solved with LU (MUMPS), large ones with CG preconditioned by PETSc
GAMG given the six rigid-body modes as near-nullspace.

Usage::

    from fem_stage import geometry, mesh, loads, solver
    sm = mesh.from_builder(geometry.build_caisson, mesh_size_m=1.0, cut_levels_z=(24.0,))
    sol = solver.solve(sm, loads=[loads.Mlit(inundation_depth_m=8.0)])
    report = results.evaluate(sol)

References:
    Logg, A., Mardal, K.-A., Wells, G. N. (eds.) (2012). Automated Solution of Differential
    Equations by the Finite Element Method. Springer, doi:10.1007/978-3-642-23099-8.
    Baratta, I. A. et al. (2023). DOLFINx: the next generation FEniCS problem solving environment.
    Zenodo, doi:10.5281/zenodo.10447666.
    Adams, M. F., Bayraktar, H. H., Keaveny, T. M., Papadopoulos, P. (2004). Ultrascalable implicit
    finite element analyses in solid mechanics with over a half a billion degrees of freedom.
    Proc. ACM/IEEE SC2004, doi:10.1109/SC.2004.62 (smoothed-aggregation AMG with rigid-body modes).
    Winkler, E. (1867). Die Lehre von der Elasticitaet und Festigkeit. Prag: Dominicus.
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401  (orders MPI ahead of the dolfinx bindings)

# h5py before petsc4py: PETSc's wheel loads its own HDF5 (1.14) and h5py, built against HDF5 2.0,
# then fails on its first dataset ("Not a datatype") in any process that writes particles.h5 after
# an FEM solve; loaded first, h5py keeps its own library.
import h5py  # noqa: F401, I001

import dataclasses
import itertools
import time
from collections.abc import Sequence

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from fem_stage.errors import InputError
from fem_stage.geometry import FACET_TAGS
from fem_stage.loads import GRAVITY_M_S2, Geometry, PressureTerm, UniformTraction
from fem_stage.materials import C30, Material
from fem_stage.mesh import StructureMesh
from fem_stage.point_pressure import PointPressureLoad

_PREFIX = itertools.count()


@dataclasses.dataclass(frozen=True)
class Support:
    """How the structure is held.

    Attributes:
        kind: ``fixed`` (u = 0 on the group) or ``winkler`` (springs on the group).
        group: facet group of the support (``base``, or ``mound_bottom`` for a breakwater).
        normal_stiffness_pa_m: Winkler modulus k_n [Pa/m] (pressure per settlement).
        tangential_stiffness_pa_m: shear spring k_t [Pa/m]; None = k_n / 2.
    """

    kind: str = "fixed"
    group: str = "base"
    normal_stiffness_pa_m: float = 1.0e8
    tangential_stiffness_pa_m: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("fixed", "winkler", "none"):
            raise InputError(f"support.kind: expected fixed, winkler or none, got {self.kind!r}")
        if self.group not in FACET_TAGS:
            raise InputError(f"support.group: expected one of {', '.join(FACET_TAGS)}, got {self.group!r}")
        if self.kind == "winkler" and not self.normal_stiffness_pa_m > 0:
            raise InputError(f"support.normal_stiffness_pa_m: expected > 0, got {self.normal_stiffness_pa_m}")


@dataclasses.dataclass(frozen=True)
class SolverOptions:
    """Discretisation and linear-solver choices.

    Attributes:
        degree: Lagrange degree of the displacement (1 or 2).
        method: ``auto`` (LU up to ``lu_max_dofs``, else CG+GAMG), ``lu`` or ``cg``.
        lu_max_dofs: size limit for ``auto`` to pick LU.
        rtol: CG relative residual tolerance.
        max_iterations: CG iteration limit.
        self_weight: include gravity on the solid.
        gravity_m_s2: |g| [m/s^2], acting along -z.
    """

    degree: int = 1
    method: str = "auto"
    lu_max_dofs: int = 200_000
    rtol: float = 1e-10
    max_iterations: int = 5000
    self_weight: bool = True
    gravity_m_s2: float = GRAVITY_M_S2

    def __post_init__(self) -> None:
        if self.degree not in (1, 2):
            raise InputError(f"solver.degree: expected 1 or 2, got {self.degree!r}")
        if self.method not in ("auto", "lu", "cg"):
            raise InputError(f"solver.method: expected auto, lu or cg, got {self.method!r}")


@dataclasses.dataclass
class Solution:
    """A solved elasticity problem (everything needed for post-processing).

    Attributes:
        smesh: the structure mesh.
        V: displacement space.
        u: displacement [m].
        lam, mu, rho: per-cell Lame parameters [Pa] and density [kg/m^3] (DG0).
        materials: group name -> material.
        loads: the loads.
        terms: the pressure terms (after interpolation of point fields) with their UFL pressures.
        support: the support.
        options: solver options.
        method: ``lu`` or ``cg``.
        iterations: Krylov iterations (1 for LU).
        timings_s: ``assemble``, ``solve`` wall times [s] (max over ranks).
        num_dofs: global number of displacement dofs.
    """

    smesh: StructureMesh
    V: dolfinx.fem.FunctionSpace
    u: dolfinx.fem.Function
    lam: dolfinx.fem.Function
    mu: dolfinx.fem.Function
    rho: dolfinx.fem.Function
    materials: dict[str, Material]
    loads: list
    terms: list[tuple[tuple[str, ...], object, str]]
    support: Support
    options: SolverOptions
    method: str
    iterations: int
    timings_s: dict[str, float]
    num_dofs: int

    @property
    def geometry(self) -> Geometry:
        """Seaward face, heel, base and top of the structure."""
        return Geometry.from_bbox(self.smesh.bbox)

    def sigma(self, w):
        """Cauchy stress of a displacement (UFL) [Pa]."""
        e = ufl.sym(ufl.grad(w))
        return 2.0 * self.mu * e + self.lam * ufl.tr(e) * ufl.Identity(3)

    def ds(self, degree: int | None = None):
        """Exterior-facet measure over the facet tags."""
        q = self.options.degree + 2 if degree is None else degree
        return ufl.Measure("ds", domain=self.smesh.mesh, subdomain_data=self.smesh.facet_tags,
                           metadata={"quadrature_degree": q})

    def assemble_scalar(self, form) -> float:
        """Global value of a scalar form (summed over ranks)."""
        local = dolfinx.fem.assemble_scalar(dolfinx.fem.form(form))
        return float(self.smesh.comm.allreduce(local, op=MPI.SUM))

    def traction_forces(self) -> np.ndarray:
        """Total force of all pressure terms on the structure, shape (3,) [N]."""
        n = ufl.FacetNormal(self.smesh.mesh)
        out = np.zeros(3)
        for groups, p, where in self.terms:
            if where == "interior":
                continue
            ds = self.ds()(tuple(FACET_TAGS[g] for g in groups if g in self.smesh.facet_groups))
            for i in range(3):
                t_i = p[i] if where == "traction" else -p * n[i]
                out[i] += self.assemble_scalar(t_i * ds)
        return out

    def body_force(self) -> np.ndarray:
        """Total gravity force on all cells, shape (3,) [N]."""
        dx = ufl.dx(domain=self.smesh.mesh)
        if not self.options.self_weight:
            return np.zeros(3)
        return np.array([0.0, 0.0, -self.options.gravity_m_s2 * self.assemble_scalar(self.rho * dx)])

    def reaction(self) -> np.ndarray:
        """Force the support exerts on the structure, shape (3,) [N] (from the residual)."""
        mesh = self.smesh.mesh
        v = ufl.TestFunction(self.V)
        tag = FACET_TAGS[self.support.group]
        if self.support.kind == "winkler":
            n = ufl.FacetNormal(mesh)
            kn, kt = _winkler_constants(self)
            u = self.u
            un = ufl.dot(u, n) * n
            spring = kn * un + kt * (u - un)
            return np.array([self.assemble_scalar(-spring[i] * self.ds()(tag)) for i in range(3)])
        residual = ufl.inner(self.sigma(self.u), ufl.sym(ufl.grad(v))) * ufl.dx - _rhs(self, v)
        r = dolfinx.fem.petsc.assemble_vector(dolfinx.fem.form(residual))
        r.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        local = r.getArray(readonly=True).reshape(-1, 3).sum(axis=0)
        r.destroy()
        return np.asarray(self.smesh.comm.allreduce(local, op=MPI.SUM))


def _winkler_constants(sol: Solution):
    kn = sol.support.normal_stiffness_pa_m
    kt = sol.support.tangential_stiffness_pa_m
    kt = 0.5 * kn if kt is None else kt
    mesh = sol.smesh.mesh
    return dolfinx.fem.Constant(mesh, PETSc.ScalarType(kn)), dolfinx.fem.Constant(mesh, PETSc.ScalarType(kt))


def piecewise_linear_ufl(term: PressureTerm, x):
    """UFL expression of a piecewise-linear profile in x[axis], zero outside the knots."""
    s = x[term.axis]
    expr = 0
    segments = list(zip(term.knots[:-1], term.knots[1:], term.values[:-1], term.values[1:], strict=True))
    for i, (k0, k1, v0, v1) in enumerate(segments):
        upper = ufl.le(s, k1) if i == len(segments) - 1 else ufl.lt(s, k1)
        inside = ufl.And(ufl.ge(s, k0), upper)
        expr = expr + ufl.conditional(inside, v0 + (v1 - v0) * (s - k0) / (k1 - k0), 0.0)
    return expr


def _interior_groups(smesh: StructureMesh) -> set[str]:
    """Facet groups whose facets lie between two cells (e.g. caisson/mound interface)."""
    mesh = smesh.mesh
    f2c = mesh.topology.connectivity(2, 3)
    out = set()
    for name, tag in smesh.facet_groups.items():
        facets = smesh.facet_tags.find(tag)
        n_two = sum(1 for f in facets if len(f2c.links(f)) == 2)
        if smesh.comm.allreduce(n_two, op=MPI.SUM) > 0:
            out.add(name)
    return out


def point_pressure_function(smesh: StructureMesh, load: PointPressureLoad) -> dolfinx.fem.Function:
    """P1 field of the interpolated point pressure on the vertices of the wetted facets [Pa]."""
    P1 = smesh.space(("Lagrange", 1))
    p = dolfinx.fem.Function(P1, name="point_pressure")
    facets = np.concatenate(
        [smesh.facet_tags.find(FACET_TAGS[g]) for g in load.groups if g in smesh.facet_groups]
        or [np.zeros(0, np.int32)]
    ).astype(np.int32)
    dofs = dolfinx.fem.locate_dofs_topological(P1, 2, facets)
    xyz = P1.tabulate_dof_coordinates()[dofs]
    p.x.array[dofs] = load.evaluate(xyz)
    p.x.scatter_forward()
    return p


def _rhs(sol: Solution, v):
    mesh = sol.smesh.mesh
    n = ufl.FacetNormal(mesh)
    form = 0
    if sol.options.self_weight:
        g = ufl.as_vector((0.0, 0.0, -sol.options.gravity_m_s2))
        form = form + sol.rho * ufl.dot(g, v) * ufl.dx
    for groups, p, where in sol.terms:
        if where == "interior":
            continue  # pressure on a bonded interface acts equally on both sides: no net load
        tags = tuple(FACET_TAGS[g] for g in groups if g in sol.smesh.facet_groups)
        if tags and where == "traction":
            form = form + ufl.dot(p, v) * sol.ds()(tags)
        elif tags:
            form = form - p * ufl.dot(n, v) * sol.ds()(tags)
    return form


def _material_fields(smesh: StructureMesh, materials: dict[str, Material]):
    DG0 = smesh.space(("DG", 0))
    lam, mu, rho = (dolfinx.fem.Function(DG0, name=n) for n in ("lambda", "mu", "density"))
    for name, tag in smesh.volume_groups.items():
        if name not in materials:
            raise InputError(f"material for cell group {name!r} missing (have {', '.join(materials)})")
        m = materials[name]
        dofs = DG0.dofmap.list[smesh.cell_tags.find(tag), 0]
        lam.x.array[dofs] = m.lame_lambda
        mu.x.array[dofs] = m.lame_mu
        rho.x.array[dofs] = m.density_kg_m3
    for f in (lam, mu, rho):
        f.x.scatter_forward()
    return lam, mu, rho


def rigid_body_modes(V: dolfinx.fem.FunctionSpace) -> PETSc.NullSpace:
    """The six rigid-body modes of a 3-D vector space as a PETSc near-nullspace."""
    n_owned = V.dofmap.index_map.size_local
    coords = V.tabulate_dof_coordinates()[:n_owned].astype(PETSc.ScalarType)
    vec = PETSc.Vec().createWithArray(coords.ravel().copy(), bsize=3, comm=V.mesh.comm)
    ns = PETSc.NullSpace().createRigidBody(vec)
    vec.destroy()
    return ns


@dataclasses.dataclass
class _Operator:
    """The assembled stiffness of one structure and its linear solver, set up (for LU:
    factorised) on the first solve and reused by every later one with the same stiffness."""

    a_form: object
    bcs: list
    A: object
    ksp: object
    method: str

    @classmethod
    def build(cls, sol: Solution, v, rollers) -> _Operator:
        """Assemble the bilinear form of ``sol`` (materials, support, rollers) and its solver."""
        smesh, V, options, support = sol.smesh, sol.V, sol.options, sol.support
        mesh, comm = smesh.mesh, smesh.comm
        du = ufl.TrialFunction(V)
        a = ufl.inner(sol.sigma(du), ufl.sym(ufl.grad(v))) * ufl.dx
        support_tag = FACET_TAGS[support.group]
        bcs = []
        if support.kind == "winkler":
            n = ufl.FacetNormal(mesh)
            kn, kt = _winkler_constants(sol)
            dun, vn = ufl.dot(du, n), ufl.dot(v, n)
            a = a + (kn * dun * vn + kt * ufl.dot(du - dun * n, v - vn * n)) * sol.ds()(support_tag)
        elif support.kind == "fixed":
            facets = smesh.facet_tags.find(support_tag)
            dofs = dolfinx.fem.locate_dofs_topological(V, 2, facets)
            bcs.append(dolfinx.fem.dirichletbc(np.zeros(3, dtype=PETSc.ScalarType), dofs, V))
        for group, comp in rollers:
            facets = smesh.facet_tags.find(FACET_TAGS[group])
            dofs = dolfinx.fem.locate_dofs_topological(V.sub(comp), 2, facets)
            bcs.append(dolfinx.fem.dirichletbc(PETSc.ScalarType(0.0), dofs, V.sub(comp)))
        a_form = dolfinx.fem.form(a)
        A = dolfinx.fem.petsc.assemble_matrix(a_form, bcs=bcs)
        A.assemble()
        method = options.method
        if method == "auto":
            method = "lu" if sol.num_dofs <= options.lu_max_dofs else "cg"
        prefix = f"fem_stage_{next(_PREFIX)}_"
        ksp = PETSc.KSP().create(comm)
        ksp.setOptionsPrefix(prefix)
        ksp.setOperators(A)
        opts = PETSc.Options()
        if method == "lu":
            settings = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
        else:
            A.setNearNullSpace(rigid_body_modes(V))
            settings = {
                "ksp_type": "cg", "ksp_rtol": options.rtol, "ksp_max_it": options.max_iterations,
                "pc_type": "gamg", "pc_gamg_type": "agg", "pc_gamg_agg_nsmooths": 1,
                "pc_gamg_threshold": 0.02, "pc_gamg_square_graph": 1,
                "mg_levels_ksp_type": "chebyshev", "mg_levels_pc_type": "jacobi",
                "mg_levels_ksp_chebyshev_esteig_steps": 20,
            }
        for k, val in settings.items():
            opts[prefix + k] = val
        ksp.setFromOptions()
        for k in settings:
            del opts[prefix + k]
        return cls(a_form, bcs, A, ksp, method)


MOUND_DEFAULT = Material(youngs_modulus_pa=1.0e8, poisson_ratio=0.3, density_kg_m3=0.0,
                         compressive_strength_pa=1.0e9, tensile_strength_pa=1.0e9)


def solve(
    smesh: StructureMesh,
    *,
    loads: Sequence = (),
    material: Material = C30,
    mound_material: Material = MOUND_DEFAULT,
    support: Support | None = None,
    options: SolverOptions | None = None,
    rollers: Sequence[tuple[str, int]] = (),
) -> Solution:
    """Solve the linear-elastic structure under self-weight and the given loads.

    Args:
        smesh: the structure mesh (from :mod:`fem_stage.mesh`).
        loads: design loads (:mod:`fem_stage.loads`) and/or :class:`PointPressureLoad` fields.
        material: concrete of the ``structure`` cells.
        mound_material: rubble of the ``mound`` cells (breakwater; default weightless, E 100 MPa).
        support: default: fixed ``base`` (``mound_bottom`` when there is a mound).
        options: discretisation and solver options.
        rollers: (facet group, component) pairs with u_component = 0 (symmetry planes); use
            ``Support(kind="none")`` when these alone hold the structure.

    Returns:
        The :class:`Solution`.
    """
    options = options or SolverOptions()
    if support is None:
        support = Support(group="mound_bottom" if "mound" in smesh.volume_groups else "base")
    if support.kind != "none" and support.group not in smesh.facet_groups:
        raise InputError(f"support.group: the mesh has no {support.group!r} faces "
                         f"(have {', '.join(smesh.facet_groups)})")
    mesh = smesh.mesh
    comm = smesh.comm
    geo = Geometry.from_bbox(smesh.bbox)
    materials = {"structure": material, "mound": mound_material}
    lam, mu, rho = _material_fields(smesh, materials)
    V = smesh.space(("Lagrange", options.degree, (3,)))
    interior = _interior_groups(smesh)
    x = ufl.SpatialCoordinate(mesh)
    terms: list = []
    for load in loads:
        if isinstance(load, UniformTraction):
            terms.append((tuple(load.groups), ufl.as_vector(load.traction_pa), "traction"))
            continue
        if isinstance(load, PointPressureLoad):
            load.check(geo)
            groups = tuple(g for g in load.groups if g not in interior)
            terms.append((groups, point_pressure_function(smesh, load), "exterior"))
            continue
        for term in load.terms(geo):
            for g in term.groups:
                if g not in FACET_TAGS:
                    raise InputError(f"load {load.name}: unknown facet group {g!r}")
            ext = tuple(g for g in term.groups if g not in interior)
            inn = tuple(g for g in term.groups if g in interior)
            if ext:
                terms.append((ext, piecewise_linear_ufl(term, x), "exterior"))
            if inn:
                terms.append((inn, piecewise_linear_ufl(term, x), "interior"))
    for groups, _, _ in terms:
        if not any(g in smesh.facet_groups for g in groups):
            raise InputError(f"load: none of the facet groups {', '.join(groups)} exist in the mesh "
                             f"(have {', '.join(smesh.facet_groups)})")
    u = dolfinx.fem.Function(V, name="displacement")
    sol = Solution(smesh, V, u, lam, mu, rho, materials, list(loads), terms, support, options,
                   "", 0, {}, V.dofmap.index_map.size_global * 3)

    v = ufl.TestFunction(V)
    # the stiffness (and its factorisation) depends on the mesh, materials, support, rollers and
    # the discretisation, not on the loads: a run checks one structure many times, and the LU
    # factorisation was 60-80 % of a check (34,815 dofs: 1.3-2.3 s of 1.9-2.9 s)
    key = (material, mound_material, support, tuple(rollers),
           dataclasses.replace(options, self_weight=False))
    operator = smesh.operators.get(key)
    comm.Barrier()
    t0 = time.perf_counter()
    if operator is None:
        operator = _Operator.build(sol, v, rollers)
        smesh.operators[key] = operator
    L = _rhs(sol, v)
    if L == 0:
        L = ufl.dot(dolfinx.fem.Constant(mesh, np.zeros(3, dtype=PETSc.ScalarType)), v) * ufl.dx(domain=mesh)
    b = dolfinx.fem.petsc.assemble_vector(dolfinx.fem.form(L))
    dolfinx.fem.petsc.apply_lifting(b, [operator.a_form], bcs=[operator.bcs])
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    dolfinx.fem.petsc.set_bc(b, operator.bcs)
    t_assemble = time.perf_counter() - t0

    comm.Barrier()
    t1 = time.perf_counter()
    ksp = operator.ksp
    ksp.solve(b, u.x.petsc_vec)
    u.x.scatter_forward()
    t_solve = time.perf_counter() - t1
    method = operator.method
    reason = ksp.getConvergedReason()
    iterations = max(1, ksp.getIterationNumber())
    b.destroy()
    if reason < 0:
        raise RuntimeError(f"linear solver ({method}) did not converge: PETSc reason {reason}")
    sol.method = method
    sol.iterations = iterations
    sol.timings_s = {
        "assemble": comm.allreduce(t_assemble, op=MPI.MAX),
        "solve": comm.allreduce(t_solve, op=MPI.MAX),
    }
    return sol
