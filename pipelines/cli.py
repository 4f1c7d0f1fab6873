"""The ``tsunami`` command line: list, show, run, fem-check, study, warmup, report, render,
prepare.

Each sub-command lives in its own module with ``register(subparsers)``; this file only assembles
them and turns user mistakes (any stage's input error) into one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# module -> registers one or more sub-commands; missing modules are skipped (stages land apart).
COMMAND_MODULES = ("pipelines.commands", "pipelines.fem_check", "pipelines.study",
                   "pipelines.warmup", "pipelines.report_command", "pipelines.render_command",
                   "pipelines.prepare")


def is_user_error(exc: BaseException) -> bool:
    """True for the input-error types of every stage (``<package>.errors.InputError`` and
    ``pipelines.errors.ScenarioError``); matched by name so the CLI need not import every stage."""
    cls = type(exc)
    return cls.__name__ in ("InputError", "ScenarioError") and cls.__module__.endswith("errors")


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
    try:
        return int(args.func(args) or 0)
    except Exception as exc:
        if not is_user_error(exc):
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: outputs written so far are kept; resume with --restart",
              file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
