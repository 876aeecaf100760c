"""The ``pneusid`` command line: one sub-module per subcommand.

Each sub-module exposes ``register(subparsers)`` which adds its parser and sets
``func`` to a callable taking the parsed namespace and returning an exit code.
Bad input (any :class:`pneusid.errors.PneusidError`, or a missing file) ends
with a one-line message on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

__all__ = ["main", "build_parser"]

# Subcommand modules, in the order `pneusid --help` lists them. A module that
# does not exist yet is skipped, so stages can land one at a time.
_SUBCOMMANDS = ("identify", "rig", "design", "tune", "simulate", "codegen", "run")


def build_parser() -> argparse.ArgumentParser:
    from pneusid import __version__

    parser = argparse.ArgumentParser(
        prog="pneusid",
        description="Pneumatic rig workbench: identify, design and tune PFC-O, export gains.",
    )
    parser.add_argument("--version", action="version", version=f"pneusid {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in _SUBCOMMANDS:
        try:
            module = importlib.import_module(f"pneusid.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"pneusid.cli.{name}":
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from pneusid.errors import PneusidError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (PneusidError, FileNotFoundError, FileExistsError) as exc:
        print(f"pneusid {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
