"""``pneusid design``: PFC law and observer for a model JSON, exported as gains JSON."""

from __future__ import annotations

import argparse
import json

__all__ = ["register"]


def register(subparsers) -> None:
    """Add the ``design`` subcommand to `subparsers` (argparse sub-parsers action)."""
    from pneusid.observer import PAPER_OBSERVER_POLES
    from pneusid.pfc import FORMS

    p = subparsers.add_parser(
        "design",
        help="design the PFC-O law for a model and write the gains JSON",
        description=(
            "Design u = -K x̂ + beta r (PFC, Osman et al. 2015 eqs. 7-12) with an observer "
            "placed by pole assignment (eq. 13) for an identified model JSON; print K, beta "
            "and the poles, and write the gains JSON for the real-time target."
        ),
    )
    p.add_argument("--model", required=True, metavar="MODEL.json", help="model JSON (pneusid identify)")
    p.add_argument("--lam", type=float, required=True, help="reference-trajectory factor, 0 < lam < 1")
    p.add_argument("--n1", type=int, required=True, help="coincidence point, samples")
    p.add_argument("--n2", type=int, default=None, help="optional second coincidence point (least squares)")
    p.add_argument(
        "--observer-poles", type=float, nargs="+", default=list(PAPER_OBSERVER_POLES), metavar="P",
        help="observer poles inside the unit circle (default: the paper's %(default)s)",
    )
    p.add_argument("--form", choices=FORMS, default="observable", help="state-space realisation")
    p.add_argument("--u-limit", type=float, default=255.0, help="saturation, PWM counts (default 255)")
    p.add_argument("-o", "--output", metavar="GAINS.json", default=None, help="gains JSON to write")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_design)


def _poles_text(poles) -> str:
    return ", ".join(f"{complex(p).real:.6g}" if complex(p).imag == 0 else f"{complex(p):.6g}" for p in poles)


def _pairs(poles) -> list:
    return [[float(complex(p).real), float(complex(p).imag)] for p in poles]


def _design(args: argparse.Namespace) -> int:
    from pneusid.gains import write_gains
    from pneusid.modelfile import read_model
    from pneusid.observer import design_observer
    from pneusid.pfc import design_pfc

    model = read_model(args.model)
    design = design_pfc(model, lam=args.lam, n1=args.n1, n2=args.n2, form=args.form)
    observer = design_observer(design.A, design.C, args.observer_poles)
    written = None
    if args.output is not None:
        written = write_gains(
            args.output, design, observer, model=model,
            provenance={"model_file": args.model}, u_limit=args.u_limit,
        )
    if args.json:
        print(json.dumps({
            "model": str(args.model),
            "form": design.form,
            "lam": design.lam,
            "n1": design.n1,
            "n2": design.n2,
            "K": [float(v) for v in design.K],
            "beta": design.beta,
            "closed_loop_poles": _pairs(design.closed_loop_poles),
            "Kob": [float(v) for v in observer.Kob],
            "observer_poles": _pairs(observer.poles),
            "gains_file": None if written is None else str(written),
        }, indent=2))
    else:
        n2 = "" if design.n2 is None else f", n2 = {design.n2}"
        print(f"PFC-O design for {args.model} ({design.form} realisation, Ts = {design.ts_s:g} s)")
        print(f"  lambda = {design.lam:g}, n1 = {design.n1}{n2}")
        print(f"  K = [{', '.join(f'{v:.6g}' for v in design.K)}]")
        print(f"  beta = {design.beta:.6g}")
        print(f"  closed-loop poles eig(A - B K) = {_poles_text(design.closed_loop_poles)}")
        print(f"  Kob = [{', '.join(f'{v:.6g}' for v in observer.Kob)}]")
        print(f"  observer poles eig(A - Kob C) = {_poles_text(observer.poles)}")
        if written is not None:
            print(f"  gains written to {written}")
    return 0
