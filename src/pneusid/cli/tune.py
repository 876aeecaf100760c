"""``pneusid tune``: the λ/n1 grid on a model JSON, and the design a rule selects."""

from __future__ import annotations

import argparse
import json

__all__ = ["register"]

_TABLE_COLUMNS = ["lam", "n1", "dominant_abs", "dist_to_lam", "iae_mm_s", "overshoot_percent",
                  "rise_time_s", "settling_time_s", "peak_abs_u"]


def register(subparsers) -> None:
    """Add the ``tune`` subcommand to `subparsers` (argparse sub-parsers action)."""
    from pneusid.observer import PAPER_OBSERVER_POLES
    from pneusid.tuning import RULES

    p = subparsers.add_parser(
        "tune",
        help="evaluate the lambda/n1 grid of PFC-O designs and select one",
        description=(
            "Simulate every PFC-O design of the grid lambda = 0.05..0.95 (step 0.05), "
            "n1 = 1..N1_MAX on the model, saturated, in one batch (Osman et al. 2015, "
            "section 4.1), and print the design the rule selects with a short table."
        ),
    )
    p.add_argument("--model", required=True, metavar="MODEL.json", help="model JSON (pneusid identify)")
    p.add_argument("--lam-chosen", type=float, default=0.95, help="lambda of the paper's rule (default 0.95)")
    p.add_argument("--n1-max", type=int, default=30, help="largest coincidence point (default 30)")
    p.add_argument("--rule", choices=RULES, default="paper", help="selection rule (default paper)")
    p.add_argument("--observer-poles", type=float, nargs="+", default=list(PAPER_OBSERVER_POLES),
                   metavar="P", help="observer poles (default: the paper's %(default)s)")
    p.add_argument("--step", type=float, default=100.0, help="step size of the evaluation, mm (default 100)")
    p.add_argument("--duration", type=float, default=18.0, help="simulated time, s (default 18)")
    p.add_argument("--top", type=int, default=5, help="rows of the table printed (default 5)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_tune)


def _row_dict(row) -> dict:
    out = {}
    for key, value in row.items():
        if isinstance(value, complex):
            out[key] = [value.real, value.imag]
        elif hasattr(value, "item"):
            value = value.item()
            out[key] = [value.real, value.imag] if isinstance(value, complex) else value
        else:
            out[key] = value
    return out


def _tune(args: argparse.Namespace) -> int:
    from pneusid.modelfile import read_model
    from pneusid.tuning import rank, tune_grid

    model = read_model(args.model)
    df = tune_grid(model, n1_max=args.n1_max, chosen_lam=args.lam_chosen,
                   observer_poles=args.observer_poles, step_mm=args.step,
                   duration_s=args.duration)
    ranked = rank(df, args.rule, chosen_lam=args.lam_chosen)
    row = ranked.iloc[0]
    top = ranked.head(max(args.top, 0))
    if args.json:
        print(json.dumps({
            "model": str(args.model), "rule": args.rule, "lam_chosen": args.lam_chosen,
            "n_designs": len(df), "n_stable": int(df["stable"].sum()),
            "selected": _row_dict(row),
            "top": [_row_dict(r) for _, r in top[_TABLE_COLUMNS].iterrows()],
        }, indent=2))
        return 0
    print(f"PFC-O tuning grid for {args.model}: {len(df)} designs "
          f"({int(df['stable'].sum())} stable), {args.step:g} mm step, {args.duration:g} s, "
          f"saturated at ±{df.attrs['u_limit']:g}")
    print(f"rule {args.rule!r}" + (f" (lambda = {args.lam_chosen:g})" if args.rule == "paper" else ""))
    gains = ", ".join(f"{row[k]:.6g}" for k in row.index if k.startswith("K_"))
    print(f"selected: lambda = {row['lam']:g}, n1 = {int(row['n1'])}, K = [{gains}], "
          f"beta = {row['beta']:.6g}")
    print(f"  dominant pole |p| = {row['dominant_abs']:.6g}, IAE = {row['iae_mm_s']:.4g} mm·s, "
          f"overshoot = {row['overshoot_percent']:.3g} %, rise = {row['rise_time_s']:.3g} s, "
          f"settling = {row['settling_time_s']:.3g} s")
    print(top[_TABLE_COLUMNS].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0
