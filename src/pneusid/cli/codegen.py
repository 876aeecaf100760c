"""``pneusid codegen``: the PFC-O law of a gains JSON as a C99 header for a real-time target."""

from __future__ import annotations

import argparse

from pneusid.cli import _common as common

__all__ = ["HELP", "EXIT_SKIPPED", "register"]

HELP = "write the PFC-O controller of a gains JSON as a C99 header"

#: Exit status of ``--check`` when no C compiler is found: the conventional "skipped" code
#: (automake's test driver, CTest's SKIP_RETURN_CODE), neither a pass (0) nor a failure (1).
EXIT_SKIPPED = 77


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
    from pneusid.constants import ORIENTATIONS

    check = p.add_argument_group(
        "check", "--check compiles the header with the machine's C compiler (cc or gcc, -std=c99 -Wall "
        "-Wextra -Werror), runs it in closed loop against the twin on a step, a multi-step and a start-up "
        "at rest at 100 mm, beside the Python controller, and exits 1 on any difference beyond the "
        "tolerance (double: none; float: 0.5 PWM, 2 mm); -o is then written only if the check passes. "
        f"Without a compiler it says so and exits {EXIT_SKIPPED} (skipped: nothing checked, -o not written), "
        "the code test drivers (automake, CTest's SKIP_RETURN_CODE) read as a skip, so a script or CI job "
        "cannot take an unchecked header for a checked one.")
    check.add_argument("--check", action="store_true", help="compile and check the header against the twin")
    check.add_argument("--rig", default=None, metavar="RIG.json",
                       help="the twin to check against (default: the shipped twin)")
    check.add_argument("--load-kg", type=float, default=0.0,
                       help=f"load case of the check, kg, 0..{common.MAX_LOAD_KG:g} (default 0)")
    check.add_argument("--orientation", choices=ORIENTATIONS, default="horizontal")
    check.add_argument("--tolerance-u", type=float, default=None, metavar="PWM",
                       help="largest |Δu| accepted, PWM counts (default: by --real)")
    check.add_argument("--tolerance-mm", type=float, default=None, metavar="MM",
                       help="largest |Δposition| accepted, mm (default: by --real)")
    check.add_argument("--json", action="store_true",
                       help="print the check as one JSON object instead of the table")
    p.set_defaults(func=_codegen)


def _codegen(args: argparse.Namespace) -> int:
    from pneusid._files import atomic_write_text
    from pneusid.codegen import c_header

    output = common.output_path(args.output, "-o")  # refused before any work
    gains = common.read_gains_option(args.gains)
    from pathlib import Path

    text = c_header(gains, prefix=args.prefix, real=args.real, allow_unsafe=args.force_unsafe,
                    relative_to=None if output is None else Path(output).parent)
    if args.check:
        status = _check(args, gains)
        if status is not None:
            return status
        if output is None:
            return 0
    elif any(x is not None for x in (args.rig, args.tolerance_u, args.tolerance_mm)) \
            or args.load_kg != 0.0 or args.orientation != "horizontal" or args.json:
        from pneusid.errors import ParameterError

        raise ParameterError("--rig, --load-kg, --orientation, --tolerance-u/--tolerance-mm and --json "
                             "need --check")
    if output is None:
        print(text, end="")
        return 0
    atomic_write_text(output, text)
    if args.json:  # the JSON object is the whole of standard output
        return 0
    print(f"C header for {args.gains} written to {output} (prefix {args.prefix}, real {args.real})")
    return 0


def _check(args: argparse.Namespace, gains) -> int | None:
    """Run ``--check``; print the table. None when it passed, else the exit status."""
    import sys

    from pneusid import _validate as v
    from pneusid.cbuild import CFLAGS, CompilerNotFoundError, find_compiler
    from pneusid.ccheck import check_controller

    load = v.real(args.load_kg, "--load-kg", minimum=0.0, maximum=common.MAX_LOAD_KG)
    tol_u = None if args.tolerance_u is None else v.real(args.tolerance_u, "--tolerance-u", minimum=0.0)
    tol_mm = None if args.tolerance_mm is None else v.real(args.tolerance_mm, "--tolerance-mm", minimum=0.0)
    try:
        compiler = find_compiler()
    except CompilerNotFoundError as exc:
        print(f"pneusid codegen --check: SKIPPED, nothing checked: {exc}"
              + ("" if args.output is None else f"; {args.output} not written")
              + f" (exit status {EXIT_SKIPPED})", file=sys.stderr)
        if args.json:
            common.print_json({"status": "skipped", "reason": str(exc)})
        return EXIT_SKIPPED
    twin = args.rig or "the shipped twin"
    if args.json:
        result = check_controller(gains, rig=args.rig, real=args.real, prefix=args.prefix, load_kg=load,
                                  orientation=args.orientation, tolerance_u_pwm=tol_u, tolerance_mm=tol_mm,
                                  allow_unsafe=args.force_unsafe)
        common.print_json({
            "status": "pass" if result.passed else "fail", "gains": args.gains, "real": args.real,
            "prefix": args.prefix, "compiler": compiler, "cflags": list(CFLAGS), "rig": args.rig,
            "load_kg": load, "orientation": args.orientation,
            "tolerance_u_pwm": result.tolerance_u_pwm, "tolerance_mm": result.tolerance_mm,
            "max_du_pwm": result.max_du_pwm, "max_dposition_mm": result.max_dposition_mm,
            "step_time_s": result.step_time_s,
            "scenarios": [vars(s) for s in result.scenarios],
        })
        return None if result.passed else 1
    print(f"checking the {args.real} header of {args.gains} (prefix {args.prefix}): compiled with "
          f"{compiler} {' '.join(CFLAGS)}, in closed loop against {twin} at {load:g} kg "
          f"{args.orientation}, beside the Python controller")
    result = check_controller(gains, rig=args.rig, real=args.real, prefix=args.prefix, load_kg=load,
                              orientation=args.orientation, tolerance_u_pwm=tol_u, tolerance_mm=tol_mm,
                              allow_unsafe=args.force_unsafe)
    print(f"  {'scenario':<11} {'samples':>7}  {'max |du| PWM':>12}  {'max |dposition| mm':>18}  "
          f"{'max |u| first 50':>16}")
    for s in result.scenarios:
        print(f"  {s.name:<11} {s.n_samples:>7}  {s.max_du_pwm:>12.3g}  {s.max_dposition_mm:>18.3g}  "
              f"{s.max_abs_u_start_pwm:>16.3g}")
    print(f"  largest |du| {result.max_du_pwm:.3g} PWM (the C and the Python controller on the C loop's "
          f"readings), largest |dposition| {result.max_dposition_mm:.3g} mm (the two closed loops)")
    print(f"  time per {args.prefix}_step: {result.step_time_s * 1e9:.0f} ns on this machine "
          f"(mean over at least 0.2 s of calls)")
    print(f"  tolerance: |du| <= {result.tolerance_u_pwm:g} PWM, |dposition| <= {result.tolerance_mm:g} mm")
    if result.passed:
        print("PASS: the compiled header runs the same controller as pneusid")
        return None
    print("FAIL: the compiled header differs from the Python controller beyond the tolerance"
          + ("" if args.output is None else f"; {args.output} not written"))
    return 1
