"""``pneusid codegen``: the PFC-O law of a gains JSON as a C99 header for a real-time target."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(subparsers) -> None:
    """Add the ``codegen`` subcommand to `subparsers` (argparse sub-parsers action)."""
    from pneusid.codegen import REALS

    p = subparsers.add_parser(
        "codegen",
        help="write the PFC-O controller of a gains JSON as a C99 header",
        description=(
            "Generate a self-contained C99 header (static inline, no malloc) running the "
            "PFC-O law of a gains JSON exactly as pneusid does: u = sat(beta r - K x̂) "
            "(eq. 12), the observer of eq. (13) fed with the saturated command, the "
            "sensor-fault safe state, and the appendix valve comparator."
        ),
    )
    p.add_argument("--gains", required=True, metavar="GAINS.json", help="gains JSON (pneusid design/tune)")
    p.add_argument(
        "-o", "--output", metavar="HEADER.h", default=None,
        help="header to write (default: print it to standard output)",
    )
    p.add_argument("--prefix", default="pfco", help="C identifier prefixing every name (default %(default)s)")
    p.add_argument(
        "--real", choices=REALS, default="double",
        help="floating type: double (matches pneusid to rounding) or float (small MCUs; "
        "differs at float precision); default %(default)s",
    )
    p.set_defaults(func=_codegen)


def _codegen(args: argparse.Namespace) -> int:
    from pneusid.codegen import c_header, write_c_header

    if args.output is None:
        print(c_header(args.gains, prefix=args.prefix, real=args.real), end="")
        return 0
    out = write_c_header(args.gains, args.output, prefix=args.prefix, real=args.real)
    print(f"C header for {args.gains} written to {out} (prefix {args.prefix}, real {args.real})")
    return 0
