"""The ``pneusid`` command line: one sub-module per subcommand.

Each sub-module exposes ``HELP`` (its one-line summary) and
``register(subparsers)``, which adds its parser and sets ``func`` to a callable
taking the parsed namespace and returning an exit code. Only the subcommand
being run is built in full (building one imports the library modules it needs),
so ``pneusid --help`` lists the commands without importing numpy or control.

Bad input -- any :class:`pneusid.errors.PneusidError`, an operating-system
error such as a missing file, or a usage error of argparse itself -- ends with
a one-line message ``pneusid <command>: error: ...`` on stderr and exit
status 2. Output cut short by a closed pipe (``pneusid tune --json | head``)
ends quietly.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

__all__ = ["main", "build_parser"]

# Subcommand modules, in the order `pneusid --help` lists them.
# A command's module is its name with "-" as "_" (check-run: pneusid.cli.check_run).
_SUBCOMMANDS = ("excite", "identify", "rig", "design", "tune", "simulate", "codegen", "check-run", "run", "app")


class _UsageError(Exception):
    """argparse refused the command line; the message is the whole line to print."""


class _Parser(argparse.ArgumentParser):
    """argparse's parser with its errors as one line: ``pneusid <cmd>: error: ...``.

    argparse prints the usage block and exits from inside ``parse_args``; here
    the error is raised instead, so :func:`main` prints the one line and
    returns 2 (sub-parsers are built with this class too).
    """

    def error(self, message: str):  # noqa: D401 - argparse's hook
        raise _UsageError(f"{self.prog}: error: {message}")


class _VersionAction(argparse.Action):
    """``--version``: the version is looked up only when asked for (importlib.metadata costs
    more than the rest of ``pneusid --help``)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0,
                         help=help or "show the program's version number and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from pneusid import __version__

        parser.exit(message=f"pneusid {__version__}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``pneusid`` parser.

    Parameters
    ----------
    only : str or None
        Build only this subcommand in full (the others are listed by name and
        help line; "" builds none in full); None builds every one.
    """
    parser = _Parser(
        prog="pneusid",
        description="Pneumatic rig workbench: identify, design and tune PFC-O, export gains.",
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in _SUBCOMMANDS:
        module = importlib.import_module(f"pneusid.cli.{name.replace('-', '_')}")
        if only is None or name == only or not hasattr(module, "HELP"):
            module.register(sub)  # a module without HELP is built in full
        else:
            sub.add_parser(name, help=module.HELP)
    return parser


def _command_in(argv: list[str]) -> str:
    """The subcommand named on the command line ('' when none is: then every one is light)."""
    for arg in argv:
        if not arg.startswith("-"):
            return arg if arg in _SUBCOMMANDS else ""
    return ""


def _run(argv: list[str]) -> int:
    from pneusid.errors import PneusidError

    try:
        args = build_parser(only=_command_in(argv)).parse_args(argv)
    except _UsageError as exc:
        print(exc, file=sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        raise
    except (PneusidError, OSError) as exc:
        message = " ".join(str(exc).split("\n"))
        print(f"pneusid {args.command}: error: {message}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    """Run the command line on `argv` (default ``sys.argv[1:]``) and return the exit status."""
    try:
        code = _run(sys.argv[1:] if argv is None else list(argv))
        sys.stdout.flush()  # inside the try: a closed pipe shows up here
        return code
    except BrokenPipeError:
        # The reader went away (`pneusid tune --json | head`). The Python docs'
        # recipe (signal module, "Note on SIGPIPE"): point stdout at devnull so
        # the interpreter's final flush cannot fail too, and exit quietly.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
