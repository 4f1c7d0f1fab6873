"""The ``tsunami`` command line: list, show, run, fem-check, study.

Each sub-command lives in its own module with ``register(subparsers)``; this file only assembles them
and turns user mistakes (any stage's input error) into one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# module -> registers one or more sub-commands. Missing modules are skipped so stages can land apart.
COMMAND_MODULES = ("pipelines.commands", "pipelines.fem_check", "pipelines.study")


def user_error_types() -> tuple[type[BaseException], ...]:
    """The input-error types of every stage; the CLI reports them without a traceback."""
    types_: list[type[BaseException]] = []
    for mod, name in (
        ("pipelines.errors", "ScenarioError"),
        ("sph_core.errors", "InputError"),
        ("dem_stage.errors", "InputError"),
        ("fem_stage.errors", "InputError"),
        ("coupling.errors", "InputError"),
    ):
        try:
            types_.append(getattr(importlib.import_module(mod), name))
        except (ImportError, AttributeError):
            pass
    return tuple(types_)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tsunami", description="Tsunami damage to coastal structures (SPH + DEM + FEM)."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for mod in COMMAND_MODULES:
        try:
            module = importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    errors = user_error_types()
    try:
        return int(args.func(args) or 0)
    except errors as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: outputs written so far are kept; resume with --restart", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
