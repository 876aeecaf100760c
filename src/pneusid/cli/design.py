"""``pneusid design``: PFC law and observer for a model JSON, exported as gains JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

from pneusid.cli import _common as common
from pneusid.constants import PWM_LIMIT

__all__ = ["HELP", "register"]

HELP = "design the PFC-O law for a model and write the gains JSON"


def register(subparsers) -> None:
    """Add the ``design`` subcommand to `subparsers` (argparse sub-parsers action)."""
    from pneusid.pfc import FORMS

    p = subparsers.add_parser(
        "design",
        help=HELP,
        description=(
            "Design u = -K x̂ + beta r (PFC, Osman et al. 2015 eqs. 7-12) with an observer "
            "placed by pole assignment (eq. 13) for an identified model JSON; print K, beta, "
            "the poles and the robustness margins, and write the gains JSON for the real-time target. "
            "The design gate refuses (exit 2, naming the pole) a design whose closed loop is unstable, "
            "whose dominant pole is not within the tolerance of lambda, or that rings, unless --force; "
            "a forced design is written with verdict 'unsafe', which codegen and controller() refuse "
            "without a second force. --disturbance-observer designs the offset-free PFC-O (an observer "
            "of the state and a constant input disturbance, removed by the law), with the hold band and "
            "input compensation as options."
        ),
    )
    common.add_model_option(p)
    p.add_argument("--lam", type=float, required=True, help="reference-trajectory factor, 0 < lam < 1")
    p.add_argument("--n1", type=int, required=True, help="coincidence point, samples")
    p.add_argument("--n2", type=int, default=None, help="optional second coincidence point (least squares)")
    common.add_observer_poles_option(p)
    common.add_offset_free_options(p)
    p.add_argument("--form", choices=FORMS, default="observable", help="state-space realisation")
    p.add_argument("--u-limit", type=float, default=PWM_LIMIT,
                   help=f"saturation, PWM counts, 0 < U_LIMIT <= {PWM_LIMIT:g} (default %(default)g)")
    common.add_output_option(p, metavar="GAINS.json", default=None, help="gains JSON to write")
    common.add_gate_options(p)
    p.add_argument("--force", action="store_true",
                   help="write a design that fails the design gate anyway, marked unsafe")
    common.add_json_option(p)
    p.set_defaults(func=_design)


def _design(args: argparse.Namespace) -> int:
    from pneusid.errors import UnsafeDesignError
    from pneusid.gains import design_gains, write_gains
    from pneusid.pfc import realize

    n1 = common.coincidence_point(args.n1, "--n1")
    n2 = None if args.n2 is None else common.coincidence_point(args.n2, "--n2", minimum=n1 + 1)
    u_limit = common.u_limit(args.u_limit)
    offset_free = common.offset_free_options(args)
    limits = common.gate_limits(args)
    case_options = common.load_case_options(args)
    if args.rig is not None and not Path(args.rig).is_file():
        raise FileNotFoundError(f"--rig {args.rig}: no such file")
    output = common.output_path(args.output, "-o")  # refused before any work
    model = common.read_model_option(args.model)
    common.check_compensation(model, args.model, offset_free)
    poles = common.observer_poles(args.observer_poles, realize(model, form=args.form).nstates)
    with common.option_names(lam="--lam"):  # λ is checked once, by design_pfc
        gains = design_gains(model, lam=args.lam, n1=n1, n2=n2, form=args.form, observer_poles=poles,
                             u_limit=u_limit, provenance={"model_file": args.model}, force=args.force,
                             limits=limits, **offset_free)
    design, observer, verdict, robustness = gains.design, gains.observer, gains.verdict, gains.robustness
    if not verdict.safe and not gains.forced:
        raise UnsafeDesignError(
            f"design lambda = {design.lam:g}, n1 = {n1} on {args.model} refused: " + "; ".join(verdict.reasons)
            + "; choose another lambda/n1 (pneusid tune), or --force to write it marked unsafe"
        )
    cases = cost = not_run = None
    if case_options is not None and verdict.safe:  # an unsafe design is not run on the twin
        from pneusid.fitness import twin_mismatch

        not_run = twin_mismatch(gains, args.rig)
    if case_options is not None and verdict.safe and not_run is None:
        from pneusid.fitness import check_load_cases, compare_with_plain, features_text

        (cases,) = check_load_cases([gains], rig=args.rig, options=case_options)
        notes = [cases.summary()]
        if features_text(gains):  # each optional feature measured against plain PFC-O on the twins
            cost = compare_with_plain(gains, rig=args.rig)
            notes.append(cost.lines()[0])
        gains = gains.with_provenance({"notes": "; ".join(notes)})
    written = None if output is None else write_gains(output, gains)
    if args.json:
        common.print_json({
            "model": str(args.model),
            "form": design.form,
            "lam": design.lam,
            "n1": design.n1,
            "n2": design.n2,
            "K": design.K,
            "beta": design.beta,
            "closed_loop_poles": common.pole_pairs(design.closed_loop_poles),
            "Kob": observer.Kob,
            "observer_poles": common.pole_pairs(observer.poles),
            "disturbance_observer": bool(observer.disturbance),
            "hold_band_mm": gains.hold_band_mm,
            "input_compensation": None if gains.compensation is None else gains.compensation.as_dict(),
            "u_limit": u_limit,
            "verdict": {"status": verdict.status, "reasons": list(verdict.reasons), "forced": gains.forced,
                        "thresholds": limits},
            "load_cases": None if cases is None else cases.as_dict(),
            "load_cases_not_run": not_run,
            "against_plain_pfco": None if cost is None else {
                "features": cost.features, "no_worse": cost.no_worse, "n_draws": cost.n_draws,
                "cases": cost.table.to_dict("records")},
            "robustness": {loop: m.as_dict() for loop, m in robustness.items()},
            "gains_file": written,
        })
    else:
        n2_text = "" if design.n2 is None else f", n2 = {design.n2}"
        what = "offset-free PFC-O" if observer.disturbance else "PFC-O"
        print(f"{what} design for {args.model} ({design.form} realisation, Ts = {design.ts_s:g} s)")
        print(f"  lambda = {design.lam:g}, n1 = {design.n1}{n2_text}, saturation ±{u_limit:g} {gains.model.input_unit}")
        print(f"  K = [{', '.join(f'{v:.6g}' for v in design.K)}]")
        print(f"  beta = {design.beta:.6g}")
        print(f"  closed-loop poles eig(A - B K) = {common.poles_text(design.closed_loop_poles)}")
        if observer.disturbance:
            print(f"  Kob = [{', '.join(f'{v:.6g}' for v in observer.Kob)}] (the last: the disturbance estimate d̂)")
            print(f"  observer poles eig(A_a - Kob C_a) of the model augmented with d = "
                  f"{common.poles_text(observer.poles)} (disturbance pole requested "
                  f"{complex(observer.requested_poles[-1]).real:g}); u = -K x̂ + beta r - d̂")
        else:
            print(f"  Kob = [{', '.join(f'{v:.6g}' for v in observer.Kob)}]")
            print(f"  observer poles eig(A - Kob C) = {common.poles_text(observer.poles)}")
        if gains.hold_band_mm > 0:
            print(f"  hold band: valves shut while |r - y| < {gains.hold_band_mm:g} mm")
        if gains.compensation is not None:
            c = gains.compensation.as_dict()
            print(f"  input compensation: u0 = {c['u0_pwm']:g} PWM, input map "
                  f"{'identity' if c['nonlinearity'] is None else c['nonlinearity']}")
        for line in common.margins_lines(robustness) + common.verdict_lines(verdict, forced=gains.forced,
                                                                          load_cases=cases):
            print(line)
        if not_run is not None:
            print(f"  load cases: not run: {not_run}; give --rig a twin of the plant the model is of, or "
                  "--no-load-cases")
        if cost is not None:
            for line in cost.lines():
                print(f"  {line}")
        if written is not None:
            print(f"  gains written to {written}")
    return 0
