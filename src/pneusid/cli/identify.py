"""``pneusid identify``: fit an ARX model to a raw log and write the model JSON."""

from __future__ import annotations

import argparse
import json
import math

__all__ = ["register"]


def register(subparsers) -> None:
    """Add the ``identify`` subcommand to `subparsers`."""
    p = subparsers.add_parser(
        "identify",
        help="fit an ARX model to a raw log; print its validation figures; write the model JSON",
        description=(
            "Least-squares ARX(na, nb, nk) fit of position_mm to u_pwm (MATLAB arx conventions). "
            "Figures are computed on the validation log when one is given, else on the "
            "estimation log."
        ),
    )
    p.add_argument("log", metavar="LOG.csv", help="estimation log (pneusid raw-log CSV)")
    p.add_argument("--na", type=int, required=True, help="number of poles (>= 1)")
    p.add_argument("--nb", type=int, required=True, help="number of B coefficients (>= 1)")
    p.add_argument("--nk", type=int, required=True, help="input delay in samples (>= 1)")
    p.add_argument("--validate", metavar="VAL.csv", help="validation log")
    p.add_argument("--detrend", choices=("none", "mean", "linear"), default="none",
                   help="remove the mean or a line from each log first (default: none)")
    p.add_argument("--horizon", type=int, default=1,
                   help="k of the k-step prediction fit (default 1)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("-o", "--output", metavar="MODEL.json", default="model.json",
                   help="model file to write (default: model.json)")
    p.set_defaults(func=_identify)


def _summary(result, model_file: str) -> dict:
    fig = result.figures
    c = fig.criteria
    pairs = lambda z: [[float(v.real), float(v.imag)] for v in z]  # noqa: E731
    finite = lambda v: float(v) if math.isfinite(v) else None  # noqa: E731
    return {
        "data": "validation" if result.validation is not None else "estimation",
        "na": result.na, "nb": result.nb, "nk": result.nk,
        "a": [float(v) for v in result.a],
        "b": [float(v) for v in result.b],
        "ts": result.ts_s,
        "fit_percent": fig.fit_percent,
        "prediction_fit_percent": fig.prediction_fit_percent,
        "prediction_horizon": fig.prediction_horizon,
        "loss": c.loss, "fpe": c.fpe, "aic": c.aic, "naic": c.naic,
        "aicc": finite(c.aicc), "bic": c.bic, "n_samples": fig.n_samples,
        "poles": pairs(result.poles),
        "zeros": pairs(result.zeros),
        "stable": result.stable,
        "dc_gain": finite(result.dc_gain),
        "residual_whiteness_pass": fig.residual_test.auto_pass,
        "residual_independence_pass": fig.residual_test.cross_pass,
        "model_file": model_file,
    }


def _fmt_complex(z) -> str:
    # Six significant digits: a near-integrating pole at 1.0002 must not print as "1".
    return ", ".join(f"{v.real:.6g}" if abs(v.imag) < 1e-12 else f"{v.real:.6g}{v.imag:+.6g}j" for v in z)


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
        ("poles", _fmt_complex(result.poles)),
        ("zeros", _fmt_complex(result.zeros)),
        ("stable", "yes" if s["stable"] else "no"),
        ("DC gain", f"{result.dc_gain:.6g}"),
        ("residual whiteness (99 %)", verdict(s["residual_whiteness_pass"])),
        ("input-residual independence (99 %)", verdict(s["residual_independence_pass"])),
        ("model written to", s["model_file"]),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def _identify(args: argparse.Namespace) -> int:
    from pneusid.identify import arx
    from pneusid.logs import read_log
    from pneusid.modelfile import write_model

    log = read_log(args.log)
    logs = [log]
    validation = None
    if args.validate:
        validation = read_log(args.validate)
        logs.append(validation)
    result = arx(log, na=args.na, nb=args.nb, nk=args.nk,
                 detrend=None if args.detrend == "none" else args.detrend,
                 validation=validation, prediction_horizon=args.horizon)
    path = write_model(args.output, result, logs=logs)
    summary = _summary(result, str(path))
    if args.json:
        print(json.dumps(summary))
    else:
        print(_table(summary, result))
    return 0
