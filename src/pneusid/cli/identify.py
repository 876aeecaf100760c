"""``pneusid identify``: fit an ARX model to a raw log and write the model JSON."""

from __future__ import annotations

import argparse

from pneusid.cli import _common as common

__all__ = ["HELP", "register"]

HELP = "fit an ARX model to a raw log; print its validation figures; write the model JSON"


def register(subparsers) -> None:
    """Add the ``identify`` subcommand to `subparsers`."""
    p = subparsers.add_parser(
        "identify",
        help=HELP,
        description=(
            "Least-squares ARX(na, nb, nk) fit of position_mm to u_pwm (MATLAB arx conventions). "
            "Figures are computed on the validation log when one is given, else on the "
            "estimation log."
        ),
    )
    p.add_argument("log", metavar="LOG.csv", help="estimation log (pneusid raw-log CSV, UTF-8)")
    p.add_argument("--na", type=int, required=True, help="number of poles (>= 1)")
    p.add_argument("--nb", type=int, required=True, help="number of B coefficients (>= 1)")
    p.add_argument("--nk", type=int, required=True, help="input delay in samples (>= 1)")
    p.add_argument("--validate", metavar="VAL.csv", help="validation log")
    p.add_argument("--detrend", choices=("none", "mean", "linear"), default="none",
                   help="remove the mean or a line from each log first (default: none)")
    p.add_argument("--horizon", type=int, default=1,
                   help="k of the k-step prediction fit, 1 <= k < samples of the data (default 1)")
    common.add_json_option(p)
    common.add_output_option(p, metavar="MODEL.json", default="model.json",
                             help="model file to write (default: model.json)")
    p.set_defaults(func=_identify)


def _summary(result, model_file: str) -> dict:
    fig = result.figures
    c = fig.criteria
    return {
        "data": "validation" if result.validation is not None else "estimation",
        "na": result.na, "nb": result.nb, "nk": result.nk,
        "a": result.a, "b": result.b,
        "ts": result.ts_s,
        "fit_percent": fig.fit_percent,
        "prediction_fit_percent": fig.prediction_fit_percent,
        "prediction_horizon": fig.prediction_horizon,
        "loss": c.loss, "fpe": c.fpe, "aic": c.aic, "naic": c.naic,
        "aicc": c.aicc, "bic": c.bic, "n_samples": fig.n_samples,
        "poles": common.pole_pairs(result.poles),
        "zeros": common.pole_pairs(result.zeros),
        "stable": result.stable,
        "dc_gain": result.dc_gain,
        "residual_whiteness_pass": fig.residual_test.auto_pass,
        "residual_independence_pass": fig.residual_test.cross_pass,
        "model_file": model_file,
    }


def _table(s: dict, result) -> str:
    verdict = lambda ok: "pass" if ok else "FAIL"  # noqa: E731
    rows = [
        ("structure", f"ARX(na={s['na']}, nb={s['nb']}, nk={s['nk']}), Ts = {s['ts']:g} s"),
        ("a", " ".join(f"{v:.6g}" for v in s["a"])),
        ("b", " ".join(f"{v:.6g}" for v in s["b"])),
        ("figures on", f"{s['data']} data ({s['n_samples']} samples)"),
        ("fit (free run) %", f"{s['fit_percent']:.2f}"),
        (f"fit ({s['prediction_horizon']}-step) %", f"{s['prediction_fit_percent']:.2f}"),
        ("loss V", f"{s['loss']:.6g}"),
        ("FPE", f"{s['fpe']:.6g}"),
        ("AIC", f"{s['aic']:.6g}"),
        ("nAIC", f"{s['naic']:.6g}"),
        ("BIC", f"{s['bic']:.6g}"),
        ("poles", common.poles_text(result.poles)),
        ("zeros", common.poles_text(result.zeros)),
        ("stable", "yes" if s["stable"] else "no"),
        ("DC gain", f"{result.dc_gain:.6g}"),
        ("residual whiteness (99 %)", verdict(s["residual_whiteness_pass"])),
        ("input-residual independence (99 %)", verdict(s["residual_independence_pass"])),
        ("model written to", s["model_file"]),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def _check_orders(args: argparse.Namespace) -> None:
    from pneusid import _validate as v

    for option in ("na", "nb", "nk"):
        v.integer(getattr(args, option), f"--{option}", minimum=1)


def _check_horizon(horizon: int, log, which: str) -> int:
    from pneusid import _validate as v
    from pneusid.errors import ParameterError

    h = v.integer(horizon, "--horizon", minimum=1)
    if h >= len(log):
        raise ParameterError(f"--horizon {h} is not shorter than the {which} data ({log.path}: {len(log)} "
                             f"samples); expected 1 <= --horizon < {len(log)}")
    return h


def _identify(args: argparse.Namespace) -> int:
    from pneusid.identify import arx
    from pneusid.logs import read_log
    from pneusid.modelfile import write_model

    _check_orders(args)
    output = common.output_path(args.output, "-o")  # refused before any work
    log = read_log(args.log)
    logs = [log]
    validation = None
    if args.validate:
        validation = read_log(args.validate)
        logs.append(validation)
    figures_on = log if validation is None else validation
    horizon = _check_horizon(args.horizon, figures_on, "estimation" if validation is None else "validation")
    result = arx(log, na=args.na, nb=args.nb, nk=args.nk,
                 detrend=None if args.detrend == "none" else args.detrend,
                 validation=validation, prediction_horizon=horizon)
    path = write_model(output, result, logs=logs)
    summary = _summary(result, str(path))
    if args.json:
        common.print_json(summary)
    else:
        print(_table(summary, result))
    return 0
