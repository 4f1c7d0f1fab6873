"""The dependency rule of DESIGN.md section 1: stages import none of each other nor coupling."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FORBIDDEN = {
    "sph_core": {"dem_stage", "fem_stage", "coupling", "pipelines"},
    "dem_stage": {"sph_core", "fem_stage", "coupling", "pipelines"},
    "fem_stage": {"sph_core", "dem_stage", "coupling", "pipelines"},
    "coupling": {"pipelines"},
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


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_respects_dependency_rule(package):
    offenders = []
    for path in (ROOT / package).rglob("*.py"):
        bad = imported_packages(path) & FORBIDDEN[package]
        if bad:
            offenders.append(f"{path.relative_to(ROOT)} imports {sorted(bad)}")
    assert not offenders, offenders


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
    """Only ``*/backends/cuda.py`` may import numba.cuda at module level (the CPU path never loads it)."""
    for package in ("sph_core", "dem_stage", "fem_stage", "coupling", "pipelines"):
        for path in (ROOT / package).rglob("*.py"):
            if path.name == "cuda.py":
                continue
            cuda = {n for n in module_level_imports(path) if n.startswith("numba.cuda")}
            assert not cuda, f"{path.relative_to(ROOT)} imports {sorted(cuda)} at module level"
