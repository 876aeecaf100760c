"""``pneusid codegen``: the PFC-O law of a gains JSON as a C99 header for a real-time target."""

from __future__ import annotations

import argparse

from pneusid.cli import _common as common

__all__ = ["HELP", "register"]

HELP = "write the PFC-O controller of a gains JSON as a C99 header"


def register(subparsers) -> None:
    """Add the ``codegen`` subcommand to `subparsers` (argparse sub-parsers action)."""
    from pneusid.codegen import REALS

    p = subparsers.add_parser(
        "codegen",
        help=HELP,
        description=(
            "Generate a self-contained C99 header (static inline, no malloc) running the "
            "PFC-O law of a gains JSON exactly as pneusid does: u = sat(beta r - K x̂) "
            "(eq. 12), the observer of eq. (13) fed with the saturated command, the "
            "sensor-fault safe state, and the appendix valve comparator. A gains file whose "
            "verdict is unsafe (design --force) is refused unless --force-unsafe."
        ),
    )
    common.add_gains_option(p)
    common.add_output_option(p, metavar="HEADER.h", default=None,
                             help="header to write (default: print it to standard output)")
    p.add_argument("--prefix", default="pfco", help="C identifier prefixing every name (default %(default)s)")
    p.add_argument(
        "--real", choices=REALS, default="double",
        help="floating type: double (matches pneusid to rounding) or float (small MCUs; "
        "differs at float precision); default %(default)s",
    )
    common.add_force_unsafe_option(p, what="generate C")
    p.set_defaults(func=_codegen)


def _codegen(args: argparse.Namespace) -> int:
    from pneusid._files import atomic_write_text
    from pneusid.codegen import c_header

    output = common.output_path(args.output, "-o")  # refused before any work
    gains = common.read_gains_option(args.gains)
    from pathlib import Path

    text = c_header(gains, prefix=args.prefix, real=args.real, allow_unsafe=args.force_unsafe,
                    relative_to=None if output is None else Path(output).parent)
    if output is None:
        print(text, end="")
        return 0
    atomic_write_text(output, text)
    print(f"C header for {args.gains} written to {output} (prefix {args.prefix}, real {args.real})")
    return 0
