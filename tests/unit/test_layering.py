"""The dependency rule of DESIGN.md section 1: stages import none of each other nor coupling.

``particles`` (the particle-grid primitives both stages use) sits below every stage and imports
none of our packages; ``coupling`` imports the stages; ``pipelines`` everything. No module of ours
may reach itself through imports.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("particles", "sph_core", "dem_stage", "fem_stage", "coupling", "pipelines")
STAGES = {"sph_core", "dem_stage", "fem_stage"}
FORBIDDEN = {
    "particles": set(PACKAGES) - {"particles"},
    **{stage: set(PACKAGES) - {"particles", stage} for stage in STAGES},
    "coupling": {"pipelines"},
    "pipelines": set(),
}


def imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def rule_offenders(root: Path, package: str) -> list[str]:
    """``file imports [packages]`` for every file of ``package`` that breaks the rule."""
    offenders = []
    for path in sorted((root / package).rglob("*.py")):
        bad = imported_packages(path) & FORBIDDEN[package]
        if bad:
            offenders.append(f"{path.relative_to(root)} imports {sorted(bad)}")
    return offenders


@pytest.mark.parametrize("package", PACKAGES)
def test_package_respects_dependency_rule(package):
    offenders = rule_offenders(ROOT, package)
    assert not offenders, offenders


def test_rule_covers_every_package():
    """Every top-level package of ours is in the rule, so a new one cannot slip past it."""
    found = {p.parent.name for p in ROOT.glob("*/__init__.py")}
    assert set(PACKAGES) <= found, set(PACKAGES) - found
    ours = {name for name in found if any((ROOT / name).glob("backends"))
            or name in ("particles", "coupling", "pipelines")}
    assert ours <= set(PACKAGES), ours - set(PACKAGES)


def module_level_imports(path: Path) -> set[str]:
    """Fully qualified names imported at module level (not inside functions)."""
    names = set()
    for node in ast.parse(path.read_text(), filename=str(path)).body:
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names |= {f"{node.module}.{a.name}" for a in node.names}
    return names


def test_cpu_path_does_not_import_numba_cuda():
    """Only ``cuda.py`` modules import numba.cuda at module level (the CPU path never loads it)."""
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            if path.name == "cuda.py":
                continue
            cuda = {n for n in module_level_imports(path) if n.startswith("numba.cuda")}
            assert not cuda, f"{path.relative_to(ROOT)} imports {sorted(cuda)} at module level"


def module_graph(root: Path = ROOT, packages=PACKAGES) -> dict[str, set[str]]:
    """Our modules -> the modules of ours they import (anywhere in the file, functions too).

    ``from pkg import sub`` with ``sub`` a module depends on ``pkg.sub`` only (Python loads the
    submodule, the package's ``__init__`` is already executing), any other name on ``pkg``.
    """
    files = {}
    for package in packages:
        for path in (root / package).rglob("*.py"):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            files[".".join(parts)] = path
    graph = {}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name in files}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                subs = {f"{base}.{a.name}" for a in node.names} & set(files)
                deps |= subs
                if base in files and len(subs) < len(node.names):
                    deps.add(base)
        deps.discard(name)
        graph[name] = deps
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[str]:
    """Every back edge of a depth-first walk, written as the circle it closes."""
    circles, state, path = [], {}, []

    def visit(u: str) -> None:
        state[u] = "open"
        path.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == "open":
                circles.append(" -> ".join([*path[path.index(v):], v]))
            elif v not in state:
                visit(v)
        path.pop()
        state[u] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name)
    return circles


def test_no_import_circles():
    """No module of ours reaches itself through imports (deferred function-level ones included)."""
    graph = module_graph()
    assert len(graph) > 50, "the module graph looks empty"
    circles = import_circles(graph)
    assert not circles, circles


def test_checks_fail_on_a_planted_circle_and_stage_imports(tmp_path):
    """The checks above are not vacuous: a planted circle (through a deferred import), a stage
    importing another stage and ``particles`` importing a stage are all reported."""
    for package in ("particles", "sph_core", "dem_stage"):
        (tmp_path / package).mkdir()
        (tmp_path / package / "__init__.py").write_text("")
    (tmp_path / "particles" / "grid.py").write_text("from sph_core import a\n")
    (tmp_path / "dem_stage" / "x.py").write_text("import particles.grid\nimport sph_core.b\n")
    (tmp_path / "sph_core" / "a.py").write_text("from sph_core import b\n")
    (tmp_path / "sph_core" / "b.py").write_text("def f():\n    from .a import g\n")
    assert rule_offenders(tmp_path, "particles") == ["particles/grid.py imports ['sph_core']"]
    assert rule_offenders(tmp_path, "dem_stage") == ["dem_stage/x.py imports ['sph_core']"]
    assert rule_offenders(tmp_path, "sph_core") == []
    circles = import_circles(module_graph(tmp_path, ("particles", "sph_core", "dem_stage")))
    assert circles == ["sph_core.a -> sph_core.b -> sph_core.a"], circles
