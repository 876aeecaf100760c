"""``pneusid check-run``: measured closed-loop runs beside the twin's and the model's prediction."""

from __future__ import annotations

import argparse

from pneusid.cli import _common as common
from pneusid.constants import ORIENTATIONS

__all__ = ["HELP", "register"]

HELP = "put measured closed-loop runs beside what the twin and the linear model predict for them"


def register(subparsers) -> None:
    """Add the ``check-run`` subcommand to `subparsers` (argparse sub-parsers action)."""
    p = subparsers.add_parser(
        "check-run",
        help=HELP,
        description=(
            "For each measured closed-loop log (a raw log with a setpoint_mm column), replay its "
            "setpoints with the gains file's PFC-O controller on the twin (with the run's load case) "
            "and on the gains' linear model (load-free), both started at the log's first reading, "
            "and print the position and command differences and the step metrics of every setpoint "
            "step side by side (measured, twin, linear, and their differences); --plot writes a "
            "figure per log. The load case comes from the log's manifest entry; --load-kg and "
            "--orientation give it for a log outside any manifest."
        ),
    )
    p.add_argument("logs", nargs="+", metavar="LOG", help="measured closed-loop raw logs (CSV)")
    common.add_gains_option(p)
    p.add_argument("--rig", default=None, metavar="RIG.json",
                   help="the twin to predict with (pneusid rig calibrate); default: the shipped twin "
                        "calibrated to the paper's Tables 2-4")
    p.add_argument("--load-kg", type=float, default=None,
                   help=f"load on the rod, kg, 0..{common.MAX_LOAD_KG:g}, for logs outside a manifest")
    p.add_argument("--orientation", choices=ORIENTATIONS, default=None,
                   help="mounting, for logs outside a manifest (default horizontal)")
    p.add_argument("--seed", type=int, default=0, help="twin's pressure-noise seed, an integer >= 0")
    p.add_argument("--plot", default=None, metavar="DIR",
                   help="write <run>.check.png (position and command, measured and predicted) into DIR")
    common.add_force_unsafe_option(p, what="replay")
    common.add_json_option(p)
    p.set_defaults(func=_check_run)


def _check_run(args: argparse.Namespace) -> int:
    from pneusid import _validate as v
    from pneusid.checkrun import PREDICTIONS, check_run, write_check_figure
    from pneusid.metrics import format_metric

    gains = common.read_gains_option(args.gains)
    load = None if args.load_kg is None else v.real(args.load_kg, "--load-kg", minimum=0.0,
                                                      maximum=common.MAX_LOAD_KG)
    seed = v.seed(args.seed, "--seed")
    if not args.force_unsafe:
        from pneusid.gains import refuse_unsafe

        refuse_unsafe(gains, what="replay it", force="--force-unsafe")
    checks = [check_run(path, gains, twin=args.rig, load_kg=load, orientation=args.orientation, seed=seed,
                        allow_unsafe=args.force_unsafe) for path in args.logs]
    figures = {c.label: (None if args.plot is None else write_check_figure(c, args.plot)) for c in checks}
    if args.json:
        common.print_json({
            "gains": str(args.gains), "rig": args.rig,
            "runs": [{"log": str(c.measured.path), "run": c.label, "load_kg": c.load_kg,
                      "orientation": c.orientation, "exact": c.exact,
                      "errors": c.errors.to_dict(orient="index"),
                      "metrics": c.metrics.to_dict(orient="records"), "figure": figures[c.label]}
                     for c in checks],
        })
        return 0
    twin = args.rig or "the shipped twin"
    for c in checks:
        print(f"{c.label} ({c.measured.path}): {c.load_kg:g} kg, {c.orientation}; replayed with {args.gains} "
              f"on {twin} and on the linear model (load-free)")
        for name in PREDICTIONS:
            e = c.errors.loc[name]
            print(f"  {name:<7} predicted - measured: position RMS {e.position_rms_mm:.3f} mm "
                  f"(max {e.position_max_mm:.3f} mm), command RMS {e.u_rms_pwm:.1f} PWM "
                  f"(max {e.u_max_pwm:.1f} PWM)")
        if c.exact:
            print("  the twin's prediction equals the run sample for sample")
        print(f"  {'step':<16} {'metric':<27} {'measured':>14} {'twin':>14} {'twin-meas':>10} "
              f"{'linear':>14} {'lin-meas':>10}")
        for row in c.metrics.itertuples(index=False):
            text = {k: format_metric(row.metric, getattr(row, k), definition=False)
                    for k in ("measured", *PREDICTIONS)}
            diff = {k: getattr(row, f"{k}_minus_measured") for k in PREDICTIONS}
            print(f"  {row.r_from_mm:g}->{row.r_to_mm:g} mm".ljust(18) + f"{row.metric:<27} "
                  f"{text['measured']:>14} {text['twin']:>14} {_signed(diff['twin']):>10} "
                  f"{text['linear']:>14} {_signed(diff['linear']):>10}")
        if figures[c.label] is not None:
            print(f"  figure written to {figures[c.label]}")
    return 0


def _signed(x: float) -> str:
    return "n/a" if x != x else f"{x:+.3g}"
