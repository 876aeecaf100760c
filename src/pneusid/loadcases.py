"""Load cases: the tuned PFC-O on the rig under the paper's loads (Tables 2–4).

Section 5.2 of Osman et al. (2015) runs the PFC-O on the real rig with no
load and with 1, 5 and 10 kg, horizontal and vertical: a single 100 mm step
over 5 s (figs. 9, 12, 14; Tables 2–4) and an 18 s multi-step run (figs. 13,
15; force in figs. 16–17). :func:`run_load_cases` repeats this on the rig
behind the ``Plant`` interface -- here the simulator :class:`pneusid.rig.Rig`,
so every result is labelled ``"simulated"`` -- and sets our indices beside
the paper's numbers, which live only in the ``PAPER_*`` constants of
:mod:`pneusid.cases` and are never used in a computation.

Conditions: each case runs a fresh controller (``gains.controller()``)
against a fresh rig, seeded, through :func:`pneusid.simulate.closed_loop`,
starting at rest with the rod at 0 mm (chamber 1 empty, as in the paper's
experiments). Every index is measured by
:func:`pneusid.metrics.run_step_metrics` with :data:`METRIC_OPTIONS` -- the
project's one set of definitions, :data:`pneusid.metrics.DEFAULT_METRIC_OPTIONS`,
which ``pneusid simulate``, the tuning grid and the report use too -- so the
no-load row compares like for like with Table 2: rise time 10–90 % and
settling time 2 % band (``control.step_info`` definitions, at the samples),
steady-state error over the final 0.1 s, IAE = ∫|r − y| dt in mm·s by the
rectangle rule ``Ts·Σ|e_k|``.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from pneusid import _validate as v
from pneusid.cases import (  # the cases and the paper's tables, below this module and montecarlo
    LOAD_CASES,
    LOADS_KG,
    PAPER_INDICES,
    PAPER_TABLE2,
    PAPER_TABLE3_HORIZONTAL,
    PAPER_TABLE4_VERTICAL,
    LoadCase,
    paper_indices,
)
from pneusid.constants import ORIENTATIONS, PWM_LIMIT, STROKE_MM, TS_S
from pneusid.controllers import PIController
from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.gains import as_gains, refuse_unsafe
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, multistep_metrics, run_step_metrics
from pneusid.montecarlo import ScenarioSet, evaluate_scenarios, full_command
from pneusid.reproduction import PAPER_PI_KI, PAPER_PI_KP
from pneusid.rig import PAPER_TWIN_FILE, Rig, RigParameters, parameters_hash, read_rig
from pneusid.runstore import publish_runs
from pneusid.simulate import closed_loop, multi_step, single_step

__all__ = [
    "PAPER_TABLE2",
    "PAPER_TABLE3_HORIZONTAL",
    "PAPER_TABLE4_VERTICAL",
    "PAPER_INDICES",
    "PROFILES",
    "LOAD_CASES",
    "METRIC_OPTIONS",
    "LoadCase",
    "LoadCaseResult",
    "paper_indices",
    "run_load_cases",
    "run_pi_baseline",
    "loading_effects",
    "run_id",
    "write_runs",
    "compare_designs",
    "OFFSET_FREE_TARGETS",
    "offset_free_targets",
    "target_rates",
]

#: The two runs of every case: a single step (5 s) and a multi-step run (18 s).
PROFILES = ("single-step", "multi-step")

#: The metric definitions of every index here: the project's one set
#: (:class:`pneusid.metrics.MetricOptions`), as ``pneusid simulate`` and the
#: report print them.
METRIC_OPTIONS = DEFAULT_METRIC_OPTIONS

_METRIC_COLUMNS = (*PAPER_INDICES, "overshoot_percent", "peak_abs_u", "u_sign_changes_settled",
                   "u_rms_settled_pwm")


@dataclass(frozen=True)
class LoadCaseResult:
    """What :func:`run_load_cases` computed.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per load case (single 100 mm step over 5 s): ``load_kg,
        orientation, provenance, settling_time_s, rise_time_s,
        steady_state_error_percent, iae_mm_s, overshoot_percent, peak_abs_u,
        u_sign_changes_settled, u_rms_settled_pwm`` (the chatter of u once
        settled, :mod:`pneusid.metrics`),
        then ``paper_settling_time_s, paper_rise_time_s,
        paper_steady_state_error_percent, paper_iae_mm_s`` (NaN where the
        paper has no number) and ``paper_source``.
    multistep : pandas.DataFrame
        One row per setpoint step of each multi-step run: ``load_kg,
        orientation, provenance`` and the columns of
        :func:`pneusid.metrics.multistep_metrics`.
    runs : dict
        The closed-loop :class:`pneusid.logs.RunLog` of every run, keyed by
        ``(load_kg, orientation, profile)``, profile in :data:`PROFILES`.
    conditions : dict
        Step, durations, valve mode, seed, metric definitions, the design's
        λ and n1, and the seconds each case took.
    """

    table: pd.DataFrame
    multistep: pd.DataFrame
    runs: dict
    conditions: dict


# --------------------------------------------------------------------------- checks
def _as_loads(loads_kg) -> tuple[float, ...]:
    values = v.vector(loads_kg, "loads_kg", min_size=0)
    if values.size == 0:
        raise ParameterError("loads_kg must hold at least one load (kg); got none")
    loads = tuple(v.real(x, "loads_kg", minimum=0.0) for x in values.tolist())
    if len(set(loads)) != len(loads):
        raise ParameterError(f"loads_kg must not repeat a load; got {list(loads)}")
    return loads


def _as_orientations(orientations) -> tuple[str, ...]:
    items = (orientations,) if isinstance(orientations, str) else tuple(orientations)
    if not items:
        raise ParameterError(f"orientations must hold at least one of {', '.join(ORIENTATIONS)}; got none")
    for o in items:
        v.choice(o, "orientations", ORIENTATIONS)
    if len(set(items)) != len(items):
        raise ParameterError(f"orientations must not repeat; got {list(items)}")
    return items


def _as_rig(rig):
    if rig is None:  # the shipped twin, as `pneusid simulate --plant rig` and the pipeline use
        return read_rig(PAPER_TWIN_FILE).parameters
    if isinstance(rig, (str, os.PathLike)):
        return read_rig(rig).parameters
    return v.instance(rig, "rig", RigParameters, "a RigParameters or the path of a rig JSON file")


def _as_profiles(profiles) -> tuple[str, ...]:
    items = (profiles,) if isinstance(profiles, str) else tuple(profiles)
    for p in items:
        v.choice(p, "profiles", PROFILES)
    if not items or len(set(items)) != len(items):
        raise ParameterError(f"profiles must be distinct items of {PROFILES}; got {list(items)}")
    return items


def _as_progress(progress) -> Callable | None:
    return v.progress(progress, line=lambda done, total, case, seconds: (
        f"load case {done}/{total}: {case.label()} ({seconds:.2f} s)"))


# --------------------------------------------------------------------------- runs
def run_id(load_kg: float, orientation: str, profile: str, controller: str = "pfc-o") -> str:
    """Manifest id of one closed-loop run, e.g. ``closed-loop_pfc-o_10kg_vertical_single-step``.

    Examples
    --------
    >>> run_id(0.0, "horizontal", "multi-step")
    'closed-loop_pfc-o_0kg_horizontal_multi-step'
    >>> run_id(5.0, "vertical", "single-step", "pi")
    'closed-loop_pi_5kg_vertical_single-step'
    """
    return f"closed-loop_{controller}_{float(load_kg):g}kg_{orientation}_{profile}"


def run_load_cases(
    gains,
    *,
    loads_kg=LOADS_KG,
    orientations=ORIENTATIONS,
    step_mm: float = 100.0,
    single_duration_s: float = 5.0,
    multi_duration_s: float = 18.0,
    valve_mode: str = "averaged",
    seed: int = 0,
    rig=None,
    profiles=PROFILES,
    progress=None,
    allow_unsafe: bool = False,
) -> LoadCaseResult:
    """Run the tuned PFC-O on the rig for every load case (Tables 2–4, figs. 9–17).

    Parameters
    ----------
    gains : pneusid.gains.Gains or path-like
        The tuned PFC-O (or the gains JSON to read); every run gets a fresh
        ``gains.controller()``.
    loads_kg : sequence of float, keyword-only
        Payloads (kg, >= 0); default 0, 1, 5, 10.
    orientations : sequence of {"horizontal", "vertical"}, keyword-only
        Mountings; default both. Cases are load-major: (0, h), (0, v), (1, h), ...
    step_mm : float, keyword-only
        Size of the single step (mm), from rest at 0 mm: within the stroke,
        0 < step_mm <= :data:`pneusid.constants.STROKE_MM`.
    single_duration_s, multi_duration_s : float, keyword-only
        Lengths of the single-step run (5 s) and the multi-step run (18 s,
        :data:`pneusid.simulate.MULTI_STEP_LEVELS_MM`).
    valve_mode : {"averaged", "switching"}, keyword-only
        Valve model of :class:`pneusid.rig.Rig`.
    seed : int, keyword-only
        Seed of every rig (sensor noise); the same seed gives the same numbers.
    rig : RigParameters or path-like, optional, keyword-only
        The rig's parameters, or a rig JSON file (``pneusid.rig.write_rig``,
        e.g. :data:`pneusid.rig.PAPER_TWIN_FILE`); default ``RigParameters()``.
    profiles : sequence of str, keyword-only
        Which runs of every case (:data:`PROFILES`); with only
        ``"single-step"`` the ``multistep`` table is empty.
    progress : None, True or callable, keyword-only
        Called after each case as ``progress(done, total, case, seconds)``
        (``case`` a :class:`LoadCase`); True logs one line per case
        (:func:`pneusid._validate.progress`).
    allow_unsafe : bool, keyword-only
        Run gains whose design verdict is unsafe (``Gains.controller(allow_unsafe=True)``,
        for the bannered report of ``pneusid run --keep-going``); default: refuse them.

    Returns
    -------
    LoadCaseResult

    Raises
    ------
    ParameterError
        A negative or non-finite load, an unknown orientation, repeated
        cases, a non-positive duration, a step beyond the stroke.
    ParameterTypeError
        `gains` without ``controller()``, non-numeric loads or durations.
    RigParameterError
        Bad rig options.

    Examples
    --------
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> from pneusid.gains import design_gains, write_gains
    >>> import pathlib, tempfile
    >>> path = write_gains(pathlib.Path(tempfile.mkdtemp()) / "gains.json",
    ...                    design_gains(PAPER_EQ1, lam=0.95, n1=2))
    >>> res = run_load_cases(path, loads_kg=[10.0], orientations=["vertical"],
    ...                      single_duration_s=1.0, multi_duration_s=0.6)
    >>> res.table[["load_kg", "orientation", "paper_source"]].to_numpy().tolist()
    [[10.0, 'vertical', 'Table 4']]
    """
    g = as_gains(gains)
    allow_unsafe = v.flag(allow_unsafe, "allow_unsafe")
    if not allow_unsafe:
        refuse_unsafe(g, what="run the load cases", force="allow_unsafe=True (pneusid run --keep-going)")
    loads = _as_loads(loads_kg)
    orients = _as_orientations(orientations)
    single_s = v.positive(single_duration_s, "single_duration_s")
    multi_s = v.positive(multi_duration_s, "multi_duration_s")
    step = v.positive(step_mm, "step_mm", maximum=STROKE_MM)
    report = _as_progress(progress)
    params = _as_rig(rig)
    wanted = _as_profiles(profiles)
    Rig(params, valve_mode=valve_mode, seed=seed)  # check the rig options before the first run

    ts_s = float(g.design.ts_s)
    setpoints = {"single-step": single_step(step, duration_s=single_s, ts_s=ts_s),
                 "multi-step": multi_step(duration_s=multi_s, ts_s=ts_s)}
    setpoints = {k: v for k, v in setpoints.items() if k in wanted}
    cases = [LoadCase(load, o) for load in loads for o in orients]
    runs, rows, multi_rows, seconds = {}, [], [], {}
    for i, case in enumerate(cases):
        t0 = time.perf_counter()
        for profile in setpoints:
            runs[(case.load_kg, case.orientation, profile)] = _closed_loop(
                lambda: g.controller(allow_unsafe=allow_unsafe), "PFC-O", g.label,
                Rig(params, valve_mode=valve_mode, seed=seed), setpoints[profile], case, profile, seed)
        if "single-step" in setpoints:
            rows.append(_table_row(case, runs[(case.load_kg, case.orientation, "single-step")]))
        if "multi-step" in setpoints:
            multi_rows.append(_multistep_rows(case, runs[(case.load_kg, case.orientation, "multi-step")]))
        seconds[case.label()] = time.perf_counter() - t0
        if report is not None:
            report(i + 1, len(cases), case, seconds[case.label()])

    table = pd.DataFrame(rows)
    multistep = pd.concat(multi_rows, ignore_index=True) if multi_rows else pd.DataFrame()
    conditions = {
        "step_mm": step, "single_duration_s": single_s, "multi_duration_s": multi_s,
        "ts_s": ts_s, "valve_mode": valve_mode, "seed": int(seed), "initial_position_mm": 0.0,
        "lam": float(g.design.lam), "n1": int(g.design.n1), "metric_options": METRIC_OPTIONS.as_dict(),
        # the offset-free PFC-O: the same runs, the law of the gains file
        "controller": g.label, "disturbance_observer": bool(g.observer.disturbance),
        "hold_band_mm": float(g.hold_band_mm),
        "input_compensation": None if g.compensation is None else g.compensation.as_dict(),
        "gains_file": None if getattr(g, "path", None) is None else str(g.path),
        "rig_file": str(rig) if isinstance(rig, (str, os.PathLike)) else None,
        "rig_parameters_hash": parameters_hash(params),
        "seconds_per_case": seconds,
    }
    return LoadCaseResult(table=table, multistep=multistep, runs=runs, conditions=conditions)


def _closed_loop(make_controller, name: str, label: str, rig, setpoint, case: LoadCase, profile: str,
                 seed: int):
    return closed_loop(
        make_controller(), rig, setpoint, initial_position_mm=0.0, load_kg=case.load_kg,
        orientation=case.orientation,
        run_id=run_id(case.load_kg, case.orientation, profile, name.lower()),
        controller_name=name, seed=seed,
        description=f"{label} {profile}, {case.label()}, simulated rig",
    )


def run_pi_baseline(
    *,
    kp: float | None = None,
    ki: float | None = None,
    loads_kg=LOADS_KG,
    orientations=ORIENTATIONS,
    step_mm: float = 100.0,
    duration_s: float = 5.0,
    valve_mode: str = "averaged",
    seed: int = 0,
    rig=None,
) -> LoadCaseResult:
    """The PI baseline of Table 1 (Kp = 2, Ki = 1, parallel form) on the rig, every load case.

    The same runs as :func:`run_load_cases` (single step from rest at 0 mm, a
    fresh rig per case, :data:`METRIC_OPTIONS`) with a
    :class:`pneusid.controllers.PIController` saturated at ±255 instead of the
    PFC-O: what the PFC-O buys on the same rig. The ``paper_*`` columns hold
    the paper's PFC-O numbers (it has no PI on the rig) for reference.

    Parameters
    ----------
    kp, ki : float, keyword-only
        PI gains (PWM counts per mm, per mm·s); default the paper's Table 1 PI,
        :data:`pneusid.reproduction.PAPER_PI_KP` and ``PAPER_PI_KI`` (2 and 1).
    loads_kg, orientations, step_mm, valve_mode, seed, rig : keyword-only
        As :func:`run_load_cases`.
    duration_s : float, keyword-only
        Length of each run (s).

    Returns
    -------
    LoadCaseResult
        ``table`` one row per case; ``multistep`` empty; ``runs`` keyed by
        ``(load_kg, orientation, "single-step")``.

    Examples
    --------
    >>> res = run_pi_baseline(loads_kg=[0.0], orientations=["horizontal"], duration_s=1.0)
    >>> res.table[["load_kg", "controller"]].to_numpy().tolist()
    [[0.0, 'PI']]
    """
    kp = v.real(PAPER_PI_KP if kp is None else kp, "kp")
    ki = v.real(PAPER_PI_KI if ki is None else ki, "ki")
    loads = _as_loads(loads_kg)
    orients = _as_orientations(orientations)
    duration = v.positive(duration_s, "duration_s")
    step = v.positive(step_mm, "step_mm", maximum=STROKE_MM)
    params = _as_rig(rig)
    Rig(params, valve_mode=valve_mode, seed=seed)
    r = single_step(step, duration_s=duration, ts_s=TS_S)
    runs, rows = {}, []
    for case in (LoadCase(load, o) for load in loads for o in orients):
        log = _closed_loop(lambda: PIController(kp, ki, ts_s=TS_S, u_limit=PWM_LIMIT), "PI",
                           f"PI (Kp={kp:g}, Ki={ki:g})", Rig(params, valve_mode=valve_mode, seed=seed), r,
                           case, "single-step", seed)
        runs[(case.load_kg, case.orientation, "single-step")] = log
        rows.append({**_table_row(case, log), "controller": "PI"})
    conditions = {"kp": kp, "ki": ki, "step_mm": step, "duration_s": duration, "valve_mode": valve_mode,
                  "seed": int(seed), "metric_options": METRIC_OPTIONS.as_dict(),
                  "rig_parameters_hash": parameters_hash(params)}
    return LoadCaseResult(table=pd.DataFrame(rows), multistep=pd.DataFrame(), runs=runs, conditions=conditions)


#: The loading effects of section 5.2 that :func:`loading_effects` measures:
#: (name, index, (load, orientation) numerator, (load, orientation) denominator).
LOADING_EFFECTS = (
    ("10 kg vertical / 10 kg horizontal, rise time", "rise_time_s", (10.0, "vertical"), (10.0, "horizontal")),
    ("10 kg vertical / 10 kg horizontal, IAE", "iae_mm_s", (10.0, "vertical"), (10.0, "horizontal")),
    ("10 kg / 0 kg horizontal, IAE", "iae_mm_s", (10.0, "horizontal"), (0.0, "horizontal")),
    ("10 kg / 1 kg horizontal, rise time", "rise_time_s", (10.0, "horizontal"), (1.0, "horizontal")),
    ("10 kg / 1 kg vertical, IAE", "iae_mm_s", (10.0, "vertical"), (1.0, "vertical")),
    ("10 kg / 1 kg vertical, rise time", "rise_time_s", (10.0, "vertical"), (1.0, "vertical")),
)


def loading_effects(table: pd.DataFrame) -> pd.DataFrame:
    """The paper's loading effects as ratios, ours (from `table`) beside the paper's.

    Parameters
    ----------
    table : pandas.DataFrame
        :attr:`LoadCaseResult.table` (columns ``load_kg, orientation``, the
        indices and their ``paper_*`` columns).

    Returns
    -------
    pandas.DataFrame
        One row per effect of :data:`LOADING_EFFECTS` whose cases are in `table`:
        ``effect, metric, ours, paper, difference_percent`` (ours against the
        paper's, in % of the paper's ratio).

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"load_kg": [10.0, 10.0], "orientation": ["horizontal", "vertical"],
    ...                   "rise_time_s": [0.6, 2.4], "paper_rise_time_s": [0.92, 2.21],
    ...                   "iae_mm_s": [40.0, 150.0], "paper_iae_mm_s": [62.1, 166.75]})
    >>> loading_effects(t)[["ours", "paper"]].round(2).to_numpy().tolist()
    [[4.0, 2.4], [3.75, 2.69]]
    """
    t = table.set_index(["load_kg", "orientation"])
    rows = []
    for name, metric, num, den in LOADING_EFFECTS:
        if num not in t.index or den not in t.index:
            continue
        ours = float(t.loc[num, metric]) / float(t.loc[den, metric])
        paper = float(t.loc[num, f"paper_{metric}"]) / float(t.loc[den, f"paper_{metric}"])
        rows.append({"effect": name, "metric": metric, "ours": ours, "paper": paper,
                     "difference_percent": 100.0 * (ours - paper) / paper})
    return pd.DataFrame(rows, columns=["effect", "metric", "ours", "paper", "difference_percent"])


def _provenance(log) -> str:
    return "simulated" if log.is_simulated else "measured"


def _table_row(case: LoadCase, log) -> dict:
    m = run_step_metrics(log, options=METRIC_OPTIONS)
    paper, source = paper_indices(case.load_kg, case.orientation)
    row = {"load_kg": case.load_kg, "orientation": case.orientation, "provenance": _provenance(log)}
    row.update({c: getattr(m, c) for c in _METRIC_COLUMNS})
    row.update({f"paper_{c}": (np.nan if paper is None else paper[c]) for c in PAPER_INDICES})
    row["paper_source"] = source
    return row


def _multistep_rows(case: LoadCase, log) -> pd.DataFrame:
    df = multistep_metrics(log.time_s, log.position_mm, log.setpoint_mm, u=log.u_pwm,
                           options=METRIC_OPTIONS)
    df.insert(0, "provenance", _provenance(log))
    df.insert(0, "orientation", case.orientation)
    df.insert(0, "load_kg", case.load_kg)
    return df


# --------------------------------------------------------------------------- writing
def write_runs(result: LoadCaseResult, directory) -> tuple[Path, ...]:
    """Publish every closed-loop run as a raw log, rebuilding `directory` whole.

    A thin call of :func:`pneusid.runstore.publish_runs`: each run is written
    through :func:`pneusid.logs.write_log` (validated, atomic) as
    ``<run id>.csv`` (:func:`run_id`), with the simulated provenance of the
    rig and its entry in ``manifest.json``, into a staging folder that then
    replaces `directory` by renames. `directory` is the run folder of this
    producer alone, so a rerun -- also with other loads or durations --
    leaves exactly its new runs there, and an interruption leaves the old or
    the new set whole.

    Parameters
    ----------
    result : LoadCaseResult
    directory : path-like
        The load cases' own run folder, e.g. ``REPORT_DIR / "runs" /
        "04_load_cases"`` (its parent is created if needed).

    Returns
    -------
    tuple of Path
        The written logs, in the order of ``result.runs``.

    Raises
    ------
    FileExistsError
        `directory` exists but is not a run folder of simulated runs only
        (it holds a file its manifest does not list, or a measured run);
        nothing is changed.
    TypeError
        `result` is not a :class:`LoadCaseResult`.
    """
    if not isinstance(result, LoadCaseResult):
        raise TypeError(f"result must be a LoadCaseResult; got {type(result).__name__}")
    return publish_runs(result.runs.values(), directory)


# --------------------------------------------------------------------------- comparing designs
def compare_designs(
    designs,
    *,
    loads_kg=LOADS_KG,
    orientations=ORIENTATIONS,
    step_mm: float = 100.0,
    duration_s: float = 5.0,
    seed: int = 0,
    rig=None,
    n_draws: int = 1,
) -> pd.DataFrame:
    """Every load case's single-step indices for several designs side by side.

    Each design runs the single 100 mm step of :func:`run_load_cases` on every
    case, with the same rig, seed and metric definitions (:data:`METRIC_OPTIONS`),
    through :func:`pneusid.montecarlo.evaluate_scenarios` on the nominal twin (the batch
    kernel, bit for bit :func:`run_load_cases`' runs; one chunk per design, in
    this process). Today's PFC-O and the offset-free PFC-O compare like for like.

    Parameters
    ----------
    designs : mapping of str to Gains, PFCOController, (PfcDesign, ObserverDesign) or path
        Name → design (a gains JSON path is read; an unsafe design is refused
        as by :func:`run_load_cases`).
    loads_kg, orientations, step_mm, seed, rig : keyword-only
        As :func:`run_load_cases`.
    duration_s : float, keyword-only
        Length of the single-step run (5 s).
    n_draws : int, keyword-only
        Twins to run every case on: 1 (default), the nominal twin `rig`;
        N > 1, also N - 1 draws of its parameters
        (:class:`pneusid.montecarlo.ScenarioSet` with `seed` and its default
        spreads; draw 0 is the nominal twin), for :func:`target_rates`.

    Returns
    -------
    pandas.DataFrame
        One row per (design, draw, case), designs in the given order, then
        draws, then cases load-major: ``design, draw, load_kg, orientation``
        (draw 0: the nominal twin), ``reachable`` (whether full command
        brings that twin's rod into the settling band at all,
        :func:`pneusid.montecarlo.full_command`: 10 kg vertical on a draw with
        the supply 10 % down cannot lift, whatever the design) and the indices of
        :attr:`LoadCaseResult.table` (``settling_time_s, rise_time_s,
        steady_state_error_percent, iae_mm_s, overshoot_percent, peak_abs_u,
        u_sign_changes_settled, u_rms_settled_pwm``).

    Raises
    ------
    ParameterError
        No designs, or bad loads, orientations, step, duration or `n_draws`.
    ParameterTypeError
        `designs` not a mapping, or an entry that is not a design.
    UnsafeDesignError
        A Gains whose design verdict is unsafe.

    Examples
    --------
    >>> from pneusid.gains import design_gains
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> t = compare_designs({"today": design_gains(PAPER_EQ1, lam=0.95, n1=2),
    ...                      "offset-free": design_gains(PAPER_EQ1, lam=0.95, n1=2, disturbance_observer=True)},
    ...                     loads_kg=[10.0], orientations=["vertical"], duration_s=1.0)
    >>> t[["design", "load_kg", "orientation"]].to_numpy().tolist()
    [['today', 10.0, 'vertical'], ['offset-free', 10.0, 'vertical']]
    """

    if not isinstance(designs, Mapping):
        raise ParameterTypeError(f"designs must be a mapping of name to design; got {type(designs).__name__}")
    if not designs:
        raise ParameterError("designs must hold at least one design; got none")
    cases = [LoadCase(load, o) for load in _as_loads(loads_kg) for o in _as_orientations(orientations)]
    step = v.positive(step_mm, "step_mm", maximum=STROKE_MM)
    scenarios = ScenarioSet(rig=_as_rig(rig), load_cases=cases, n_draws=v.integer(n_draws, "n_draws", minimum=1),
                            seed=v.seed(seed))
    reachable = full_command(scenarios, step_mm=step, duration_s=duration_s, options=METRIC_OPTIONS).reachable
    rows = []
    for name, design in designs.items():
        if isinstance(design, (str, os.PathLike)) or callable(getattr(design, "controller", None)):
            g = as_gains(design)
            refuse_unsafe(g, what="compare its load cases")
            design = g.controller()
        result = evaluate_scenarios([design], scenarios, step_mm=step, duration_s=duration_s,
                                    options=METRIC_OPTIONS, chunk_size=len(scenarios))
        metrics = result.metrics.as_dict()
        for j in range(len(scenarios)):
            s = scenarios.scenario(j)
            rows.append({"design": str(name), "draw": s.draw, "load_kg": s.load_kg, "orientation": s.orientation,
                         "reachable": bool(reachable[j]), **{col: float(metrics[col][0, j]) for col in _METRIC_COLUMNS}})
    return pd.DataFrame(rows)


def target_rates(table: pd.DataFrame, targets, *, baseline: str, candidate: str) -> pd.DataFrame:
    """How often each target holds over the twins of a :func:`compare_designs` table with several draws.

    A target met on the nominal twin alone may hold by chance: where a rod
    sticks (static friction) decides a steady-state error, and a slightly
    different twin sticks elsewhere. This applies `targets` to each draw's
    rows on their own -- the candidate against the baseline on the same twin
    -- and counts.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`compare_designs` (with its ``draw`` column), holding `baseline`
        and `candidate`.
    targets : callable
        ``targets(rows, baseline=, candidate=)`` giving one row per target
        with ``target, case, metric, candidate, met``:
        :func:`offset_free_targets` or :func:`pneusid.tuning.robust_targets`.
    baseline, candidate : str, keyword-only
        The designs, as for `targets`.

    Returns
    -------
    pandas.DataFrame
        One row per target, in the order `targets` gives them: ``target,
        case, metric`` (the case of draw 0, the nominal twin), ``draws``
        (how many), ``met`` (in how many), ``unreachable`` (draws on which
        full command cannot bring the rod into the band in that case -- the
        table's ``reachable`` -- so no design could meet it there; they count
        as not met), ``not_settled`` (draws where the candidate's figure is
        NaN: the rod never settled, which never meets a target), ``nominal``
        (the candidate's figure on draw 0), and the
        ``median``, ``min`` and ``max`` of the candidate's figure over the
        draws that have one.

    Raises
    ------
    ParameterError
        `table` without one of the columns ``draw, load_kg, orientation,
        reachable`` of :func:`compare_designs`, or what `targets` raises.

    Examples
    --------
    >>> t = pd.DataFrame({"design": ["a", "b"] * 2, "draw": [0, 0, 1, 1], "load_kg": 0.0,
    ...                   "orientation": "horizontal", "reachable": True, "iae_mm_s": [50.0, 40.0, 50.0, 49.0]})
    >>> def lower(rows, *, baseline, candidate):
    ...     b, c = (float(rows.loc[rows.design == d, "iae_mm_s"].iloc[0]) for d in (baseline, candidate))
    ...     return pd.DataFrame([{"target": "20 % lower", "case": "0 kg horizontal", "metric": "iae_mm_s",
    ...                           "candidate": c, "met": c <= 0.8 * b}])
    >>> r = target_rates(t, lower, baseline="a", candidate="b")
    >>> r[["target", "draws", "met", "unreachable", "nominal", "median"]].to_numpy().tolist()
    [['20 % lower', 2, 1, 0, 40.0, 44.5]]
    """
    missing = [c for c in ("draw", "load_kg", "orientation", "reachable") if c not in getattr(table, "columns", ())]
    if missing:
        raise ParameterError(f"table must be a compare_designs() table; it has no column {missing[0]!r}")
    # the targets name their case by LoadCase.label(): the same key here
    reach = {(int(r.draw), LoadCase(r.load_kg, r.orientation).label()): bool(r.reachable)
             for r in table[["draw", "load_kg", "orientation", "reachable"]].itertuples()}
    per_draw = [targets(rows, baseline=baseline, candidate=candidate).assign(draw=draw)
                for draw, rows in table.groupby("draw", sort=True)]
    every = pd.concat(per_draw, ignore_index=True)
    out = []
    for name, rows in every.groupby("target", sort=False):
        values = rows["candidate"].to_numpy(dtype=float)
        finite = values[np.isfinite(values)]
        nominal = rows.loc[rows["draw"] == rows["draw"].min()].iloc[0]
        out.append({"target": name, "case": nominal["case"], "metric": nominal["metric"], "draws": len(rows),
                    "met": int(rows["met"].sum()),
                    "unreachable": int(sum(not reach.get((int(d), c), True) for d, c in zip(rows["draw"], rows["case"]))),
                    "not_settled": int((~np.isfinite(values)).sum()),
                    "nominal": float(nominal["candidate"]),
                    "median": float(np.median(finite)) if finite.size else math.nan,
                    "min": float(finite.min()) if finite.size else math.nan,
                    "max": float(finite.max()) if finite.size else math.nan})
    return pd.DataFrame(out)


#: The offset-free PFC-O's targets on the twin: the paper's 1.49 % steady-state error at
#: 10 kg vertical brought below 0.1 %, no worse IAE at 0 kg than today's PFC-O, and the
#: command's chatter after settling at 0 kg cut at least 5-fold (it wears the valves):
#: (name, case, metric, how the candidate must compare, the bound).
OFFSET_FREE_TARGETS = (
    ("10 kg vertical steady-state error", (10.0, "vertical"), "steady_state_error_percent", "below", 0.1),
    ("0 kg IAE no worse than today", (0.0, "horizontal"), "iae_mm_s", "no worse", 1.0),
    ("0 kg horizontal sign changes of u after settling", (0.0, "horizontal"), "u_sign_changes_settled",
     "times lower", 5.0),
    ("0 kg horizontal RMS of u after settling", (0.0, "horizontal"), "u_rms_settled_pwm", "times lower", 5.0),
)


def offset_free_targets(table: pd.DataFrame, *, baseline: str, candidate: str) -> pd.DataFrame:
    """The offset-free PFC-O's targets, computed from a :func:`compare_designs` table: today's vs the offset-free figures.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`compare_designs`, holding the designs `baseline` and `candidate`
        and the cases 0 kg horizontal and 10 kg vertical.
    baseline, candidate : str, keyword-only
        Names of today's PFC-O and of the offset-free design in `table`.

    Returns
    -------
    pandas.DataFrame
        One row per :data:`OFFSET_FREE_TARGETS` entry: ``target, case, metric,
        baseline, candidate, required, met``. "below": |candidate| < bound
        (the paper's 1.49 % is in :data:`PAPER_TABLE4_VERTICAL`); "no worse":
        candidate <= baseline; "times lower": candidate <= baseline / bound
        (a baseline of 0 cannot be bettered 5 times: met only if the
        candidate is 0 too). NaN (not settled) never meets a target.

    Raises
    ------
    ParameterError
        A design or case missing from `table`.
    """
    rows = []
    for name, (load, orientation), metric, how, bound in OFFSET_FREE_TARGETS:
        got = {}
        for role, design in (("baseline", baseline), ("candidate", candidate)):
            sel = table[(table["design"] == design) & (table["load_kg"] == load) & (table["orientation"] == orientation)]
            if len(sel) != 1:
                raise ParameterError(f"table must hold design {design!r} at {load:g} kg {orientation} once; "
                                     f"got {len(sel)} rows")
            got[role] = float(sel[metric].iloc[0])
        b, c = got["baseline"], got["candidate"]
        if how == "below":
            required, met = f"|value| < {bound:g}", abs(c) < bound
        elif how == "no worse":
            required, met = f"<= {b:.4g} (today)", c <= b
        else:
            required, met = f"<= {b / bound:.4g} (today / {bound:g})", c <= b / bound if b > 0 else c == 0
        rows.append({"target": name, "case": LoadCase(load, orientation).label(), "metric": metric,
                     "baseline": b, "candidate": c, "required": required, "met": bool(met)})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- old names
#: Names this module's functions went by, kept for one release with a DeprecationWarning.
_RENAMED = {"compare": "compare_designs"}


def __getattr__(name: str):
    """An old name still works (PEP 562), warning with its new one."""
    return v.renamed_attribute(__name__, name, _RENAMED, globals())
