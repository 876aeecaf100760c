"""``pneusid tune``: the λ/n1 grid on a model JSON, and the design a rule selects."""

from __future__ import annotations

import argparse

from pneusid.cli import _common as common

__all__ = ["HELP", "register"]

HELP = "evaluate the lambda/n1 grid of PFC-O designs and select one"

_TABLE_COLUMNS = ["lam", "n1", "dominant_abs", "dist_to_lam", "ms", "iae_mm_s", "overshoot_percent",
                  "rise_time_s", "settling_time_s", "peak_abs_u"]
# Decimals of the columns that are not step metrics (those round by metrics.METRIC_DECIMALS).
_DESIGN_DECIMALS = {"lam": 2, "n1": 0, "dominant_abs": 4, "dist_to_lam": 4, "ms": 3}


def register(subparsers) -> None:
    """Add the ``tune`` subcommand to `subparsers` (argparse sub-parsers action)."""
    from pneusid.tuning import RULES

    p = subparsers.add_parser(
        "tune",
        help=HELP,
        description=(
            "Simulate every PFC-O design of the grid lambda = 0.05..0.95 (step 0.05), "
            "n1 = 1..N1_MAX on the model, saturated, in one batch (Osman et al. 2015, "
            "section 4.1), and print the design the rule selects with a short table, its robustness "
            "margins and its design-gate verdict; the rules only admit designs that pass the gate "
            "(stable, no ringing, dominant pole near lambda), and --max-ms bounds the sensitivity peak. "
            "-o writes the selected design's gains JSON (as pneusid design would)."
        ),
    )
    common.add_model_option(p)
    p.add_argument("--lam-chosen", type=float, default=0.95, help="lambda of the paper's rule (default 0.95)")
    p.add_argument("--n1-max", type=int, default=30, help="largest coincidence point (default 30)")
    p.add_argument("--rule", choices=RULES, default="paper", help="selection rule (default paper)")
    common.add_observer_poles_option(p)
    common.add_step_option(p)
    common.add_duration_option(p, default=18.0, max_samples=common.MAX_TUNE_SAMPLES)
    p.add_argument("--top", type=int, default=5, help="rows of the table printed, >= 1 (default 5)")
    p.add_argument("--max-ms", type=float, default=None,
                   help="admit only designs whose PFC-O sensitivity peak Ms is at most this (e.g. 2)")
    common.add_output_option(p, metavar="GAINS.json", default=None,
                             help="write the selected design's gains JSON")
    common.add_json_option(p)
    p.set_defaults(func=_tune)


def _row_dict(row) -> dict:
    return {key: common.jsonable(value) for key, value in row.items()}


def _cell(column: str, value) -> str:
    from pneusid.metrics import METRIC_DECIMALS, round_metric

    v = float(value)
    if v != v:
        return "–"
    if column in METRIC_DECIMALS:
        return f"{round_metric(column, v):.{METRIC_DECIMALS[column]}f}"
    return f"{round(v, _DESIGN_DECIMALS[column]) + 0.0:.{_DESIGN_DECIMALS[column]}f}"


def _tune(args: argparse.Namespace) -> int:
    from pneusid import _validate as v
    from pneusid.gains import gains_verdict, write_gains
    from pneusid.metrics import DEFAULT_METRIC_OPTIONS, format_metric
    from pneusid.observer import design_observer
    from pneusid.pfc import design_pfc
    from pneusid.robustness import design_margins
    from pneusid.tuning import rank, tune_grid

    lam_chosen = common.lam(args.lam_chosen, "--lam-chosen")
    n1_max = common.coincidence_point(args.n1_max, "--n1-max")
    step = common.step_mm(args.step)
    top_n = v.integer(args.top, "--top", minimum=1)
    max_ms = None if args.max_ms is None else v.real(args.max_ms, "--max-ms", minimum=1.0)
    output = common.output_path(args.output, "-o")  # refused before any work
    model = common.read_model_option(args.model, stable=True)
    duration = common.duration_s(args.duration, "--duration", ts_s=model.ts_s,
                                 max_samples=common.MAX_TUNE_SAMPLES)
    poles = common.observer_poles(args.observer_poles, len(model.transfer_function().poles()))
    df = tune_grid(model, n1_max=n1_max, chosen_lam=lam_chosen, observer_poles=poles,
                   step_mm=step, duration_s=duration, options=DEFAULT_METRIC_OPTIONS)
    ranked = rank(df, args.rule, chosen_lam=lam_chosen, max_ms=max_ms)
    row = ranked.iloc[0]
    top = ranked.head(top_n)
    # the selected design itself, as pneusid design computes it (the same law, pfc.pfc_gains)
    design = design_pfc(model, lam=float(row["lam"]), n1=int(row["n1"]))
    observer = design_observer(design.A, design.C, poles)
    verdict = gains_verdict(design, observer, model=model)
    robustness = design_margins(design, observer)
    written = None
    if output is not None:
        written = write_gains(output, design, observer, model=model, provenance={
            "model_file": args.model, "source": f"pneusid tune: rule {args.rule!r}, lambda chosen {lam_chosen:g}, "
                                                f"n1 <= {n1_max}"})
    if args.json:
        common.print_json({
            "model": str(args.model), "rule": args.rule, "lam_chosen": lam_chosen,
            "n_designs": len(df), "n_stable": int(df["stable"].sum()),
            "metric_options": DEFAULT_METRIC_OPTIONS.as_dict(),
            "selected": _row_dict(row),
            "verdict": {"status": verdict.status, "reasons": list(verdict.reasons)},
            "robustness": {loop: m.as_dict() for loop, m in robustness.items()},
            "top": [_row_dict(r) for _, r in top[_TABLE_COLUMNS].iterrows()],
            "gains_file": written,
        })
        return 0
    print(f"PFC-O tuning grid for {args.model}: {len(df)} designs "
          f"({int(df['stable'].sum())} stable), {step:g} mm step, {duration:g} s, "
          f"saturated at ±{df.attrs['u_limit']:g}")
    print(f"rule {args.rule!r}" + (f" (lambda = {lam_chosen:g})" if args.rule == "paper" else ""))
    gains = ", ".join(f"{row[k]:.6g}" for k in row.index if k.startswith("K_"))
    print(f"selected: lambda = {row['lam']:g}, n1 = {int(row['n1'])}, K = [{gains}], "
          f"beta = {row['beta']:.6g}")
    shown = ", ".join(f"{label} = {format_metric(m, row[m], definition=False)}" for label, m in (
        ("IAE", "iae_mm_s"), ("overshoot", "overshoot_percent"), ("rise", "rise_time_s"),
        ("settling", "settling_time_s")))
    print(f"  dominant pole |p| = {row['dominant_abs']:.6g}, {shown}")
    for line in common.margins_lines(robustness) + common.verdict_lines(verdict):
        print(line)
    print(f"  metrics: {DEFAULT_METRIC_OPTIONS.describe()}")
    print(top[_TABLE_COLUMNS].to_string(index=False, formatters={c: (lambda x, c=c: _cell(c, x))
                                                                    for c in _TABLE_COLUMNS}))
    if written is not None:
        print(f"gains of the selected design written to {written}")
    return 0
