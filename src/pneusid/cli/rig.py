"""``pneusid rig``: the simulated rig's command line.

``pneusid rig regenerate --out DIR`` rebuilds the shipped raw logs of
``data/experiments/`` (and their manifest entries) bit for bit in DIR, which
must not already hold them (raw logs are never overwritten).
"""

from __future__ import annotations

import argparse

__all__ = ["register", "run_regenerate"]


def register(subparsers) -> None:
    """Add the ``rig`` subcommand to the dispatcher's `subparsers`.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers``.
    """
    parser = subparsers.add_parser(
        "rig", help="simulated rig: regenerate the shipped raw logs",
        description="The physics-based digital twin of the paper's cylinder.",
    )
    _add_actions(parser)


def _add_actions(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="rig_command", required=True, metavar="ACTION")
    regen = actions.add_parser(
        "regenerate", help="write the shipped logs (bit for bit) into an empty directory",
    )
    regen.add_argument("--out", required=True, metavar="DIR",
                       help="target directory (created if missing)")
    regen.set_defaults(func=run_regenerate)


def run_regenerate(args: argparse.Namespace) -> int:
    """Regenerate the shipped logs into ``args.out``; prints one line per file."""
    from pneusid.rig.experiments import regenerate

    for path in regenerate(args.out):
        print(path)
    return 0
