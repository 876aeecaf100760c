"""``pneusid tune``: the λ/n1 grid on a model JSON, and the design a rule selects."""

from __future__ import annotations

import argparse

from pneusid.cli import _common as common

__all__ = ["HELP", "register"]

HELP = "evaluate the lambda/n1 grid of PFC-O designs and select one, or tune robustly across loads (--robust)"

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
            "-o writes the selected design's gains JSON (as pneusid design would). "
            "--robust instead searches lambda, n1 and the observer poles (scipy differential evolution) "
            "for the least worst-case (or --quantile) IAE of the paper's 8 load cases x --scenarios draws "
            "of the twin's parameters, 100 mm steps over 5 s on the twin, subject to the design gate and "
            "--max-ms (default 2 with --robust); --scheduler runs it on a Dask cluster."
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
    common.add_gate_options(p, rig=False)
    r = p.add_argument_group("robust tuning (--robust); with --disturbance-observer its pole is searched too, "
                             "unless --disturbance-pole holds it")
    r.add_argument("--robust", action="store_true",
                   help="tune for the worst case over load cases and twin draws instead of the grid rule")
    common.add_offset_free_options(r)
    r.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the simulations on this Dask scheduler (default: a local process pool)")
    r.add_argument("--scenarios", type=int, default=None, metavar="N",
                   help="parameter draws of the twin, each with the 8 load cases; draw 0 the nominal twin "
                   f"(default {_ROBUST_SCENARIOS})")
    r.add_argument("--seed", type=int, default=None,
                   help="seed of the draws and of the optimiser, an integer >= 0 (default 0)")
    r.add_argument("--quantile", type=float, default=None, metavar="Q",
                   help="minimise this quantile of the IAE (0 < Q < 1) instead of the worst case")
    r.add_argument("--relative", action="store_true",
                   help="minimise the worst (or --quantile) of IAE / the least IAE possible in that scenario "
                   "(the twin at full command) instead of IAE itself")
    r.add_argument("--search-hold-band", type=float, default=None, metavar="MAX_MM",
                   help="search the hold band in 0..MAX_MM too (instead of holding --hold-band)")
    r.add_argument("--max-sign-changes", default=None, metavar="N|paper|none",
                   help="refuse designs whose u changes sign more than N times after settling in any scenario; "
                   "default paper: the paper rule's own count on the same scenarios; none: no bound")
    r.add_argument("--popsize", type=int, default=None,
                   help=f"differential evolution: population = POPSIZE x parameters (default {_ROBUST_POPSIZE})")
    r.add_argument("--maxiter", type=int, default=None,
                   help=f"differential evolution: generations (default {_ROBUST_MAXITER})")
    r.add_argument("--chunk-size", type=int, default=None,
                   help="(design, scenario) runs per chunk sent to a worker (default 1000)")
    p.add_argument("--rig", default=None, metavar="RIG.json",
                   help="the twin the load cases (and --robust's scenarios) run on (pneusid rig calibrate); "
                   "default the shipped twin calibrated to the paper's Tables 2-4")
    r.add_argument("--study", default=None, metavar="STUDY.json",
                   help="also write the whole study (settings, command, timing, history, table) as JSON")
    p.set_defaults(func=_tune)


