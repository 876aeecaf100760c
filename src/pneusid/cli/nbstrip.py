"""``python -m pneusid.nbstrip``: strip notebook outputs except the checked cells, or
``--check`` them (exit 1 on stray output); the functions are :mod:`pneusid.nbstrip`'s."""

from __future__ import annotations

import argparse
from pathlib import Path

from pneusid.nbstrip import stray_outputs, strip_outputs

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Run ``python -m pneusid.nbstrip [--check] NOTEBOOK...``.

    Parameters
    ----------
    argv : list of str or None
        The arguments; None: ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 1 when ``--check`` found stray output, else 0.
    """
    parser = argparse.ArgumentParser(prog="python -m pneusid.nbstrip",
                                     description="Keep committed notebooks reviewable: strip outputs except "
                                                 "the checked cells.")
    parser.add_argument("paths", nargs="+", type=Path)
    parser.add_argument("--check", action="store_true", help="report only; exit 1 on stray output")
    args = parser.parse_args(argv)
    bad = 0
    for path in args.paths:
        if args.check:
            cells = stray_outputs(path)
            if cells:
                bad += 1
                print(f"{path}: stray output in cells {cells}")
        elif strip_outputs(path):
            print(f"stripped {path}")
    return 1 if bad else 0
