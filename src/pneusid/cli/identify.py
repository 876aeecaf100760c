"""``pneusid identify``: fit a model to a raw log (or any CSV), judge it, write the model JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

from pneusid.cli import _common as common

__all__ = ["HELP", "STRUCTURES", "register"]

HELP = ("fit an ARX, integrating ARX, OE, state-space, NARX, Hammerstein or friction-integrator model; print its "
        "figures and verdict; write the model JSON")

#: The choices of --structure (pneusid.model.STRUCTURES, without importing numpy at start-up, and the
#: friction integrator, whose model file holds its linear block).
STRUCTURES = ("arx", "arx-integrator", "oe", "ss", "narx", "hammerstein", "friction-integrator", "all")
# The order grid of --orders auto (MATLAB arxstruc/selstruc).
_GRID_NA, _GRID_NB, _GRID_NK = range(1, 7), range(1, 7), range(0, 4)
_RULES = ("aic", "mdl", "fit")
#: The choices of --input-unit/--output-unit (pneusid.ident.iddata.UNITS, without importing numpy at start-up).
_UNITS = ("um", "mm", "m", "rad", "V", "PWM")
#: The foreign-data options: they need --input-col/--output-col.
_FOREIGN = ("time_col", "input_unit", "output_unit", "sep", "skip_rows", "group")


def register(subparsers) -> None:
    """Add the ``identify`` subcommand to `subparsers`."""
    p = subparsers.add_parser(
        "identify",
        help=HELP,
        description=(
            "Identify a model of the output from the input (MATLAB System Identification Toolbox "
            "conventions: arx, oe, compare, resid, arxstruc/selstruc) and judge it: accept, caution or reject, "
            "with the reasons. The data are a pneusid raw log (u_pwm -> position_mm) or, with --input-col and "
            "--output-col, any CSV with a header row. Figures on the validation data are named validation_*, "
            "those on the estimation data estimation_*."
        ),
    )
    p.add_argument("log", metavar="DATA", help="estimation data: a pneusid raw log, or with "
                   "--input-col/--output-col any CSV (UTF-8), MATLAB .mat (v4-v7.3) or LabVIEW .tdms file")
    p.add_argument("--input-col", metavar="U", help="input column, .mat variable or .tdms channel of foreign "
                   "data, named as in the file (any range, not only ±255); a column of a .mat matrix as "
                   "NAME[:,k] (0-based) or NAME(:,k) (1-based)")
    p.add_argument("--output-col", metavar="Y", help="output column, variable or channel of foreign data")
    p.add_argument("--ts", type=float, metavar="S", help="sample time in s (foreign data without a time column "
                   "need it; for a raw log it must agree with the log's)")
    p.add_argument("--time-col", metavar="NAME", help="time column/variable/channel of foreign data (default the "
                   "first of time_s, time, t, Time; a .tdms waveform's wf_increment otherwise)")
    p.add_argument("--time-unit", choices=("s", "ms", "us"), default="s",
                   help="unit of the time column (default s)")
    p.add_argument("--input-unit", choices=_UNITS, metavar="UNIT",
                   help=f"unit of the input column ({'|'.join(_UNITS)}); um and m are converted to mm")
    p.add_argument("--output-unit", choices=_UNITS, metavar="UNIT",
                   help=f"unit of the output column ({'|'.join(_UNITS)}); um and m are converted to mm, the "
                   "rig's unit, which the model records")
    p.add_argument("--sep", metavar="C", help="CSV separator: one character, or tab (default sniffed among , ; tab | space)")
    p.add_argument("--skip-rows", type=int, metavar="N", help="CSV: lines above the column row (default detected: "
                   "the first line naming the columns, else the line after which every line is numbers)")
    p.add_argument("--group", metavar="NAME", help=".tdms: the group of the channels (needed when several have them)")
    p.add_argument("--structure", choices=STRUCTURES, default="arx",
                   help="model structure (default arx); arx-integrator imposes a pole at z = 1 and fits the "
                   "increments; oe and hammerstein fit the simulation error; ss is N4SID then the same "
                   "prediction-error refinement (MATLAB n4sid/ssest), its order --na or --orders auto; "
                   "friction-integrator: a positioning rod, its speed pole with Coulomb friction on the simulated "
                   "speed and an input offset (--nb the drive's coefficients, default 1; the model file holds the "
                   "linear block and the friction parameters); all: "
                   "every structure's orders searched on the estimation data, ranked by the free-run RMSE on "
                   "--validate, the best written")
    p.add_argument("--orders", choices=("auto",), help="'auto': choose na, nb, nk by the ARX order search "
                   f"(MATLAB arxstruc/selstruc over na {_GRID_NA.start}..{_GRID_NA.stop - 1}, nb "
                   f"{_GRID_NB.start}..{_GRID_NB.stop - 1}, nk {_GRID_NK.start}..{_GRID_NK.stop - 1}) instead of "
                   "--na/--nb/--nk")
    p.add_argument("--rule", choices=_RULES, default="aic", help="selstruc rule of --orders auto (default aic)")
    p.add_argument("--na", type=int, help="number of (free) poles: >= 1 for arx, >= 0 with an integrator or for "
                   "oe; for narx the output lags")
    p.add_argument("--nb", type=int, help="number of B coefficients (>= 1); for narx the input lags")
    p.add_argument("--nk", type=int, help="input delay in samples (>= 0; for narx 0 or 1, default 1)")
    p.add_argument("--integrator", action="store_true",
                   help="oe, hammerstein: impose a pole at z = 1 (a position output)")
    p.add_argument("--intercept", action="store_true",
                   help="arx, arx-integrator: estimate a constant, stored as the operating point (u0, y0)")
    p.add_argument("--linear", choices=("oe", "arx"), default="oe",
                   help="hammerstein: the linear block after the input map (default oe)")
    p.add_argument("--degree", type=int, default=2, help="narx: degree of the polynomial (default 2)")
    p.add_argument("--validate", metavar="VAL.csv", help="validation data (the same format and columns)")
    p.add_argument("--validate-input-col", metavar="U", dest="validate_input_col",
                   help="input column of the validation data when it is named otherwise (a benchmark file "
                        "holding both records: uVal beside uEst); default --input-col")
    p.add_argument("--validate-output-col", metavar="Y", dest="validate_output_col",
                   help="output column of the validation data (yVal beside yEst); default --output-col")
    p.add_argument("--detrend", choices=("none", "mean", "linear"), default="none",
                   help="remove the estimation data's mean or line from both data sets (default: none)")
    p.add_argument("--horizon", type=int, default=1,
                   help="k of the k-step prediction fit, 1 <= k < samples of the data (default 1)")
    p.add_argument("--plot", metavar="DIR", help="write the compare, resid and pole-zero figures into DIR as PNG")
    common.add_json_option(p)
    common.add_output_option(p, metavar="MODEL.json", default="model.json",
                             help="model file to write (default: model.json in the current folder)")
    p.add_argument("--force", action="store_true", help="replace an existing model file")
    p.set_defaults(func=_identify)


# --------------------------------------------------------------------------- checks (before any work)


def _check_options(args: argparse.Namespace) -> None:
    from pneusid import _validate as v
    from pneusid.errors import ParameterError

    if (args.input_col is None) != (args.output_col is None):
        given, missing = ("--input-col", "--output-col") if args.output_col is None else ("--output-col", "--input-col")
        raise ParameterError(f"{given} needs {missing} too: a foreign CSV is read by its input and output columns")
    if args.ts is not None:
        v.positive(args.ts, "--ts")
    if args.input_col is None:
        extra = [o for o in _FOREIGN if getattr(args, o) is not None] + (["time_unit"] if args.time_unit != "s" else [])
        if extra:
            raise ParameterError(f"--{extra[0].replace('_', '-')} applies to foreign data read by --input-col and "
                                 "--output-col; a pneusid raw log has its own columns and units")
    renamed = [o for o in ("validate_input_col", "validate_output_col") if getattr(args, o) is not None]
    if renamed and (args.validate is None or args.input_col is None):
        raise ParameterError(f"--{renamed[0].replace('_', '-')} names a column of foreign validation data: give "
                             "--validate and the estimation data's --input-col/--output-col too")
    given = [o for o in ("na", "nb", "nk") if getattr(args, o) is not None]
    if args.structure == "all":
        if args.validate is None:
            raise ParameterError("--structure all ranks the structures on validation data: give --validate VAL.csv")
        if given or args.orders is not None or args.integrator or args.intercept:
            extra = f"--{given[0]}" if given else ("--orders" if args.orders is not None else
                                                   "--integrator" if args.integrator else "--intercept")
            raise ParameterError(f"{extra} does not apply to --structure all: each structure's orders are searched")
        return
    if args.structure == "narx":
        if args.orders is not None:
            raise ParameterError("--orders auto does not apply to narx: FROLS chooses its terms; give --na/--nb "
                                 "(the output and input lags, default 2) instead")
        v.integer(args.na if args.na is not None else 2, "--na", minimum=1)
        v.integer(args.nb if args.nb is not None else 2, "--nb", minimum=1)
        v.integer(args.degree, "--degree", minimum=1)
        if args.nk is not None:
            v.integer(args.nk, "--nk", minimum=0, maximum=1)
    elif args.structure == "friction-integrator":
        extra = (["--orders"] if args.orders is not None else []) + [f"--{o}" for o in ("na", "nk")
                                                                      if getattr(args, o) is not None]
        if extra:
            raise ParameterError(f"{extra[0]} does not apply to friction-integrator: it has one speed pole and nk = 1; "
                                 "give --nb (the drive's coefficients, default 1) only")
        v.integer(args.nb if args.nb is not None else 1, "--nb", minimum=1)
    elif args.structure == "ss":
        if args.orders is not None and given:
            raise ParameterError(f"give --orders auto or --na (the state order), not both (got --{given[0]} too)")
        if args.orders is None:
            if args.na is None:
                raise ParameterError("ss needs --na (the state order) or --orders auto")
            v.integer(args.na, "--na", minimum=1)
        extra = [f"--{o}" for o in ("nb", "nk") if getattr(args, o) is not None]
        if extra:
            raise ParameterError(f"{extra[0]} does not apply to ss: a state-space model of order n has nb = n, nk = 1")
    elif args.orders is not None:
        if given:
            raise ParameterError(f"give --orders auto or --na/--nb/--nk, not both (got --{given[0]} too)")
    else:
        if len(given) < 3:
            missing = [f"--{o}" for o in ("na", "nb", "nk") if getattr(args, o) is None]
            raise ParameterError(f"{args.structure} needs --na, --nb and --nk (missing {', '.join(missing)}), "
                                 "or --orders auto")
        imposed = args.structure == "arx-integrator" or args.integrator
        minimum = 0 if (imposed or args.structure == "oe" or (args.structure == "hammerstein"
                                                              and args.linear == "oe")) else 1
        v.integer(args.na, "--na", minimum=minimum)
        v.integer(args.nb, "--nb", minimum=1)
        v.integer(args.nk, "--nk", minimum=0)
    if args.integrator and args.structure not in ("oe", "hammerstein"):
        raise ParameterError(f"--integrator applies to oe and hammerstein (use --structure arx-integrator for "
                             f"an integrating ARX); got --structure {args.structure}")
    if args.intercept and args.structure not in ("arx", "arx-integrator"):
        raise ParameterError(f"--intercept applies to arx and arx-integrator; got --structure {args.structure}")


def _check_horizon(horizon: int, n_samples: int, label: str, which: str) -> int:
    from pneusid import _validate as v
    from pneusid.errors import ParameterError

    h = v.integer(horizon, "--horizon", minimum=1)
    if h >= n_samples:
        raise ParameterError(f"--horizon {h} is not shorter than the {which} data ({label}: {n_samples} "
                             f"samples); expected 1 <= --horizon < {n_samples}")
    return h


def _read(path: str, args: argparse.Namespace, *, validation: bool = False):
    """IdData from a raw log (u_pwm -> position_mm) or, with --input-col/--output-col, from a CSV, .mat or .tdms
    (the validation data's columns renamed by --validate-input-col/--validate-output-col when given)."""
    from pneusid.errors import ParameterError
    from pneusid.ident.iddata import COLUMN_OPTIONS, from_log, read_data

    if args.input_col is not None:
        input_col, output_col, options = args.input_col, args.output_col, COLUMN_OPTIONS
        if validation:  # the validation record's columns, when named otherwise, and the options that named them
            if args.validate_input_col is not None:
                input_col, options = args.validate_input_col, ("--validate-input-col", options[1])
            if args.validate_output_col is not None:
                output_col, options = args.validate_output_col, (options[0], "--validate-output-col")
        return read_data(path, input_col=input_col, output_col=output_col, ts_s=args.ts,
                         time_col=args.time_col, time_unit=args.time_unit, input_unit=args.input_unit,
                         output_unit=args.output_unit, sep=args.sep, skip_rows=args.skip_rows, group=args.group,
                         column_options=options)
    if Path(path).suffix.lower() in (".mat", ".tdms"):
        raise ParameterError(f"{path}: a {Path(path).suffix} file is foreign data: name its input and output with "
                             "--input-col and --output-col")
    from pneusid.logs import read_log

    data = from_log(read_log(path))
    if args.ts is not None and abs(args.ts - data.ts_s) > 1e-9 * data.ts_s:
        raise ParameterError(f"--ts {args.ts:g} disagrees with the log's sample time {data.ts_s:g} s ({path})")
    return data


# --------------------------------------------------------------------------- the fit


def _auto_orders(data, validation, args) -> tuple[int, int, int, str]:
    """(na, nb, nk) by arxstruc/selstruc on the structure's own regression, and a line saying so."""
    from pneusid.ident import arxstruc, selstruc

    integrator = args.structure == "arx-integrator" or args.integrator
    table = arxstruc(data, na=range(0 if integrator else 1, _GRID_NA.stop), nb=_GRID_NB, nk=_GRID_NK,
                     validation=validation, detrend=args.detrend_kind, integrator=integrator)
    row = selstruc(table, args.rule)
    na, nb, nk = int(row.na), int(row.nb), int(row.nk)
    line = (f"selstruc {args.rule} over {len(table)} ARX structures{' with an integrator' if integrator else ''} "
            f"({'validation' if validation is not None else 'estimation'} losses): na={na}, nb={nb}, nk={nk}")
    return na, nb, nk, line


def _fit(data, validation, args, horizon):
    common_kw = dict(detrend=args.detrend_kind, validation=validation, prediction_horizon=horizon)
    s = args.structure
    if s == "narx":
        from pneusid.ident.polynomial_narx import narx

        # with validation data the number of terms is the one whose free run there is best (an
        # information criterion on the one-step error can keep terms that simulate badly)
        criterion = "aic" if validation is None else "simulation"
        return narx(data, ylag=args.na or 2, xlag=args.nb or 2, degree=args.degree,
                    nk=1 if args.nk is None else args.nk, criterion=criterion, **common_kw), None
    if s == "ss":
        from pneusid.ident.state_space import ss

        result = ss(data, order="auto" if args.orders == "auto" else args.na, **common_kw)
        line = None
        if args.orders == "auto":
            line = f"state order {result.order} by {result.order_rule}" + (
                " (" + ", ".join(f"{n}: {fit:.1f} %" for n, fit in result.order_fits.items()) + ")"
                if result.order_fits else "")
        return result, line
    if s == "friction-integrator":
        from pneusid.ident.friction import friction_integrator

        return friction_integrator(data, nb=args.nb or 1, **common_kw), None
    line = None
    if args.orders == "auto":
        na, nb, nk, line = _auto_orders(data, validation, args)
    else:
        na, nb, nk = args.na, args.nb, args.nk
    if s in ("arx", "arx-integrator"):
        from pneusid.ident import arx

        return arx(data, na=na, nb=nb, nk=nk, integrator=s == "arx-integrator", intercept=args.intercept,
                   **common_kw), line
    if s == "oe":
        from pneusid.ident.output_error import oe

        return oe(data, nf=na, nb=nb, nk=nk, integrator=args.integrator, **common_kw), line
    from pneusid.ident.block_oriented import hammerstein

    return hammerstein(data, na=na, nb=nb, nk=nk, linear=args.linear, integrator=args.integrator,
                       **common_kw), line


# --------------------------------------------------------------------------- output


def _summary(result, model_file: str, orders_line: str | None, plots: dict) -> dict:
    from pneusid.ident.modelfile import figures_to_dict, orders_of

    verdict = result.verdict
    return {
        "structure": result.structure,
        "orders": orders_of(result),
        "integrator": result.integrator,
        "a": result.a, "b": result.b, "ts": result.ts_s,
        "offsets": {"u0": result.offsets.u0, "y0": result.offsets.y0},
        "nonlinearity": None if result.nonlinearity is None else {
            "deadband_positive": result.nonlinearity.deadband_positive,
            "deadband_negative": result.nonlinearity.deadband_negative,
            "gain_positive": result.nonlinearity.gain_positive,
            "gain_negative": result.nonlinearity.gain_negative},
        "friction": None if not hasattr(result, "coulomb_level") else {
            "coulomb_level": result.coulomb_level, "input_offset": result.input_offset,
            "viscous_pole": result.viscous_pole, "speed_gain": result.speed_gain},
        "parameters": dict(zip(result.parameter_names, result.parameters)),
        "std_errors": dict(zip(result.parameter_names, result.std_errors)),
        "figures_on": result.figures_data,
        **figures_to_dict(result),
        "poles": common.pole_pairs(result.poles),
        "zeros": common.pole_pairs(result.zeros),
        "verdict": verdict.to_dict(),
        "orders_search": orders_line,
        "plots": {k: str(p) for k, p in plots.items()},
        "model_file": model_file,
    }


def _table(s: dict, result) -> str:
    from pneusid.ident.verdict import FIT_ACCEPT_PERCENT

    o = s["orders"]
    structure = f"{s['structure']}(na={o['na']}, nb={o['nb']}, nk={o['nk']})"
    if s["structure"] == "narx":
        how = "their number by the validation free run" if result.criterion == "simulation" else result.criterion
        structure = (f"narx(ylag={o['na']}, xlag={o['nb']}, nk={result.nk}, degree={result.degree}): "
                     f"{len(result.terms)} terms by FROLS, {how}")
    rows = [("structure", f"{structure}, Ts = {s['ts']:g} s")]
    if s["orders_search"]:
        rows.append(("orders", s["orders_search"]))
    rows += [
        ("a", " ".join(f"{x:.6g}" for x in s["a"])),
        ("b", " ".join(f"{x:.6g}" for x in s["b"])),
        ("operating point", f"u0 = {s['offsets']['u0']:.4g} {result.input_unit}, y0 = {s['offsets']['y0']:.4g} "
                            f"{result.output_unit}"),
    ]
    if s.get("friction"):
        f = s["friction"]
        rows.append(("friction", f"Coulomb level {f['coulomb_level']:.4g} {result.input_unit}, input offset "
                                 f"{f['input_offset']:.4g} {result.input_unit}, viscous pole {f['viscous_pole']:.6g}"))
    if s["nonlinearity"]:
        f = s["nonlinearity"]
        rows.append(("input map", f"deadband +{f['deadband_positive']:.3g} / -{f['deadband_negative']:.3g}, "
                                  f"gain +{f['gain_positive']:.4g} / -{f['gain_negative']:.4g}"))
    rows.append(("parameters (± 1 std)", "; ".join(f"{n} {x:.4g} ± {e:.2g}" for n, x, e in
                                                    zip(result.parameter_names, result.parameters,
                                                        result.std_errors))))
    for data in ("estimation", "validation"):
        if f"{data}_fit_percent" not in s:
            continue
        rows += [
            (f"{data} data", f"{s[f'{data}_n_samples']} samples"),
            (f"  {data}_fit_percent (free run)", f"{s[f'{data}_fit_percent']:.2f}"),
            (f"  {data}_prediction_fit_percent ({s['prediction_horizon']}-step)",
             f"{s[f'{data}_prediction_fit_percent']:.2f}"),
            (f"  {data}_loss / fpe", f"{s[f'{data}_loss']:.5g} / {s[f'{data}_fpe']:.5g}"),
            (f"  {data}_aic / bic", f"{s[f'{data}_aic']:.6g} / {s[f'{data}_bic']:.6g}"),
        ]
    rows += [
        ("poles", common.poles_text(result.poles) + ("  (z = 1 imposed)" if result.integrator else "")),
        ("zeros", common.poles_text(result.zeros)),
    ]
    v = s["verdict"]
    rows.append(("verdict", f"{v['status'].upper()} (fit threshold {FIT_ACCEPT_PERCENT:g} %, residual tests "
                            "at 99 %, MATLAB resid)"))
    rows += [("", f"- {reason}") for reason in v["reasons"]]
    for key, path in s["plots"].items():
        rows.append((f"figure {key}", path))
    rows.append(("model written to", s["model_file"]))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {val}" for k, val in rows)


def _identify(args: argparse.Namespace) -> int:
    from pneusid.errors import OutputPathError

    _check_options(args)
    args.detrend_kind = None if args.detrend == "none" else args.detrend
    output = common.output_path(args.output, "-o")  # refused before any work
    if output.exists() and not args.force:
        raise OutputPathError(f"-o {output}: a model file exists there already; give --force to replace it, or "
                              "-o another file")
    plot_dir = None
    if args.plot is not None:
        from pneusid._files import check_output_folder

        plot_dir = check_output_folder(args.plot, name="--plot")
    data = _read(args.log, args)
    inputs = [data]
    validation = None
    if args.validate:
        validation = _read(args.validate, args, validation=True)
        inputs.append(validation)
    figures_on = data if validation is None else validation
    horizon = _check_horizon(args.horizon, len(figures_on), str(figures_on.path),
                             "estimation" if validation is None else "validation")
    if args.structure == "all":
        return _identify_all(args, data, validation, output, plot_dir, inputs)
    result, orders_line = _fit(data, validation, args, horizon)
    from pneusid.ident.modelfile import write_model

    provenance = _provenance(data, validation)
    path = write_model(output, result, logs=[d.path for d in inputs], provenance=provenance,
                       overwrite=True)
    plots = {}
    if plot_dir is not None:
        from pneusid.ident.plot import write_plots

        plots = write_plots(result, plot_dir, u=figures_on.u, y=figures_on.y)
    summary = _summary(result, str(Path(path).resolve()), orders_line, plots)
    if args.json:
        common.print_json(summary)
    else:
        print(_table(summary, result))
    return 0


def _provenance(data, validation) -> dict:
    """The columns the model was fitted on (and judged on, when the validation data name theirs otherwise)."""
    out = {"input_column": data.input_name, "output_column": data.output_name}
    if validation is not None and (validation.input_name, validation.output_name) != (data.input_name,
                                                                                       data.output_name):
        out.update(validation_input_column=validation.input_name, validation_output_column=validation.output_name)
    return out


# --------------------------------------------------------------------------- --structure all

def _identify_all(args, data, validation, output, plot_dir, inputs) -> int:
    """Every structure's search on the same data, one table ranked by validation RMSE, the best written."""
    import sys

    from pneusid.ident.modelfile import write_model
    from pneusid.ident.search import rank_structures

    ranking = rank_structures(data, validation,
                              progress=None if args.json else lambda line: print(line, file=sys.stderr))
    best = ranking.best
    provenance = _provenance(data, validation)
    path = write_model(output, best.model, logs=[d.path for d in inputs], provenance=provenance, overwrite=True)
    plots = {}
    if plot_dir is not None:
        from pneusid._files import save_figure
        from pneusid.ident.plot import compare_figure

        fig = compare_figure(validation.u, validation.y, {f"{r.structure} {r.label}": r.model for r in ranking.results},
                             title="Every structure's kept model on the validation data")
        plots["compare_all"] = str(save_figure(fig, plot_dir / "compare_all.png"))
    rows = ranking.table().to_dict(orient="records")
    summary = {"rule": ranking.rule, "ranking": rows, "model_file": str(path), "plots": plots, "unit": data.output_unit}
    if args.json:
        common.print_json(summary)
        return 0
    header = ("rank", "structure", "orders", f"validation RMSE ({data.output_unit})", "validation fit % (compare)",
              "fit s", "verdict")
    table = [header] + [(str(r["rank"]), r["structure"], r["orders"], f"{r['validation_rmse']:.4g}",
                         f"{r['validation_fit_percent']:.1f}",
                         f"{r['fit_time_s']:.2f}", r["verdict"]) for r in rows]
    widths = [max(len(t[i]) for t in table) for i in range(len(header))]
    print("\n".join("  ".join(c.ljust(w) for c, w in zip(t, widths)) for t in table))
    print(f"rule: {summary['rule']}")
    for key, p in plots.items():
        print(f"figure {key}: {p}")
    print(f"best ({best.structure} {best.label}) written to {path}")
    return 0
