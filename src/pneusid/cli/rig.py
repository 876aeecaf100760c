"""``pneusid rig``: the simulated rig's command line.

``pneusid rig regenerate --out DIR`` rebuilds the shipped raw logs of
``data/experiments/`` written by this simulator version (and their manifest
entries) bit for bit in DIR, which must not already hold them (raw logs are
never overwritten).

``pneusid rig calibrate LOG... --params NAME... [--bounds NAME=LO:HI] -o rig.json``
fits the twin's parameters to logs (:func:`pneusid.calibration.calibrate`);
``pneusid rig calibrate --to-paper-tables --params NAME... -o rig.json`` fits them to
the paper's Tables 2–4 instead (:func:`pneusid.calibration.calibrate_to_indices`),
which is how the shipped :data:`pneusid.rig.PAPER_TWIN_FILE` was made. Both print
one progress line per iteration and the estimates with their standard deviations.
"""

from __future__ import annotations

import argparse
import shlex
import sys

__all__ = ["register", "run_regenerate", "run_calibrate"]


def register(subparsers) -> None:
    """Add the ``rig`` subcommand to the dispatcher's `subparsers`.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers``.
    """
    parser = subparsers.add_parser(
        "rig", help="simulated rig: regenerate the shipped raw logs, calibrate the twin",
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

    cal = actions.add_parser(
        "calibrate", help="fit the twin's parameters to logs, or to the paper's tables",
        description=(
            "Fit named RigParameters fields by least squares (scipy least_squares, bounds, a few "
            "starts). With LOG files: replay each log's recorded valve duties through the twin and "
            "fit position and p1. With --to-paper-tables: fit the IAE and rise time of 100 mm "
            "steps under the paper's controller to Tables 2-4 of Osman et al. (2015). Writes a "
            "rig JSON file (Rig.from_file, pneusid simulate --rig, pneusid run --rig)."
        ),
    )
    cal.add_argument("logs", nargs="*", metavar="LOG", help="raw logs (CSV beside a manifest)")
    cal.add_argument("--to-paper-tables", action="store_true",
                     help="fit to the paper's Tables 2-4 (step indices) instead of logs")
    cal.add_argument("--params", nargs="+", required=True, metavar="NAME",
                     help="RigParameters fields to estimate, e.g. coulomb_friction_n dead_volume_cm3")
    cal.add_argument("--bounds", nargs="+", default=[], metavar="NAME=LO:HI",
                     help="search bounds in the field's unit (default: physical ranges)")
    cal.add_argument("--start", default=None, metavar="RIG.json",
                     help="start from this rig file (default: RigParameters())")
    cal.add_argument("--starts", type=int, default=1, metavar="N",
                     help="number of starts: the start, then Latin-hypercube points (default 1)")
    cal.add_argument("--seed", type=int, default=0, help="seed of the extra starts (default 0)")
    cal.add_argument("--weight", nargs="+", default=[], metavar="NAME=W",
                     help="residual weights: logs: position_mm=1 p1_mpa=100 (per mm, per MPa); "
                          "tables: iae_mm_s=1 rise_time_s=1")
    cal.add_argument("--indices", nargs="+", default=None, metavar="INDEX",
                     help="--to-paper-tables: the step indices to fit (default iae_mm_s rise_time_s)")
    cal.add_argument("--gains", default=None, metavar="GAINS.json",
                     help="--to-paper-tables: controller to run (default: the paper's PFC-O)")
    cal.add_argument("--restart", choices=("rest", "none"), default="rest",
                     help="logs: restart the replay from the measured state at rest points "
                          "(default) or replay each log whole")
    cal.add_argument("--max-iterations", type=int, default=50, metavar="N",
                     help="iterations per start (default 50)")
    cal.add_argument("-o", "--output", required=True, metavar="RIG.json", help="rig file to write")
    cal.add_argument("--quiet", action="store_true", help="no progress lines")
    cal.set_defaults(func=run_calibrate)


def run_regenerate(args: argparse.Namespace) -> int:
    """Regenerate the shipped logs into ``args.out``; prints one line per file."""
    from pneusid.rig.experiments import regenerate

    for path in regenerate(args.out):
        print(path)
    return 0


def _pairs(items: list[str], option: str) -> dict[str, float]:
    from pneusid.errors import ParameterError

    out = {}
    for item in items:
        name, eq, text = item.partition("=")
        if not (eq and name):
            raise ParameterError(f"{option} {item!r}: expected NAME=VALUE, e.g. p1_mpa=100")
        try:
            out[name.strip()] = float(text)
        except ValueError:
            raise ParameterError(f"{option} {item!r}: VALUE must be a number; got {text!r}") from None
    return out


def run_calibrate(args: argparse.Namespace) -> int:
    """Run the calibration the options ask for, print its table, write the rig file."""
    from pneusid.errors import ParameterError
    from pneusid.rig import write_rig
    from pneusid.calibration import calibrate, calibrate_to_indices, parse_bounds

    if args.to_paper_tables and args.logs:
        raise ParameterError(
            f"give either LOG files or --to-paper-tables, not both; got {len(args.logs)} log(s) "
            "and --to-paper-tables"
        )
    if not args.to_paper_tables and not args.logs:
        raise ParameterError("give the LOG files to calibrate on, or --to-paper-tables")
    common = dict(parameters=args.params, bounds=parse_bounds(args.bounds), start=args.start,
                  starts=args.starts, seed=args.seed, max_iterations=args.max_iterations,
                  progress=None if args.quiet else (lambda line: print(line, flush=True)))
    weights = _pairs(args.weight, "--weight") or None
    if args.to_paper_tables:
        result = calibrate_to_indices(indices=tuple(args.indices or ("iae_mm_s", "rise_time_s")),
                                      weights=weights, gains=args.gains, **common)
    else:
        for option in ("indices", "gains"):
            if getattr(args, option) is not None:
                raise ParameterError(f"--{option} applies to --to-paper-tables only")
        result = calibrate(args.logs, weights=weights, restart=args.restart, **common)
    # The command line as typed, so the file says how to make it again.
    command = ("pneusid " + " ".join(shlex.quote(a) for a in sys.argv[1:])
               if sys.argv[1:3] == ["rig", "calibrate"] else None)
    provenance = {"source": f"pneusid rig calibrate ({result.mode})"}
    if command:
        provenance["command"] = command
    path = write_rig(args.output, result, provenance=provenance)
    _print_result(result)
    print(f"wrote {path} (with its verdict)")
    return 0


def _print_result(result) -> None:
    table = result.table()
    print(f"calibration ({result.mode}): cost {result.cost:.6g} after {result.iterations} iterations, "
          f"{result.n_residuals} residuals, {result.seconds:.1f} s; "
          f"standard deviations: {result.conditions['standard_deviations']}")
    for row in table.to_dict(orient="records"):
        sd = row["standard_deviation"]
        sd_text = "n/a (on a bound)" if row["at_bound"] else f"± {sd:.3g} ({row['relative_sd_percent']:.2g} %)"
        print(f"  {row['name']:30s} {row['estimate']:12.6g} {row['unit']:12s} {sd_text}  "
              f"(start {row['initial']:.6g}, bounds {row['lower']:g}..{row['upper']:g})")
    if result.mode == "logs":
        for row in result.fit.to_dict(orient="records"):
            print(f"  fit {row['run_id']} {row['signal']:11s} {row['fit_percent']:6.2f} % "
                  f"(rmse {row['rmse']:.3g} {row['unit']}; free run {row['free_run_fit_percent']:.2f} %)")
    else:
        for row in result.fit.to_dict(orient="records"):
            print(f"  {row['load_kg']:4g} kg {row['orientation']:10s} {row['index']:12s} target "
                  f"{row['target']:8.4g}  twin {row['calibrated']:8.4g}  ({row['error_percent']:+.1f} %)")
    verdict = result.verdict  # the same judgement rig.json and the report carry
    print(f"verdict: {verdict.status.upper()}")
    for reason in verdict.reasons:
        print(f"  - {reason}")