# Defaults of the robust study from the command line (the full study's settings are in the README).
_ROBUST_SCENARIOS = 25
_ROBUST_POPSIZE = 8
_ROBUST_MAXITER = 20
_ROBUST_ONLY = ("disturbance_observer", "disturbance_pole", "input_compensation", "relative", "search_hold_band", "max_sign_changes", "scheduler", "scenarios", "seed", "quantile", "popsize", "maxiter",
                "chunk_size", "study")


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
    if args.robust:
        return _robust(args)
    from pneusid.errors import ParameterError

    for name in _ROBUST_ONLY:
        if getattr(args, name) not in (None, False):
            raise ParameterError(f"--{name.replace('_', '-')} needs --robust")
    if args.hold_band != 0.0:
        raise ParameterError("--hold-band needs --robust")
    from pneusid import _validate as v
    from pneusid.gains import design_gains, write_gains
    from pneusid.metrics import DEFAULT_METRIC_OPTIONS, format_metric
    from pneusid.tuning import rank, tune_grid

    lam_chosen = args.lam_chosen  # checked once, by tune_grid (its message names --lam-chosen)
    n1_max = common.coincidence_point(args.n1_max, "--n1-max")
    step = common.step_mm(args.step)
    top_n = v.integer(args.top, "--top", minimum=1)
    max_ms = None if args.max_ms is None else v.real(args.max_ms, "--max-ms", minimum=1.0)
    limits = common.gate_limits(args)
    case_options = common.load_case_options(args)
    if args.rig is not None and not __import__("pathlib").Path(args.rig).is_file():
        raise FileNotFoundError(f"--rig {args.rig}: no such file")
    output = common.output_path(args.output, "-o")  # refused before any work
    model = common.read_model_option(args.model, stable=True)
    duration = common.duration_s(args.duration, "--duration", ts_s=model.ts_s,
                                 max_samples=common.MAX_TUNE_SAMPLES)
    poles = common.observer_poles(args.observer_poles, len(model.transfer_function().poles()))
    with common.option_names(chosen_lam="--lam-chosen"):
        df = tune_grid(model, n1_max=n1_max, chosen_lam=lam_chosen, observer_poles=poles,
                       step_mm=step, duration_s=duration, options=DEFAULT_METRIC_OPTIONS)
    ranked = rank(df, args.rule, chosen_lam=lam_chosen, max_ms=max_ms, **limits)
    cases = note = None
    if case_options is not None:  # the rule's candidates on the load cases: the first that gets there wins
        ranked, cases, note = _reaching(ranked, model, poles, args, case_options, step)
    row = ranked.iloc[0]
    top = ranked.head(top_n)
    # the selected design itself, as pneusid design builds it (the same law, pfc.pfc_gains)
    selected = design_gains(model, lam=float(row["lam"]), n1=int(row["n1"]), observer_poles=poles, limits=limits,
                            provenance={
        "model_file": args.model, "source": f"pneusid tune: rule {args.rule!r}, lambda chosen {lam_chosen:g}, "
                                            f"n1 <= {n1_max}", **({} if cases is None else {"notes": cases.summary()})})
    verdict, robustness = selected.verdict, selected.robustness
    written = None if output is None else write_gains(output, selected)
    if args.json:
        common.print_json({
            "model": str(args.model), "rule": args.rule, "lam_chosen": lam_chosen,
            "n_designs": len(df), "n_stable": int(df["stable"].sum()),
            "metric_options": DEFAULT_METRIC_OPTIONS.as_dict(),
            "selected": _row_dict(row),
            "verdict": {"status": verdict.status, "reasons": list(verdict.reasons), "thresholds": limits},
            "load_cases": None if cases is None else cases.as_dict(), "load_case_note": note,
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
    for line in common.margins_lines(robustness) + common.verdict_lines(verdict, load_cases=cases):
        print(line)
    if note is not None:
        print(f"  NOTE: {note}")
    print(f"  metrics: {DEFAULT_METRIC_OPTIONS.describe()}")
    print(top[_TABLE_COLUMNS].to_string(index=False, formatters={c: (lambda x, c=c: _cell(c, x))
                                                                    for c in _TABLE_COLUMNS}))
    if written is not None:
        print(f"gains of the selected design written to {written}")
    return 0


#: Most candidates of a rule run on the load cases (8 runs each, on the batched twin): the
#: rule's order is kept, so these are its best; a rule that admits more is cut here.
_MAX_REACH_CANDIDATES = 60


def _reaching(ranked, model, poles, args, options, step):
    """The rule's candidates that reach the setpoint in every load case the twin can reach
    (best first, the rule's order), the first one's load-case verdict, and None; when none
    does, the rule's own order, its first candidate's verdict (marked not fit), and a note
    that counts the cases they fail and says what to change."""
    from pneusid.fitness import check_load_cases
    from pneusid.gains import design_gains

    head = ranked.head(_MAX_REACH_CANDIDATES)
    candidates = [design_gains(model, lam=float(r["lam"]), n1=int(r["n1"]), observer_poles=poles, margins=False)
                  for _, r in head.iterrows()]
    verdicts = check_load_cases(candidates, rig=args.rig, step_mm=step, options=options)
    fit = [i for i, c in enumerate(verdicts) if c.fit]
    if not fit:
        failed: dict[str, int] = {}
        for c in verdicts:
            for case in c.unfit_cases:
                failed[case] = failed.get(case, 0) + 1
        worst = ", ".join(f"{case} ({n} of {len(verdicts)})" for case, n in sorted(failed.items(), key=lambda x: -x[1]))
        note = (
            f"rule {args.rule!r}: none of the {len(verdicts)} candidates that pass the design gate reaches "
            f"{verdicts[0].band_text()} in every load case; not reached: {worst}; to get there change the "
            f"observer poles (--observer-poles, now {common.poles_text(poles)}), tune robustly over the load cases "
            "with the model's input compensation (--robust --input-compensation, for its deadband and valve "
            "asymmetry), widen --settling-band, or select by the gate alone with --no-load-cases; selected by "
            "the rule alone, NOT FIT for the cases below")
        return ranked, verdicts[0], note
    return head.iloc[fit], verdicts[fit[0]], None


def _paper_rule(model, args, poles, step, duration):
    """The design the grid rule picks on this model, as ``pneusid tune`` without --robust."""
    from pneusid.observer import design_observer
    from pneusid.pfc import design_pfc
    from pneusid.tuning import rank, tune_grid

    lam_chosen = args.lam_chosen  # checked once, by tune_grid (its message names --lam-chosen)
    with common.option_names(chosen_lam="--lam-chosen", n1_max="--n1-max"):  # n1_max: by tune_grid too
        df = tune_grid(model, n1_max=args.n1_max, chosen_lam=lam_chosen, observer_poles=poles, step_mm=step,
                       duration_s=duration)
    row = rank(df, args.rule, chosen_lam=lam_chosen).iloc[0]
    design = design_pfc(model, lam=float(row["lam"]), n1=int(row["n1"]))
    return design, design_observer(design.A, design.C, poles)


_ROBUST_COLUMNS = {  # column: (heading, decimals)
    "draws": ("draws", 0), "unreachable_draws": ("unreachable", 0), "iae_worst_mm_s": ("IAE worst", 1),
    "iae_median_mm_s": ("IAE median", 1), "iae_bound_worst_mm_s": ("full-command bound", 1),
    "iae_paper_rule_worst_mm_s": ("paper rule IAE worst", 1), "iae_mm_s": ("IAE nominal", 1),
    "steady_state_error_percent": ("ess % nominal", 2), "overshoot_percent": ("overshoot % nominal", 2),
    "u_sign_changes_settled": ("u sign changes", 0), "u_rms_settled_pwm": ("u RMS (PWM)", 1),
}


def _robust(args: argparse.Namespace) -> int:
    import json
    import shlex
    import sys
    import time

    import numpy as np

    from pneusid import _validate as v
    from pneusid._files import atomic_write_text
    from pneusid.cli.progress import ProgressBar
    from pneusid.errors import ParameterError
    from pneusid.gains import write_gains
    from pneusid.law import MAX_HOLD_BAND_MM
    from pneusid.metrics import DEFAULT_METRIC_OPTIONS
    from pneusid.montecarlo import DEFAULT_CHUNK_SIZE, ScenarioSet, evaluate_scenarios, scheduler_address
    from pneusid.tuning import RobustSettings, robust

    # every option checked, by the name typed, before any work
    from pneusid.gate import DEFAULT_LAM_TOLERANCE, DEFAULT_MAX_RINGING_MODULUS, DEFAULT_MIN_DELAY_MARGIN_SAMPLES

    defaults = {"lam_tolerance": DEFAULT_LAM_TOLERANCE, "max_ringing_modulus": DEFAULT_MAX_RINGING_MODULUS,
                "min_delay_margin_samples": DEFAULT_MIN_DELAY_MARGIN_SAMPLES}
    for (key, value), option in zip(common.gate_limits(args).items(),
                                    ("--lam-tolerance", "--max-ringing-modulus", "--min-delay-margin")):
        if value != defaults[key]:
            raise ParameterError(f"{option} applies to the grid rules (pneusid tune without --robust) and pneusid "
                                 f"design; the robust search holds the gate at its defaults ({key} = "
                                 f"{defaults[key]:g})")
    step = common.step_mm(args.step)
    n_draws = _ROBUST_SCENARIOS if args.scenarios is None else args.scenarios  # checked by ScenarioSet
    seed = 0 if args.seed is None else args.seed
    if args.scheduler is not None:
        scheduler_address(args.scheduler, "--scheduler", probe=False)  # reached below, after the cheap checks
    output = common.output_path(args.output, "-o")
    study = common.output_path(args.study, "--study")
    command_options = common.offset_free_options(args)  # --disturbance-pole needs --disturbance-observer
    hold_band = command_options["hold_band_mm"]
    hold_search = None
    if args.search_hold_band is not None:
        if hold_band:
            raise ParameterError("give --hold-band or --search-hold-band, not both")
        hold_search = (0.0, v.positive(args.search_hold_band, "--search-hold-band", maximum=MAX_HOLD_BAND_MM))
    given = "paper" if args.max_sign_changes is None else str(args.max_sign_changes).strip().lower()
    max_changes = {"paper": "paper", "none": None}.get(given)
    if given not in ("paper", "none"):
        try:
            count = int(given)
        except ValueError:
            raise ParameterError(f"--max-sign-changes must be an integer >= 0, 'paper' or 'none'; "
                                 f"got {args.max_sign_changes!r}") from None
        max_changes = count  # checked by RobustSettings
    # The search's options are checked once, by RobustSettings (its messages name the options typed),
    # before any file is read.
    with common.option_names(objective="--quantile", seed="--seed", n1_max="--n1-max", max_ms="--max-ms",
                             chunk_size="--chunk-size", popsize="--popsize", maxiter="--maxiter",
                             max_u_sign_changes="--max-sign-changes"):
        settings = RobustSettings(
            objective="worst" if args.quantile is None else args.quantile, relative=args.relative,
            disturbance_observer=args.disturbance_observer,
            disturbance_pole=None if args.disturbance_pole is None else command_options["disturbance_pole"],
            n1_max=args.n1_max, hold_band_mm=hold_band, hold_band_bounds=hold_search,
            input_compensation=command_options["input_compensation"],
            max_ms=2.0 if args.max_ms is None else args.max_ms, max_u_sign_changes=max_changes, step_mm=step,
            chunk_size=args.chunk_size, popsize=_ROBUST_POPSIZE if args.popsize is None else args.popsize,
            maxiter=_ROBUST_MAXITER if args.maxiter is None else args.maxiter, seed=seed)
    from pneusid.rig import PAPER_TWIN_FILE, read_rig

    rig_file = args.rig or PAPER_TWIN_FILE
    if args.rig is not None and not __import__("pathlib").Path(args.rig).is_file():
        raise FileNotFoundError(f"--rig {args.rig}: no such file")
    rig = read_rig(rig_file)
    model = common.read_model_option(args.model, stable=True)
    common.check_compensation(model, args.model, command_options)
    if abs(rig.parameters.ts_s - model.ts_s) > 1e-9 * model.ts_s:
        raise ParameterError(f"--rig {rig_file}: the twin samples at Ts = {rig.parameters.ts_s:g} s but --model "
                             f"{args.model} was identified at Ts = {model.ts_s:g} s; tune on a twin of the "
                             "model's sample time")
    duration = common.duration_s(args.duration, "--duration", ts_s=model.ts_s, max_samples=common.MAX_TUNE_SAMPLES)
    poles = common.observer_poles(args.observer_poles, len(model.transfer_function().poles()))
    with common.option_names(n_draws="--scenarios", seed="--seed"):
        scenarios = ScenarioSet(rig=rig.parameters, n_draws=n_draws, seed=seed)
    if args.scheduler is not None:
        scheduler_address(args.scheduler, "--scheduler")  # refused at once if nothing listens there

    t0 = time.perf_counter()
    # progress on stdout, or on stderr when stdout carries the JSON
    bar = ProgressBar(sys.stderr if args.json else sys.stdout)
    try:
        res = robust(model, settings, scenarios=scenarios, client=args.scheduler, progress=bar)
    finally:
        bar.close()
    paper = _paper_rule(model, args, poles, step, duration)
    paper_ev = evaluate_scenarios([paper], scenarios, step_mm=step, duration_s=res.conditions["duration_s"],
                        chunk_size=settings.chunk_size or DEFAULT_CHUNK_SIZE, client=args.scheduler)
    paper_iae = paper_ev.values("iae_mm_s")[0]
    seconds = time.perf_counter() - t0
    table = res.table.copy()
    per_case = []
    for c in range(scenarios.n_cases):  # scenario i = draw × n_cases + case
        idx = np.arange(c, len(scenarios), scenarios.n_cases)
        good = paper_iae[idx][res.reachable[idx]]
        per_case.append(float(good.max()) if good.size else float("nan"))
    table.insert(table.columns.get_loc("iae_bound_worst_mm_s") + 1, "iae_paper_rule_worst_mm_s", per_case)
    paper_objective = float(res.objective_of(paper_ev)[0])
    robustness = res.gains.robustness
    unit = "IAE / full-command bound" if args.relative else "mm·s"
    source = (f"pneusid tune --robust: {res.objective_name} IAE over {len(scenarios)} scenarios "
              f"({n_draws} draws x {scenarios.n_cases} load cases, seed {seed}) on {rig.path.name}")
    written = None
    if output is not None:
        written = write_gains(output, res.gains.with_provenance({"model_file": args.model, "source": source,
                                                                "notes": f"tuned on the twin {rig_file}"}))
    command = "pneusid tune " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if sys.argv[1:2] == ["tune"] else None
    doc = {
        "command": command, "model": str(args.model), "rig": str(rig_file), "seconds": seconds,
        "objective": res.objective_name, "objective_value": res.objective, "objective_unit": unit,
        "paper_rule": {"lam": paper[0].lam, "n1": paper[0].n1, "objective_value": paper_objective},
        "chosen": {"label": res.gains.label, "lam": res.lam, "n1": res.n1,
                   "observer_poles": list(res.observer_poles),
                   "disturbance_pole": res.disturbance_pole, "K": res.design.K, "beta": res.design.beta,
                   "ms": res.ms, "verdict": res.verdict.status},
        "robustness": {loop: m.as_dict() for loop, m in robustness.items()},
        "conditions": res.conditions, "n_evaluations": res.n_evaluations, "n_refused": res.n_refused,
        "history": res.history.to_dict("records"), "table": table.to_dict("records"),
        "metric_options": DEFAULT_METRIC_OPTIONS.as_dict(), "gains_file": written,
    }
    if study is not None:
        atomic_write_text(study, json.dumps(common.jsonable(doc), indent=2, allow_nan=False) + "\n")
    if args.json:
        common.print_json(doc)
        return 0
    c = res.conditions
    print(f"robust PFC-O tuning of {args.model} on {rig.path.name}: {c['scenarios'].splitlines()[0]}; "
          f"{len(c['unreachable_scenarios'])} scenario(s) unreachable at full command left out")
    bound = c["max_u_sign_changes"]
    over = "" if bound is None else f", {c['over_chatter']} over {bound} u sign changes after settling"
    print(f"  objective: {res.objective_name} IAE ({unit}) of a {step:g} mm step over {c['duration_s']:g} s; "
          f"{res.n_evaluations} designs simulated, {res.n_refused} refused by the gate "
          f"(max Ms {settings.max_ms:g}){over}, "
          f"{seconds:.1f} s on {c['executor']}")
    print(f"  chatter bound: {c['chatter_bound']}")
    print(f"chosen: {res.gains.label}: lambda = {res.lam:.4f}, n1 = {res.n1}, observer poles = "
          f"{common.poles_text(res.observer_poles)}" + ("" if res.disturbance_pole is None else
                                                        f", disturbance pole = {res.disturbance_pole:.4f}"))
    print(f"  K = [{', '.join(f'{k:.6g}' for k in res.design.K)}], beta = {res.design.beta:.6g}")
    fig = (lambda x: f"{x:.3f}") if args.relative else (lambda x: f"{x:.1f} mm·s")
    print(f"  {res.objective_name} IAE{' / bound' if args.relative else ''} = {fig(res.objective)}; the paper rule "
          f"(lambda = {paper[0].lam:g}, n1 = {paper[0].n1}) on the same scenarios: {fig(paper_objective)} "
          f"({100 * (res.objective / paper_objective - 1):+.1f} %)")
    for line in common.margins_lines(robustness) + common.verdict_lines(res.verdict):
        print(line)
    print(f"  metrics: {DEFAULT_METRIC_OPTIONS.describe()}")
    shown = table.rename(columns={k: h for k, (h, _) in _ROBUST_COLUMNS.items()})
    print(shown.to_string(index=False, formatters={h: (lambda x, d=d: "–" if x != x else f"{x:.{d}f}")
                                                   for h, d in _ROBUST_COLUMNS.values()}))
    if written is not None:
        print(f"gains of the robust design written to {written}")
    if study is not None:
        print(f"study written to {study}")
    return 0

