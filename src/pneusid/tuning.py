"""Tuning PFC-O: the paper's λ/n1 grid, selection rules, and a global optimiser.

Section 4.1 of Osman et al. (2015): choose λ; for n1 = 1, 2, ... find the law;
keep the n1 whose closed-loop dynamics are closest to the chosen λ; simulate;
otherwise re-choose λ, searched in 0.05 increments (the paper's alternative to
a PSO global search).

Every design of the grid is evaluated by simulating the *saturated* closed
loop -- PFC-O with its observer, the command clipped to ±u_limit and the
clipped value fed to the observer -- on the linear model, 64 designs to a
batch (:func:`pneusid.simulate.pfco_batch`), and measured with
:func:`pneusid.metrics.batch_step_metrics` under one
:class:`pneusid.metrics.MetricOptions` (default
:data:`~pneusid.metrics.DEFAULT_METRIC_OPTIONS`, the project's one set of
definitions). The law of every row is :func:`pneusid.pfc.pfc_gains`, the
function :func:`pneusid.pfc.design_pfc` calls: a row holds exactly the K,
beta and poles ``design_pfc`` gives for its (λ, n1), or the very reason
``design_pfc`` refuses it with (column ``refusal``).

"Closest to the chosen λ" is read as: the dominant closed-loop pole (largest
modulus) of eig(A − B K) nearest λ, ``|p_dom − λ|`` (a first-order reference
trajectory w(k+i) = r − (r − y) λ^i, eq. 7, is the dynamics of a pole at λ).
The grid gives it per row against the row's own λ (``dist_to_lam``: the
paper's loop "choose λ, search n1" run for every λ of the grid) and against
the one chosen λ (``dist_to_chosen_lam``).
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import time
import warnings
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
import pandas as pd
import scipy.optimize

from pneusid import _validate as v, montecarlo as mc
from pneusid import montecarlo as mc
from pneusid.constants import PWM_LIMIT, STROKE_MM
from pneusid.errors import DesignError, ParameterError, ParameterTypeError
from pneusid.gains import design_gains
from pneusid.loadcases import LOAD_CASES, LoadCase
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, MetricOptions, StepMetrics, batch_step_metrics
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.gate import DEFAULT_LAM_TOLERANCE, DEFAULT_MAX_RINGING_MODULUS, DEFAULT_MIN_DELAY_MARGIN_SAMPLES, ringing
from pneusid.pfc import FORMS, MAX_HORIZON, check_horizon, check_lam, checked_law, realize
from pneusid.poles import closed_loop_poles
from pneusid.robustness import loop_robustness, sensitivity_peak
from pneusid.simulate import pfco_batch, single_step

__all__ = [
    "DEFAULT_LAM_VALUES",
    "DEFAULT_MAX_RINGING_MODULUS",
    "DEFAULT_LAM_TOLERANCE",
    "RULES",
    "OBJECTIVES",
    "tune_grid",
    "evaluate",
    "select",
    "rank",
    "objective_values",
    "optimise",
    "OptimiseResult",
    "ROBUST_REFUSED_PENALTY_MM_S",
    "ROBUST_LAM_BOUNDS",
    "ROBUST_OBSERVER_POLE_BOUNDS",
    "ROBUST_DISTURBANCE_POLE_BOUNDS",
    "ROBUST_HOLD_BAND_BOUNDS",
    "robust_observer_poles",
    "RobustSettings",
    "RobustProgress",
    "RobustResult",
    "robust",
    "ROBUST_TARGETS",
    "robust_targets",
    "ROBUST_CHATTER_REFERENCE",
]

#: The paper's λ grid: 0.05 to 0.95 in 0.05 increments (section 4.1).
DEFAULT_LAM_VALUES = np.round(np.arange(0.05, 0.951, 0.05), 2)
#: Named selection rules of :func:`select`.
RULES = ("paper", "min_iae_no_overshoot")
#: Named objectives of :func:`optimise` and :func:`objective_values`.
OBJECTIVES = ("iae", "iae_no_overshoot")

# Objective penalties: mm·s per percent of overshoot, and for an unstable loop.
_OVERSHOOT_PENALTY = 1000.0
_UNSTABLE_PENALTY = 1e9
# Overshoot below this (percent) counts as none (round-off of a monotone response).
_OVERSHOOT_TOL = 1e-6
# Designs simulated and measured together by the grid: 64 responses of 1800 samples,
# position and command, are about 1.8 MB, which a processor's cache holds between passes.
_BLOCK = 64


@dataclass(frozen=True)
class _Setup:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Kob: np.ndarray
    ts_s: float
    n_samples: int


def _setup(model, observer_poles, duration_s, form) -> _Setup:
    sys = realize(model, form=form)
    A = np.asarray(sys.A, dtype=float)
    B = np.asarray(sys.B, dtype=float).reshape(-1)
    C = np.asarray(sys.C, dtype=float).reshape(-1)
    ts = float(sys.dt)
    n_samples = int(round(v.positive(duration_s, "duration_s") / ts))
    if n_samples < 2:
        raise ParameterError(f"duration_s = {duration_s} s is shorter than 2 samples of {ts} s")
    Kob = np.asarray(design_observer(A, C, observer_poles).Kob, dtype=float)
    return _Setup(A, B, C, Kob, ts, n_samples)


# --------------------------------------------------------------------------- core
def _evaluate(s: _Setup, lam, n1, *, chosen_lam, step_mm, u_limit, options) -> pd.DataFrame:
    """The designs' table on inputs checked once by the public caller (:func:`evaluate`,
    :func:`tune_grid`)."""
    g = checked_law(s.A, s.B, s.C, lam, [n1])  # the one PFC law (eq. 12), as design_pfc
    authority = g.authority
    n = s.A.shape[0]
    m = g.lam.size
    poles = np.full((m, n), np.nan + 0j)  # no law, no poles
    if authority.any():
        poles[authority] = closed_loop_poles(s.A, s.B, g.K[authority])
    dominant = poles[:, 0]
    r = np.full(s.n_samples, float(step_mm))
    metrics = {f: np.full(m, np.nan) for f in StepMetrics.__dataclass_fields__}
    rows = np.nonzero(authority)[0]
    for start in range(0, rows.size, _BLOCK):
        # a block of designs at a time: its responses stay in the processor's cache from the
        # simulation through the metrics' passes (each metric is row by row, so the same bits)
        block = rows[start:start + _BLOCK]
        run = pfco_batch(s.A, s.B, s.C, g.K[block], g.beta[block], s.Kob, r, ts_s=s.ts_s, u_limit=u_limit)
        res = batch_step_metrics(run.time_s, run.position_mm, r_final=float(step_mm), u=run.u_pwm, options=options)
        for f in metrics:  # the fields themselves: as_dict() would deep-copy every array
            metrics[f][block] = getattr(res, f)
    cols = {"lam": g.lam, "n1": g.n1}
    cols.update({f"K_{i + 1}": g.K[:, i] for i in range(n)})
    cols["beta"] = g.beta
    cols["h_n1"] = g.h_n1
    cols.update({f"pole_{i + 1}": poles[:, i] for i in range(n)})
    cols["dominant_pole"] = dominant
    cols["dominant_abs"] = np.abs(dominant)
    cols["dist_to_lam"] = np.abs(dominant - g.lam)
    cols["dist_to_chosen_lam"] = np.abs(dominant - chosen_lam)
    stable = authority & (np.abs(poles).max(axis=1) < 1.0)
    cols["stable"] = stable
    cols["authority"] = authority
    # the design gate of pneusid.gate.check_design, row by row (the observer poles
    # are inside the unit circle and below the ringing limit by construction of
    # the grid's one observer, checked in _setup)
    ringing_rows = ringing(poles, DEFAULT_MAX_RINGING_MODULUS).any(axis=1)
    cols["ringing"] = ringing_rows
    ms, dm = np.full(m, np.nan), np.full(m, np.nan)
    if stable.any():  # Ms and the delay margin of the PFC-O loop at the plant input (pneusid.robustness)
        # one frequency sweep of every stable design gives both (the figures of
        # sensitivity_peak and delay_margin, to round-off), from the poles found above
        ms[stable], _, dm[stable] = loop_robustness(s.A, s.B, s.C, g.K[stable], s.Kob, ts_s=s.ts_s,
                                                    closed_loop_poles=poles[stable])
    cols["ms"] = ms
    cols["delay_margin_samples"] = dm
    cols["gate_pass"] = (stable & ~ringing_rows & (np.abs(dominant - g.lam) <= DEFAULT_LAM_TOLERANCE)
                         & (dm >= DEFAULT_MIN_DELAY_MARGIN_SAMPLES))
    cols["refusal"] = pd.Series(g.refusal, dtype=object)  # None where the law exists
    cols.update(metrics)
    df = pd.DataFrame(cols)
    df.attrs.update({"chosen_lam": float(chosen_lam), "step_mm": float(step_mm),
                     "u_limit": float(u_limit), "duration_s": s.n_samples * s.ts_s,
                     "ts_s": s.ts_s, "observer_Kob": s.Kob.tolist(),
                     "metric_options": options.as_dict(), "metric_definitions": options.describe()})
    return df


# --------------------------------------------------------------------------- API
def evaluate(
    model,
    lam,
    n1,
    *,
    chosen_lam: float = 0.95,
    observer_poles=PAPER_OBSERVER_POLES,
    step_mm: float = 100.0,
    duration_s: float = 18.0,
    u_limit: float = PWM_LIMIT,
    form: str | None = "observable",
    options: MetricOptions = DEFAULT_METRIC_OPTIONS,
) -> pd.DataFrame:
    """Evaluate arbitrary PFC-O designs ``(lam[i], n1[i])`` in one batch.

    Parameters and columns as :func:`tune_grid`, for a list of designs
    instead of a grid.

    Parameters
    ----------
    model : control.TransferFunction, control.StateSpace or ModelFile
    lam : array_like, shape (m,)
        λ of each design, in (0, 1).
    n1 : array_like of int, shape (m,)
        Coincidence point of each design, >= 1.
    chosen_lam, observer_poles, step_mm, duration_s, u_limit, form, options
        See :func:`tune_grid`.

    Returns
    -------
    pandas.DataFrame
        One row per design.

    Examples
    --------
    >>> import control
    >>> G = control.tf([0, 0.5], [1, -0.5], 0.01)
    >>> df = evaluate(G, [0.8], [1], observer_poles=[0.1], step_mm=1.0, duration_s=1.0)
    >>> round(float(df.loc[0, "dominant_pole"].real), 6), bool(df.loc[0, "stable"])
    (0.8, True)
    """
    lam = check_lam(lam, "lam")
    n1 = check_horizon(n1, "n1")
    if n1.shape != lam.shape:
        raise ParameterError(f"lam and n1 must have the same length; got {lam.size} and {n1.size}")
    return _checked_evaluate(model, lam, n1, chosen_lam=chosen_lam, observer_poles=observer_poles,
                             step_mm=step_mm, duration_s=duration_s, u_limit=u_limit, form=form,
                             options=options)


def _checked_evaluate(model, lam, n1, *, chosen_lam, observer_poles, step_mm, duration_s, u_limit, form,
                      options) -> pd.DataFrame:
    """:func:`_evaluate` after checking the arguments both public functions share (once each)."""
    return _evaluate(_setup(model, observer_poles, duration_s, form), lam, n1,
                     chosen_lam=check_lam(chosen_lam, "chosen_lam")[0],
                     step_mm=v.real(step_mm, "step_mm"), u_limit=v.positive(u_limit, "u_limit"),
                     options=v.instance(options, "options", MetricOptions))


def tune_grid(
    model,
    *,
    lam_values=DEFAULT_LAM_VALUES,
    n1_max: int = 30,
    chosen_lam: float = 0.95,
    observer_poles=PAPER_OBSERVER_POLES,
    step_mm: float = 100.0,
    duration_s: float = 18.0,
    u_limit: float = PWM_LIMIT,
    form: str | None = "observable",
    options: MetricOptions = DEFAULT_METRIC_OPTIONS,
) -> pd.DataFrame:
    """The paper's λ/n1 grid (section 4.1), every design simulated saturated.

    Parameters
    ----------
    model : control.TransferFunction, control.StateSpace or ModelFile
        The identified model (u in PWM counts, y in mm).
    lam_values : array_like, keyword-only
        λ values; default 0.05, 0.10, ..., 0.95.
    n1_max : int, keyword-only
        Coincidence points n1 = 1..n1_max.
    chosen_lam : float, keyword-only
        The λ of the paper's selection rule (0.95 in the paper).
    observer_poles : sequence of float, keyword-only
        eig(A − Kob C); default the paper's 0.05, 0.04, 0.001.
    step_mm : float, keyword-only
        Step size of the evaluation (mm), from rest at 0.
    duration_s : float, keyword-only
        Simulated time (s); 18 s = 1800 samples at Ts = 0.01 s.
    u_limit : float, keyword-only
        Saturation ±u_limit (PWM counts; default the 8-bit PWM's
        :data:`pneusid.constants.PWM_LIMIT`).
    form : str or None, keyword-only
        Realisation (:func:`pneusid.pfc.realize`); poles and responses do not
        depend on it, K does.
    options : MetricOptions, keyword-only
        The step-metric definitions (default
        :data:`pneusid.metrics.DEFAULT_METRIC_OPTIONS`); recorded in
        ``df.attrs["metric_options"]`` and ``df.attrs["metric_definitions"]``.

    Returns
    -------
    pandas.DataFrame
        One row per (λ, n1), λ-major: ``lam, n1, K_1..K_n, beta, h_n1,
        pole_1..pole_n`` (complex, by decreasing modulus), ``dominant_pole,
        dominant_abs, dist_to_lam`` (``|p_dom − λ|``), ``dist_to_chosen_lam``
        (``|p_dom − chosen_lam|``), ``stable`` (all ``|p| < 1``),
        ``authority`` (H_n1 not ~0; K, beta, poles and metrics NaN without),
        ``ringing`` (a pole :func:`pneusid.gate.ringing` flags), ``gate_pass``
        (stable, not ringing, dominant pole within
        :data:`pneusid.gate.DEFAULT_LAM_TOLERANCE` of λ, delay margin at least
        :data:`pneusid.gate.DEFAULT_MIN_DELAY_MARGIN_SAMPLES`: the design gate),
        ``ms`` (sensitivity peak of the PFC-O loop at the plant input,
        :func:`pneusid.robustness.sensitivity_peak`; NaN when unstable),
        ``delay_margin_samples`` (its delay margin,
        :func:`pneusid.robustness.delay_margin`; NaN when unstable),
        ``refusal`` (None, or why :func:`pneusid.pfc.design_pfc` refuses the
        design, the same text), and the :class:`StepMetrics` fields of the
        saturated PFC-O step response (``overshoot_percent, rise_time_s,
        settling_time_s, steady_state_error_percent, iae_mm_s, ise,
        control_effort, peak_abs_u``). ``df.attrs`` holds the conditions.

    Raises
    ------
    ParameterError
        λ outside (0, 1), n1_max outside 1..MAX_HORIZON, bad observer poles,
        bad options (:mod:`pneusid._validate`).
    ParameterTypeError
        An argument of the wrong type (``n1_max="3"``).
    DesignError
        A model PFC cannot use, or an unobservable realisation.

    Examples
    --------
    >>> import control
    >>> G = control.tf([0, 0.5], [1, -0.5], 0.01)
    >>> df = tune_grid(G, lam_values=[0.5, 0.8], n1_max=2, observer_poles=[0.1],
    ...                duration_s=1.0)
    >>> df[["lam", "n1"]].to_numpy().tolist()
    [[0.5, 1.0], [0.5, 2.0], [0.8, 1.0], [0.8, 2.0]]
    """
    lam = check_lam(lam_values, "lam_values")
    n1_max = v.integer(n1_max, "n1_max", minimum=1, maximum=MAX_HORIZON)
    L, N1 = np.meshgrid(lam, np.arange(1, n1_max + 1), indexing="ij")
    return _checked_evaluate(model, L.ravel(), N1.ravel(), chosen_lam=chosen_lam,
                             observer_poles=observer_poles, step_mm=step_mm, duration_s=duration_s,
                             u_limit=u_limit, form=form, options=options)


def _ringing(df: pd.DataFrame, max_modulus: float) -> np.ndarray:
    poles = df[[c for c in df.columns if c.startswith("pole_")]].to_numpy(complex)
    return ringing(poles, max_modulus).any(axis=1)  # the one definition (pneusid.pfc)


# What a failed gate threshold of a rule asks the user to change, by keyword (and the
# pneusid tune option that sets it).
_GATE_ADVICE = {
    "max_ringing_modulus": "a larger coincidence point (n1_max, --n1-max) or the limit itself (--max-ringing-modulus)",
    "lam_tolerance": "another lambda (chosen_lam, --lam-chosen) or the limit itself (--lam-tolerance)",
    "min_delay_margin_samples": "faster observer poles (observer_poles, --observer-poles, e.g. 0.5 0.4 0.3: a slow "
                                "estimate is most of the loop's lag), the model's input compensation "
                                "(--input-compensation), or the limit itself (--min-delay-margin; the valves alone "
                                "lag about 0.2 sample)",
    "max_ms": "a slower lambda (--lam-chosen) or the bound itself (--max-ms)",
}


def _gate(cand: pd.DataFrame, rule: str, lam_tolerance, max_ringing_modulus, max_ms,
          min_delay_margin=DEFAULT_MIN_DELAY_MARGIN_SAMPLES) -> pd.DataFrame:
    """Leave out the designs the design gate (pneusid.gate.check_design) refuses, and
    those above the Ms bound; when nothing is left the message says which threshold
    failed for how many candidates, the best value among them, and what to change."""
    n_start = len(cand)
    counts = []
    for name, limit, keep, column, best in (
        ("max_ringing_modulus", max_ringing_modulus,
         lambda c, x: ~_ringing(c, float(x)), None, None),
        ("lam_tolerance", lam_tolerance,
         lambda c, x: (c["dist_to_lam"] <= float(x)).to_numpy(), "dist_to_lam", "min"),
        ("min_delay_margin_samples", min_delay_margin,
         lambda c, x: (c["delay_margin_samples"] >= float(x)).to_numpy(), "delay_margin_samples", "max"),
        ("max_ms", max_ms,
         lambda c, x: (c["ms"] <= float(x)).to_numpy(), "ms", "min"),
    ):
        if limit is None:
            continue
        kept = cand[keep(cand, limit)]
        counts.append(f"{len(cand) - len(kept)} fail {name} = {limit:g}")
        if kept.empty:
            what = {"max_ringing_modulus": f"has a closed-loop pole of negative real part (or complex) with "
                                           f"modulus > max_ringing_modulus = {limit:g}",
                    "lam_tolerance": f"has its dominant pole more than lam_tolerance = {limit:g} from its lambda",
                    "min_delay_margin_samples": f"has a delay margin below min_delay_margin_samples = {limit:g}",
                    "max_ms": f"has a sensitivity peak Ms above max_ms = {limit:g}"}[name]
            values = cand[column].to_numpy(float) if column else None
            nearest = ""
            if values is not None and np.isfinite(values).any():
                i = int(np.nanargmax(values) if best == "max" else np.nanargmin(values))
                row = cand.iloc[i]
                nearest = (f" (the nearest: {column} = {values[i]:.3g} at lambda = {row['lam']:g}, "
                           f"n1 = {int(row['n1'])})")
            raise DesignError(
                f"rule {rule!r}: no candidate passes the design gate: of {n_start} stable candidates, "
                f"{'; '.join(counts)}, so every one left {what}{nearest}; to admit designs change "
                f"{_GATE_ADVICE[name]}")
        cand = kept
    return cand


def rank(df: pd.DataFrame, rule: str = "paper", *, chosen_lam: float | None = None,
         max_overshoot_percent: float = 0.0,
         max_ringing_modulus: float | None = DEFAULT_MAX_RINGING_MODULUS,
         lam_tolerance: float | None = DEFAULT_LAM_TOLERANCE,
         max_ms: float | None = None,
         min_delay_margin_samples: float | None = DEFAULT_MIN_DELAY_MARGIN_SAMPLES) -> pd.DataFrame:
    """The designs a named rule admits, best first (see :func:`select`).

    Returns
    -------
    pandas.DataFrame
        The admitted rows of `df`, sorted by the rule's criterion (ties to the
        smaller n1).

    Raises
    ------
    ParameterError
        Unknown rule.
    DesignError
        No design satisfies the rule.
    """
    v.choice(rule, "rule", RULES)
    if max_ms is not None:
        max_ms = v.real(max_ms, "max_ms", minimum=1.0)
    if rule == "paper":
        lam = float(df.attrs.get("chosen_lam", np.nan) if chosen_lam is None else chosen_lam)
        cand = df[np.isclose(df["lam"], lam, rtol=0, atol=1e-9) & df["stable"]]
        if cand.empty:
            raise DesignError(
                f"rule 'paper': no stable design with lam = {lam} in the table "
                f"(lam values {sorted(set(df['lam'].round(6)))})"
            )
        cand = _gate(cand, rule, lam_tolerance, max_ringing_modulus, max_ms, min_delay_margin_samples)
        return cand.sort_values(["dist_to_lam", "n1"], kind="stable")
    # rule == "min_iae_no_overshoot"
    cand = df[df["stable"] & (df["overshoot_percent"] <= max_overshoot_percent + _OVERSHOOT_TOL)]
    if cand.empty:
        raise DesignError(
            f"rule 'min_iae_no_overshoot': no stable design with overshoot <= "
            f"{max_overshoot_percent} %"
        )
    cand = _gate(cand, rule, lam_tolerance, max_ringing_modulus, max_ms, min_delay_margin_samples)
    return cand.sort_values(["iae_mm_s", "n1"], kind="stable")


def select(df: pd.DataFrame, rule: str | Callable = "paper", *, chosen_lam: float | None = None,
           max_overshoot_percent: float = 0.0,
           max_ringing_modulus: float | None = DEFAULT_MAX_RINGING_MODULUS,
           lam_tolerance: float | None = DEFAULT_LAM_TOLERANCE,
           max_ms: float | None = None,
           min_delay_margin_samples: float | None = DEFAULT_MIN_DELAY_MARGIN_SAMPLES) -> pd.Series:
    """Pick one design of a :func:`tune_grid` table.

    Both named rules only admit designs that pass the design gate of
    :func:`pneusid.gate.check_design` (stable, no ringing, dominant pole within
    `lam_tolerance` of λ, delay margin at least
    :data:`pneusid.gate.DEFAULT_MIN_DELAY_MARGIN_SAMPLES`), so what they pick can
    be exported.

    Parameters
    ----------
    df : pandas.DataFrame
        From :func:`tune_grid` or :func:`evaluate`.
    rule : {"paper", "min_iae_no_overshoot"} or callable
        "paper" (section 4.1): among the stable designs with λ = `chosen_lam`,
        the n1 whose dominant closed-loop pole is nearest λ (smallest
        ``dist_to_lam``; ties to the smaller n1), leaving out ringing designs
        (see `max_ringing_modulus`).
        "min_iae_no_overshoot": the stable design of least IAE whose overshoot
        is at most `max_overshoot_percent`.
        A callable gets `df` and returns the index label of its choice.
    chosen_lam : float, keyword-only
        For "paper"; default ``df.attrs["chosen_lam"]``.
    max_overshoot_percent : float, keyword-only
        For "min_iae_no_overshoot" (overshoot below 1e-6 % counts as none).
    max_ringing_modulus : float or None, keyword-only
        Designs with a closed-loop pole of negative real part (or complex) and
        modulus above this are left out (:func:`pneusid.gate.ringing`). Such a
        pole makes the command alternate sign from sample to sample
        ("ringing"); with n1 = 1 the PFC law places poles exactly on the
        model's zeros (a cancellation), which for eq. (1) puts one at -0.73,
        so its dominant pole equals λ exactly and the bare rule would always
        pick it (Åström & Wittenmark, *Computer-Controlled Systems*, on
        cancelling zeros near -1). None keeps every design.
    lam_tolerance : float or None, keyword-only
        Designs whose dominant pole lies further than this from their λ are
        left out (:data:`pneusid.gate.DEFAULT_LAM_TOLERANCE`); None keeps them.
    max_ms : float or None, keyword-only
        Bound on the sensitivity peak Ms of the PFC-O loop (column ``ms``,
        :func:`pneusid.robustness.sensitivity_peak`), e.g. 2
        (:data:`pneusid.robustness.MS_GUIDELINE`); None: no bound.
    min_delay_margin_samples : float or None, keyword-only
        Designs whose PFC-O loop has a smaller delay margin (column
        ``delay_margin_samples``) are left out (the gate's
        :data:`pneusid.gate.DEFAULT_MIN_DELAY_MARGIN_SAMPLES`); None keeps them.

    Returns
    -------
    pandas.Series
        The selected row (its name is the row's index label).

    Raises
    ------
    ParameterError
        Unknown rule.
    DesignError
        No design satisfies the rule, or the callable returned a label not in `df`.

    Examples
    --------
    >>> import control
    >>> G = control.tf([0, 0.5], [1, -0.5], 0.01)
    >>> df = tune_grid(G, lam_values=[0.5, 0.8], n1_max=3, observer_poles=[0.1],
    ...                duration_s=1.0, chosen_lam=0.8)
    >>> row = select(df, "paper")
    >>> float(row["lam"]), int(row["n1"])
    (0.8, 1)
    """
    if callable(rule):
        label = rule(df)
        if label not in df.index:
            raise DesignError(f"the selection rule returned {label!r}, which is not a row label of df")
        return df.loc[label]
    return rank(df, rule, chosen_lam=chosen_lam, max_overshoot_percent=max_overshoot_percent,
                max_ringing_modulus=max_ringing_modulus, lam_tolerance=lam_tolerance,
                max_ms=max_ms, min_delay_margin_samples=min_delay_margin_samples).iloc[0]


def objective_values(df: pd.DataFrame, objective: str | Callable = "iae_no_overshoot") -> np.ndarray:
    """The optimiser's objective for each row of an evaluation table.

    Parameters
    ----------
    df : pandas.DataFrame
        From :func:`tune_grid` or :func:`evaluate`.
    objective : {"iae", "iae_no_overshoot"} or callable
        "iae": IAE (mm·s); "iae_no_overshoot": IAE + 1000 mm·s per percent of
        overshoot. Unstable designs or designs without authority get 1e9.
        A callable maps the DataFrame to an array of values (lower is better).

    Returns
    -------
    ndarray, shape (len(df),)

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"iae_mm_s": [40.0, 30.0], "overshoot_percent": [0.0, 1.0],
    ...                    "stable": [True, True]})
    >>> objective_values(df).tolist()
    [40.0, 1030.0]
    """
    if callable(objective):
        values = np.asarray(objective(df), dtype=float).reshape(-1)
        if values.size != len(df):
            raise DesignError(f"the objective returned {values.size} values for {len(df)} designs")
    elif objective == "iae":
        values = df["iae_mm_s"].to_numpy(dtype=float)
    elif objective == "iae_no_overshoot":
        values = (df["iae_mm_s"].to_numpy(dtype=float)
                  + _OVERSHOOT_PENALTY * df["overshoot_percent"].to_numpy(dtype=float))
    else:
        v.choice(objective, "objective", OBJECTIVES)
    bad = ~df["stable"].to_numpy(dtype=bool) | ~np.isfinite(values)
    return np.where(bad, _UNSTABLE_PENALTY, values)


def _population(x, bounds, integrality) -> list[np.ndarray]:
    """The designs of one generation of ``differential_evolution(vectorized=True)``.

    `x` has shape (n_parameters, S) (or (n_parameters,) for one design); each
    row is clipped to its bounds and the integer ones rounded, as scipy's
    ``integrality`` rounds them, so a design is the same whichever way it came.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float).T).T  # (n_parameters, S)
    rows = []
    for row, (lo, hi), integer in zip(x, bounds, integrality):
        row = np.clip(np.round(row) if integer else row, lo, hi)
        rows.append(row)
    return rows


def _differential_evolution(population_objective, bounds, integrality, *, seed, maxiter, popsize, tol,
                            on_generation=None) -> scipy.optimize.OptimizeResult:
    """The one global search of this module: scipy's differential evolution, seeded.

    ``vectorized=True`` with ``updating="deferred"``: every generation's whole
    population is one call of `population_objective` (one batch of
    simulations); no polishing (the objective is a simulation, not smooth in
    n1). ``on_generation(generation, x_best, f_best)`` after each generation.
    """
    generation = [0]

    def callback(intermediate_result):
        generation[0] += 1
        on_generation(generation[0], np.asarray(intermediate_result.x, dtype=float),
                      float(intermediate_result.fun))

    return scipy.optimize.differential_evolution(
        population_objective, bounds=bounds, integrality=integrality, vectorized=True,
        updating="deferred", polish=False, maxiter=maxiter, popsize=popsize, tol=tol,
        rng=np.random.default_rng(seed), callback=callback if on_generation else None,
    )


@dataclass(frozen=True)
class OptimiseResult:
    """Result of :func:`optimise`.

    Attributes
    ----------
    lam : float
        Best λ found.
    n1 : int
        Best coincidence point.
    objective : float
        Its objective value.
    row : pandas.Series
        Its evaluation (columns of :func:`tune_grid`).
    n_evaluations : int
        Designs simulated.
    scipy_result : scipy.optimize.OptimizeResult
        The optimiser's own result.
    """

    lam: float
    n1: int
    objective: float
    row: pd.Series
    n_evaluations: int
    scipy_result: scipy.optimize.OptimizeResult


def optimise(
    model,
    *,
    objective: str | Callable = "iae_no_overshoot",
    lam_bounds=(0.05, 0.95),
    n1_max: int = 30,
    observer_poles=PAPER_OBSERVER_POLES,
    step_mm: float = 100.0,
    duration_s: float = 18.0,
    u_limit: float = PWM_LIMIT,
    form: str | None = "observable",
    options: MetricOptions = DEFAULT_METRIC_OPTIONS,
    seed: int = 0,
    maxiter: int = 60,
    tol: float = 1e-10,
    popsize: int = 15,
    progress: Callable | bool | None = None,
) -> OptimiseResult:
    """Global search over continuous λ and integer n1 (the paper's PSO remark).

    Uses ``scipy.optimize.differential_evolution`` with
    ``integrality=[False, True]``, seeded, and ``vectorized=True``: each
    generation's whole population is simulated in one batch like the grid.

    Parameters
    ----------
    model : control.TransferFunction, control.StateSpace or ModelFile
    objective : {"iae", "iae_no_overshoot"} or callable, keyword-only
        See :func:`objective_values`.
    lam_bounds : (float, float), keyword-only
        Search interval of λ, inside (0, 1).
    n1_max : int, keyword-only
        n1 is searched in 1..n1_max.
    observer_poles, step_mm, duration_s, u_limit, form, options
        As :func:`tune_grid`.
    seed : int, keyword-only
        Seed of the optimiser's ``np.random.default_rng``.
    maxiter, popsize : int, keyword-only
        Passed to ``differential_evolution``.
    tol : float, keyword-only
        Its relative convergence tolerance; the default (1e-10) lets it run
        all `maxiter` generations, as the IAE surface is very flat near its
        minimum (a loose tolerance stops short of the grid's best).
    progress : callable, bool or None, keyword-only
        Called after each generation as ``progress(generation, lam, n1,
        objective)``; ``True`` logs one line per generation (:func:`pneusid._validate.progress`).

    Returns
    -------
    OptimiseResult

    Raises
    ------
    ParameterError
        Bounds outside (0, 1), bad n1_max, unknown objective, bad options.
    ParameterTypeError
        An argument of the wrong type.

    Examples
    --------
    >>> import control
    >>> G = control.tf([0, 0.5], [1, -0.5], 0.01)
    >>> res = optimise(G, observer_poles=[0.1], n1_max=3, duration_s=1.0, maxiter=5)
    >>> 0.05 <= res.lam <= 0.95, 1 <= res.n1 <= 3
    (True, True)
    """
    lo, hi = check_lam(v.vector(lam_bounds, "lam_bounds", size=2), "lam_bounds")
    if not lo < hi:
        raise ParameterError(f"lam_bounds must satisfy 0 < lo < hi < 1; got {tuple(lam_bounds)!r}")
    n1_max = v.integer(n1_max, "n1_max", minimum=1, maximum=MAX_HORIZON)
    if not callable(objective):
        v.choice(objective, "objective", OBJECTIVES)
    options = v.instance(options, "options", MetricOptions)
    seed = v.seed(seed)
    maxiter = v.integer(maxiter, "maxiter", minimum=1)
    popsize = v.integer(popsize, "popsize", minimum=1)
    tol = v.positive(tol, "tol")
    step_mm = v.real(step_mm, "step_mm")
    s = _setup(model, observer_poles, duration_s, form)
    ul = v.positive(u_limit, "u_limit")
    count = [0]

    def evaluate_population(x):
        lam, n1 = _population(x, [(lo, hi), (1, n1_max)], [False, True])
        n1 = n1.astype(int)
        df = _evaluate(s, lam, n1, chosen_lam=float(lam[0]), step_mm=step_mm, u_limit=ul,
                       options=options)
        count[0] += lam.size
        return objective_values(df, objective)

    report = v.progress(progress, line=lambda generation, lam_b, n1_b, f_b: (
        f"generation {generation}: lam={lam_b:.4f} n1={n1_b} objective={f_b:.4f}"))

    def on_generation(generation, x, f_b):
        lam_b, n1_b = x
        report(generation, float(lam_b), int(round(n1_b)), f_b)

    res = _differential_evolution(evaluate_population, [(lo, hi), (1, n1_max)], [False, True],
                                  seed=seed, maxiter=maxiter, popsize=popsize, tol=tol,
                                  on_generation=on_generation if report else None)
    lam_best, n1_best = float(res.x[0]), int(round(res.x[1]))
    row = _evaluate(s, np.array([lam_best]), np.array([n1_best]), chosen_lam=lam_best,
                    step_mm=step_mm, u_limit=ul, options=options).iloc[0]
    return OptimiseResult(lam=lam_best, n1=n1_best, objective=float(res.fun), row=row,
                          n_evaluations=count[0], scipy_result=res)


# --------------------------------------------------------------------------- robust tuning
#: The objective of a design :func:`robust` refuses (the design gate, or Ms above
#: `max_ms`): every admitted design's IAE is at most stroke × duration (1000 mm·s
#: for a 5 s run), so a refused design ranks behind every admitted one.
ROBUST_REFUSED_PENALTY_MM_S = 1e6
#: Search interval of λ in :func:`robust`: below 0.5 the reference trajectory
#: (eq. 7) asks for a time constant under 1.5 samples, which the saturated valves
#: cannot follow; 0.99 is a 1 s time constant at Ts = 0.01 s.
ROBUST_LAM_BOUNDS = (0.5, 0.99)
#: Search interval of the largest observer pole in :func:`robust`.
ROBUST_OBSERVER_POLE_BOUNDS = (0.001, 0.9)
#: Search interval of the disturbance-observer pole (offset-free design).
ROBUST_DISTURBANCE_POLE_BOUNDS = (0.5, 0.99)
# The paper's observer poles 0.05, 0.04, 0.001 as ratios to the largest: robust
# tuning scales this set by one parameter (the largest pole) rather than
# searching every pole, which keeps the search at 3 parameters.
_OBSERVER_RATIOS = tuple(p / PAPER_OBSERVER_POLES[0] for p in PAPER_OBSERVER_POLES)


def robust_observer_poles(largest: float, n_states: int) -> tuple[float, ...]:
    """The observer poles :func:`robust` uses: the paper's set scaled to a largest pole.

    The paper's 0.05, 0.04, 0.001 are the ratios 1, 0.8, 0.02; a model of more
    states gets further poles each half the one before (distinct poles, so
    pole placement is well posed).

    Examples
    --------
    >>> robust_observer_poles(0.05, 3)
    (0.05, 0.04, 0.001)
    >>> robust_observer_poles(0.5, 4)
    (0.5, 0.4, 0.01, 0.005)
    """
    p = v.real(largest, "observer pole", minimum=0.0, maximum=1.0, include_minimum=False,
               include_maximum=False)
    n = v.integer(n_states, "n_states", minimum=1)
    ratios = list(_OBSERVER_RATIOS[:n])
    while len(ratios) < n:
        ratios.append(ratios[-1] / 2.0)
    return tuple(float(round(p * r, 12)) for r in ratios)


@dataclass(frozen=True)
class RobustResult:
    """Result of :func:`robust`.

    Attributes
    ----------
    gains : pneusid.gains.Gains
        The chosen design as ``pneusid design`` builds it
        (:func:`pneusid.gains.design_gains`: law, observer, verdict, margins),
        in memory; :attr:`design`, :attr:`observer`, :attr:`verdict`, :attr:`ms`
        are read from it.
    lam, n1, observer_pole, disturbance_pole
        The chosen parameters (``disturbance_pole`` None without the
        disturbance observer); the observer poles are
        :func:`robust_observer_poles` of ``observer_pole``.
    objective : float
        Its objective: the worst, or the stated quantile, of the IAE (mm·s) over
        the reachable scenarios, or of IAE ÷ bound (`relative`, no unit).
    objective_name : str
        ``"worst"``, ``"quantile 0.9"``, ``"worst relative"``, ...
    history : pandas.DataFrame
        One row per generation: ``generation, lam, n1, observer_pole``
        (``disturbance_pole``, ``hold_band_mm`` when searched),
        ``objective`` (the best so far: mm·s, or IAE ÷ bound when
        `relative`), ``designs``, ``refused`` and
        ``over_chatter`` (cumulative), ``seconds`` (since the start).
    table : pandas.DataFrame
        The chosen design per load case over the scenario draws:
        ``load_kg, orientation, draws, unreachable_draws, iae_worst_mm_s,
        iae_median_mm_s, iae_bound_worst_mm_s`` (the largest full-command
        bound of :func:`pneusid.montecarlo.full_command` over those draws: no
        design does better there) and, on the nominal twin (draw 0, when the set has
        it), ``iae_mm_s, steady_state_error_percent, overshoot_percent,
        u_sign_changes_settled, u_rms_settled_pwm``.
    evaluation : pneusid.montecarlo.Evaluation
        The chosen design on every scenario.
    full_command : pneusid.montecarlo.FullCommand
        The scenarios at full command: which the objective counts
        (:attr:`reachable`) and the least IAE possible in each.
    n_evaluations : int
        Designs simulated (each on every scenario).
    n_refused : int
        Designs the gate refused (not simulated).
    conditions : dict
        Scenarios, bounds, settings, executor, wall time, metric definitions.
    scipy_result : scipy.optimize.OptimizeResult
    """

    gains: object
    lam: float
    n1: int
    observer_pole: float
    disturbance_pole: float | None
    objective: float
    objective_name: str
    history: pd.DataFrame
    table: pd.DataFrame
    evaluation: object
    full_command: object
    n_evaluations: int
    n_refused: int
    conditions: dict
    scipy_result: scipy.optimize.OptimizeResult

    @property
    def design(self):
        """The chosen law, :class:`pneusid.pfc.PfcDesign` (λ, n1, K, β on the model's realisation)."""
        return self.gains.design

    @property
    def observer(self):
        """Its observer (:class:`pneusid.observer.ObserverDesign`; with the disturbance estimate when offset-free)."""
        return self.gains.observer

    @property
    def verdict(self):
        """The design gate's verdict of the chosen design."""
        return self.gains.verdict

    @property
    def ms(self) -> float:
        """Its sensitivity peak (PFC-O loop at the plant input)."""
        return float(self.gains.robustness["pfc-o"].ms)

    @property
    def reachable(self) -> np.ndarray:
        """The scenarios the objective counts (bool, shape (n_scenarios,))."""
        return self.full_command.reachable

    def objective_of(self, evaluation) -> np.ndarray:
        """The same objective for the designs of another evaluation on the same scenarios.

        E.g. the paper rule's worst IAE beside the robust design's:
        ``res.objective_of(montecarlo.evaluate_scenarios([paper], res.evaluation.scenarios))``.
        """
        if len(evaluation.scenarios) != len(self.evaluation.scenarios) or \
                evaluation.scenarios != self.evaluation.scenarios:
            raise ParameterError("objective_of needs an evaluation on the scenarios of this search")
        c = self.conditions
        return _robust_objective(evaluation.values("iae_mm_s"), self.full_command, c["quantile"], c["relative"])

    @property
    def observer_poles(self) -> tuple[float, ...]:
        """The chosen observer poles of the state (:func:`robust_observer_poles`)."""
        return robust_observer_poles(self.observer_pole, self.design.A.shape[0])


def _robust_objective(iae: np.ndarray, bound, q: float | None, relative: bool) -> np.ndarray:
    """The objective of each design (row of `iae`, one column per scenario): the worst or the `q`
    quantile over the reachable scenarios, of IAE or of IAE ÷ the full-command bound."""
    ok = bound.reachable
    x = iae[:, ok] / (bound.iae_lower_bound_mm_s[ok] if relative else 1.0)
    out = x.max(axis=1) if q is None else np.quantile(x, q, axis=1)
    return np.where(np.isfinite(out), out, ROBUST_REFUSED_PENALTY_MM_S)


def _as_bounds(value, name: str, lo: float, hi: float) -> tuple[float, float]:
    b = v.vector(value, name, size=2)
    a, c = float(b[0]), float(b[1])
    if not lo < a < c < hi:
        raise ParameterError(f"{name} must satisfy {lo:g} < low < high < {hi:g}; got {tuple(b.tolist())!r}")
    return a, c


#: Search interval of the hold band when :func:`robust` searches it (``hold_band_bounds``), mm.
ROBUST_HOLD_BAND_BOUNDS = (0.0, 1.0)


@dataclass(frozen=True)
class RobustSettings:
    """What :func:`robust` searches, under which constraints, and how: every option but
    the scenarios, the executor and the progress callback.

    Checked and normalised when built (the one check of each: the search trusts them);
    frozen, so one settings object describes one study. The defaults are the
    command line's (``pneusid tune --robust``) but for the scenario count.

    Attributes
    ----------
    objective : "worst" or float
        "worst": the largest IAE over the reachable scenarios; a float q in
        (0, 1): their q quantile (linear interpolation).
    relative : bool
        Take the worst (quantile) of IAE ÷ the scenario's full-command bound
        (:func:`pneusid.montecarlo.full_command`) instead: how far each run is
        from the least IAE any controller can have there. On the shipped twin
        the plain worst case sits at 10 kg vertical, within a few % of its
        bound for every reasonable design, so it leaves the other cases free;
        the relative one weighs every case by what is left to gain.
    disturbance_observer : bool
        Tune the offset-free PFC-O (the disturbance observer of :mod:`pneusid.law`) instead.
    disturbance_pole : float or None
        With `disturbance_observer`: hold the disturbance pole at this value
        (0 <= p < 1) instead of searching it.
    lam_bounds, observer_pole_bounds, disturbance_pole_bounds : (float, float)
        Search intervals (:data:`ROBUST_LAM_BOUNDS`, ...); the observer poles
        are :func:`robust_observer_poles` of the largest.
    n1_max : int
        n1 is searched in 1..n1_max.
    hold_band_mm, input_compensation
        The command options of every design (:func:`pneusid.gains.design_gains`;
        default off).
    hold_band_bounds : (float, float) or None
        Search the hold band (mm) in this interval, 0 <= low < high, instead
        of holding it at `hold_band_mm` (e.g. :data:`ROBUST_HOLD_BAND_BOUNDS`).
    max_ms : float or None
        Bound on the sensitivity peak Ms (default 2, the guideline of
        :data:`pneusid.robustness.MS_GUIDELINE`); None: none.
    max_u_sign_changes : int, "paper" or None
        A constraint on the command after settling: a design whose u changes
        sign more than this many times after entering the ±2 % band in any
        reachable scenario (``u_sign_changes_settled``; a run that never
        settles counts 0) scores :data:`ROBUST_REFUSED_PENALTY_MM_S`. The
        worst-case IAE alone does not see chatter: a search without the bound
        picks designs whose u changes sign a hundred times after settling.
        "paper" (default): at most as many as the paper rule's design
        (:data:`ROBUST_CHATTER_REFERENCE`: the grid rule on the same model, plain
        PFC-O with the paper's observer) has on the same scenarios -- never more
        chatter than the design the search is meant to improve on; the count and
        its source are stated in ``conditions["chatter_bound"]``. None: no constraint.
    step_mm, duration_s, options, chunk_size
        As :func:`pneusid.montecarlo.evaluate_scenarios` (chunk size None: its
        :data:`~pneusid.montecarlo.DEFAULT_CHUNK_SIZE`).
    form : str or None
        Realisation of the model (:func:`pneusid.pfc.realize`).
    popsize, maxiter, tol
        Of ``differential_evolution`` (population popsize × parameters).
    seed : int
        Seeds the optimiser, and the default scenario set of :func:`robust`.

    Raises
    ------
    ParameterError
        A bad bound, objective, count or setting (named), or options that
        contradict each other.
    ParameterTypeError
        A setting of the wrong type.

    Examples
    --------
    >>> s = RobustSettings(objective=0.9, relative=True, disturbance_observer=True)
    >>> s.objective_name, s.parameter_names
    ('quantile 0.9 relative', ('lam', 'n1', 'observer_pole', 'disturbance_pole'))
    >>> RobustSettings(disturbance_pole=0.8)
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: disturbance_pole needs disturbance_observer=True (the pole of its estimate)
    """

    objective: str | float = "worst"
    relative: bool = False
    disturbance_observer: bool = False
    disturbance_pole: float | None = None
    lam_bounds: tuple = ROBUST_LAM_BOUNDS
    n1_max: int = 30
    observer_pole_bounds: tuple = ROBUST_OBSERVER_POLE_BOUNDS
    disturbance_pole_bounds: tuple = ROBUST_DISTURBANCE_POLE_BOUNDS
    hold_band_mm: float = 0.0
    hold_band_bounds: tuple | None = None
    input_compensation: bool = False
    max_ms: float | None = 2.0
    max_u_sign_changes: int | str | None = "paper"
    step_mm: float = 100.0
    duration_s: float = 5.0
    form: str | None = "observable"
    options: MetricOptions = DEFAULT_METRIC_OPTIONS
    chunk_size: int | None = None
    popsize: int = 8
    maxiter: int = 20
    tol: float = 1e-10
    seed: int = 0

    def __post_init__(self) -> None:
        def put(name, value):
            object.__setattr__(self, name, value)

        put("disturbance_observer", v.flag(self.disturbance_observer, "disturbance_observer"))
        if isinstance(self.objective, str):
            if self.objective != "worst":
                raise ParameterError(f"objective must be 'worst' or a quantile q with 0 < q < 1; "
                                     f"got {self.objective!r}")
        else:
            put("objective", v.real(self.objective, "objective", minimum=0.0, maximum=1.0,
                                    include_minimum=False, include_maximum=False))
        put("relative", v.flag(self.relative, "relative"))
        put("seed", v.seed(self.seed))
        put("lam_bounds", _as_bounds(self.lam_bounds, "lam_bounds", 0.0, 1.0))
        put("n1_max", v.integer(self.n1_max, "n1_max", minimum=1, maximum=MAX_HORIZON))
        put("observer_pole_bounds", _as_bounds(self.observer_pole_bounds, "observer_pole_bounds", 0.0, 1.0))
        if self.disturbance_pole is not None:
            if not self.disturbance_observer:
                raise ParameterError("disturbance_pole needs disturbance_observer=True (the pole of its estimate)")
            put("disturbance_pole", v.real(self.disturbance_pole, "disturbance_pole", minimum=0.0, maximum=1.0,
                                           include_maximum=False))
        if self.disturbance_observer and self.disturbance_pole is None:
            put("disturbance_pole_bounds", _as_bounds(self.disturbance_pole_bounds, "disturbance_pole_bounds",
                                                      0.0, 1.0))
        put("hold_band_mm", v.real(self.hold_band_mm, "hold_band_mm", minimum=0.0))
        if self.hold_band_bounds is not None:
            if self.hold_band_mm:
                raise ParameterError("give hold_band_mm or hold_band_bounds, not both")
            hb = v.vector(self.hold_band_bounds, "hold_band_bounds", size=2)
            if not 0.0 <= hb[0] < hb[1]:
                raise ParameterError(f"hold_band_bounds must satisfy 0 <= low < high (mm); "
                                     f"got {tuple(hb.tolist())!r}")
            put("hold_band_bounds", (float(hb[0]), float(hb[1])))
        if self.max_u_sign_changes is not None and self.max_u_sign_changes != "paper":
            put("max_u_sign_changes", v.integer(self.max_u_sign_changes, "max_u_sign_changes", minimum=0))
        if self.max_ms is not None:
            put("max_ms", v.real(self.max_ms, "max_ms", minimum=1.0))
        put("step_mm", v.real(self.step_mm, "step_mm (mm)", minimum=0.0, maximum=STROKE_MM, include_minimum=False))
        put("duration_s", v.positive(self.duration_s, "duration_s (s)"))
        if self.form is not None:
            v.choice(self.form, "form", FORMS)
        v.instance(self.options, "options", MetricOptions)
        if self.chunk_size is not None:
            put("chunk_size", v.integer(self.chunk_size, "chunk_size", minimum=1))
        put("popsize", v.integer(self.popsize, "popsize", minimum=1))
        put("maxiter", v.integer(self.maxiter, "maxiter", minimum=1))
        put("tol", v.positive(self.tol, "tol"))
        put("input_compensation", v.flag(self.input_compensation, "input_compensation"))

    def _with_chatter_bound(self, count: int | None) -> "RobustSettings":
        """A copy with ``max_u_sign_changes="paper"`` resolved to the count :func:`robust` measured
        (or None): the other fields were checked when this one was built, and are not again."""
        resolved = copy.copy(self)
        object.__setattr__(resolved, "max_u_sign_changes", count)
        return resolved

    @property
    def quantile(self) -> float | None:
        """The quantile of the objective; None for the worst case."""
        return None if isinstance(self.objective, str) else self.objective

    @property
    def objective_name(self) -> str:
        """``"worst"``, ``"quantile 0.9"``, ``"worst relative"``, ..."""
        name = "worst" if self.quantile is None else f"quantile {self.quantile:g}"
        return name + (" relative" if self.relative else "")

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The searched parameters, in the order of the optimiser's vector."""
        names = ("lam", "n1", "observer_pole")
        if self.disturbance_observer and self.disturbance_pole is None:
            names += ("disturbance_pole",)
        return names + (("hold_band_mm",) if self.hold_band_bounds is not None else ())

    @property
    def bounds(self) -> list[tuple]:
        """The search interval of each of :attr:`parameter_names` (n1: (1, n1_max))."""
        by_name = {"lam": self.lam_bounds, "n1": (1, self.n1_max), "observer_pole": self.observer_pole_bounds,
                   "disturbance_pole": self.disturbance_pole_bounds, "hold_band_mm": self.hold_band_bounds}
        return [by_name[name] for name in self.parameter_names]

    @property
    def integrality(self) -> list[bool]:
        """Which of :attr:`parameter_names` are integers (n1)."""
        return [name == "n1" for name in self.parameter_names]


@dataclass(frozen=True)
class RobustProgress:
    """One step of :func:`robust`, as its `progress` callback receives it.

    A chunk of simulations done (:attr:`generation_done` False) or a generation
    of the search done (:attr:`best` set). ``str(event)`` is the line to show.

    Attributes
    ----------
    batch : int
        The batch of simulations: 0 the initial population, g the g-th
        generation (1..maxiter), ``maxiter + 1`` the chosen design's final run.
    maxiter : int
        Generations of the search.
    chunks_done, chunks_total : int
        Chunks of this batch done and in all (equal when a generation ends).
    seconds : float
        Since the search began.
    designs, refused, over_chatter : int
        Designs simulated, refused by the gate, over the chatter bound, so far.
    best : dict or None
        When a generation ends: the best parameters so far (``lam``, ``n1``,
        ``observer_pole``, ...); None for a chunk.
    objective : float or None
        Their objective (mm·s, or IAE ÷ bound when `relative`).
    objective_name : str
    relative : bool
    chatter_bound : bool
        Whether the search has a chatter bound (:attr:`RobustSettings.max_u_sign_changes`).
    """

    batch: int
    maxiter: int
    chunks_done: int
    chunks_total: int
    seconds: float
    designs: int
    refused: int
    over_chatter: int
    best: dict | None = None
    objective: float | None = None
    objective_name: str = "worst"
    relative: bool = False
    chatter_bound: bool = False

    @property
    def generation_done(self) -> bool:
        """True when this event ends a generation."""
        return self.best is not None

    @property
    def fraction(self) -> float:
        """The share of the search's batches done, 0..1 (for a progress bar)."""
        within = self.chunks_done / self.chunks_total if self.chunks_total else 1.0
        return min(1.0, (self.batch + within) / (self.maxiter + 2))

    def __str__(self) -> str:
        if not self.generation_done:
            what = ("initial population" if self.batch == 0 else "chosen design" if self.batch > self.maxiter
                    else f"generation {self.batch}/{self.maxiter}")
            return f"robust: {what}: chunk {self.chunks_done}/{self.chunks_total} done ({self.seconds:.1f} s)"
        text = ", ".join(f"{k} = {val:.4g}" if k != "n1" else f"n1 = {val}" for k, val in self.best.items())
        over = f", {self.over_chatter} over the chatter bound" if self.chatter_bound else ""
        return (f"robust: generation {self.batch}/{self.maxiter}: best {text}, {self.objective_name} IAE = "
                f"{self.objective:.4g}{'' if self.relative else ' mm·s'} ({self.designs} designs simulated, "
                f"{self.refused} refused by the gate{over}, {self.seconds:.1f} s)")


def _screen(model, params: dict, settings: RobustSettings, *, n_states: int, margins: bool = False):
    """The gains of one parameter vector (as ``pneusid design`` builds them), or None and why not.

    :func:`pneusid.gains.design_gains` -- the law, the observer and the design
    gate of ``pneusid design`` -- then the Ms bound, by
    :func:`pneusid.robustness.sensitivity_peak` as the margins compute it. The
    full margins (python-control's, most of a candidate's cost) only with
    `margins`, for the chosen design.
    """
    p_dist = params["p_dist"]
    try:
        with warnings.catch_warnings():
            # the offset-free loop is infinite at z = 1; the chosen design's margins are printed
            # by the caller (python-control's fallback to its grid is recorded in the margins)
            warnings.simplefilter("ignore", RuntimeWarning)
            g = design_gains(model, lam=float(params["lam"]), n1=int(params["n1"]), form=settings.form,
                             margins=margins, observer_poles=robust_observer_poles(params["p_obs"], n_states),
                             disturbance_observer=p_dist is not None, hold_band_mm=float(params["hold_band_mm"]),
                             input_compensation=settings.input_compensation,
                             **({} if p_dist is None else {"disturbance_pole": float(p_dist)}))
    except (DesignError, ParameterError) as exc:
        return None, str(exc)
    if not g.safe:
        return None, g.verdict.reasons[0]
    d, o = g.design, g.observer
    ms = float(sensitivity_peak(d.A, d.B, d.C, d.K[None, :], o.Kob, ts_s=d.ts_s, disturbance=o.disturbance)[0][0])
    if settings.max_ms is not None and not ms <= settings.max_ms:
        return None, f"sensitivity peak Ms = {ms:.3g} above max_ms = {settings.max_ms:g}"
    return g, None


class _Search:
    """One robust search: the steps of :func:`robust` (evaluate a generation, end it,
    choose, report) over the state they share -- the counts, the history, the clock."""

    def __init__(self, model, settings: RobustSettings, scenarios, bound, *, n_states, pool, chunk_size, progress,
                 setpoint_mm):
        self.model, self.settings, self.scenarios, self.bound = model, settings, scenarios, bound
        self.n_states, self.pool, self.chunk_size, self.progress = n_states, pool, chunk_size, progress
        self.setpoint_mm = setpoint_mm
        self.count = {"designs": 0, "refused": 0, "chatter": 0}
        self.history: list[dict] = []
        self.batch = 0
        self.t0 = time.perf_counter()

    def _parameters(self, cols, i) -> dict:
        """Design i's parameters: searched, held, or absent (no disturbance observer)."""
        s = self.settings
        p = {name: col[i] for name, col in zip(s.parameter_names, cols)}
        return {"lam": p["lam"], "n1": p["n1"], "p_obs": p["observer_pole"],
                "p_dist": p.get("disturbance_pole", s.disturbance_pole),
                "hold_band_mm": p.get("hold_band_mm", s.hold_band_mm)}

    def _event(self, done: int, total: int, **generation) -> RobustProgress:
        s = self.settings
        return RobustProgress(batch=self.batch, maxiter=s.maxiter, chunks_done=done, chunks_total=total,
                              seconds=time.perf_counter() - self.t0, designs=self.count["designs"],
                              refused=self.count["refused"], over_chatter=self.count["chatter"],
                              objective_name=s.objective_name, relative=s.relative,
                              chatter_bound=s.max_u_sign_changes is not None, **generation)

    def _run(self, designs):
        """Every design of a batch on every scenario, chunk by chunk."""
        s = self.settings
        on_chunk = None if self.progress is None else (
            lambda done, total, chunk, seconds: self.progress(self._event(done, total)))
        # the settings were checked once (RobustSettings), the setpoint built once (robust): not every batch
        return mc.evaluate_checked(designs, self.scenarios, self.setpoint_mm, step_mm=s.step_mm, duration_s=s.duration_s,
                                   options=s.options, chunk_size=self.chunk_size, executor=self.pool,
                                   progress=on_chunk)

    def _objective(self, iae: np.ndarray) -> np.ndarray:
        return _robust_objective(iae, self.bound, self.settings.quantile, self.settings.relative)

    def evaluate_generation(self, x) -> np.ndarray:
        """The objective of each design of a generation (``differential_evolution(vectorized=True)``):
        screened by the gate and Ms, the admitted simulated in one batch, the chatter bound applied."""
        s = self.settings
        cols = _population(x, s.bounds, s.integrality)
        m = cols[0].size
        values = np.full(m, ROBUST_REFUSED_PENALTY_MM_S)
        admitted, index = [], []
        for i in range(m):  # the gate and the margins are per design (python-control, not batched)
            g, _ = _screen(self.model, self._parameters(cols, i), s, n_states=self.n_states)
            if g is not None:
                admitted.append(g)
                index.append(i)
        self.count["designs"] += len(admitted)
        self.count["refused"] += m - len(admitted)
        if admitted:
            ev = self._run(admitted)
            values[index] = self._objective(ev.values("iae_mm_s"))
            if s.max_u_sign_changes is not None:
                over = _sign_changes(ev, self.bound.reachable) > s.max_u_sign_changes
                values[np.asarray(index)[over]] = ROBUST_REFUSED_PENALTY_MM_S
                self.count["chatter"] += int(over.sum())
        self.batch += 1
        return values

    def end_generation(self, generation: int, x, f_best: float) -> None:
        """Record a generation's best in the history and report it."""
        s = self.settings
        best = dict(zip(s.parameter_names, (float(a[0]) for a in _population(x, s.bounds, s.integrality))))
        best["n1"] = int(best["n1"])
        self.history.append({"generation": generation, **best, "objective": f_best,
                             "designs": self.count["designs"], "refused": self.count["refused"],
                             "over_chatter": self.count["chatter"], "seconds": time.perf_counter() - self.t0})
        if self.progress is not None:
            self.progress(replace(self._event(1, 1, best=best, objective=f_best), batch=generation))

    def choose(self, x):
        """The chosen design's gains (with its margins), its parameters and its runs on every scenario.

        Raises DesignError when the optimiser's best fails the gate or the chatter bound."""
        s = self.settings
        chosen = self._parameters(_population(x, s.bounds, s.integrality), 0)
        gains, why = _screen(self.model, chosen, s, n_states=self.n_states, margins=True)
        if gains is None:
            raise DesignError(f"robust tuning: no design of the search passes the design gate "
                              f"(max_ms = {s.max_ms}); the best refused: {why}")
        self.batch = s.maxiter + 1
        final = self._run([gains])
        chatter = s.max_u_sign_changes
        if chatter is not None and _sign_changes(final, self.bound.reachable)[0] > chatter:
            raise DesignError(f"robust tuning: no design of the search keeps the u sign changes after settling "
                              f"at most max_u_sign_changes = {chatter} in every scenario; the best has "
                              f"{_sign_changes(final, self.bound.reachable)[0]:.0f}")
        return gains, chosen, final

    def report(self, scipy_result, gains, chosen: dict, final, executor_name: str) -> RobustResult:
        """The result: the chosen design, its objective, the history, the per-case table, the conditions."""
        s, scenarios, ok = self.settings, self.scenarios, self.bound.reachable
        conditions = {
            "scenarios": scenarios.describe(), "n_scenarios": len(scenarios),
            "unreachable_scenarios": [scenarios.scenario(int(i)).label() for i in np.flatnonzero(~ok)],
            "disturbance_pole_held": s.disturbance_pole, "hold_band_mm": chosen["hold_band_mm"],
            "max_u_sign_changes": s.max_u_sign_changes, "over_chatter": self.count["chatter"],
            "chatter_bound": getattr(self, "chatter_bound", None),
            "objective": s.objective_name, "quantile": s.quantile, "relative": s.relative,
            "bounds": dict(zip(s.parameter_names, [tuple(map(float, b)) for b in s.bounds])),
            "max_ms": s.max_ms, "popsize": s.popsize, "maxiter": s.maxiter, "seed": s.seed, "step_mm": s.step_mm,
            "duration_s": s.duration_s, "chunk_size": self.chunk_size, "executor": executor_name,
            "seconds": time.perf_counter() - self.t0,
            "refused_penalty_mm_s": ROBUST_REFUSED_PENALTY_MM_S,
            "metric_definitions": s.options.describe(),
        }
        return RobustResult(
            gains=gains, lam=float(gains.design.lam), n1=int(gains.design.n1),
            observer_pole=float(chosen["p_obs"]),
            disturbance_pole=None if chosen["p_dist"] is None else float(chosen["p_dist"]),
            objective=float(self._objective(final.values("iae_mm_s"))[0]), objective_name=s.objective_name,
            history=pd.DataFrame(self.history), table=_robust_table(final, self.bound),
            evaluation=final, full_command=self.bound, n_evaluations=self.count["designs"],
            n_refused=self.count["refused"], conditions=conditions, scipy_result=scipy_result)


def _robust_scenarios(scenarios, load_cases, n_scenarios, rig, seed: int):
    """The scenario set of :func:`robust`: `scenarios`, or the one its other arguments describe."""
    if scenarios is None:
        return mc.ScenarioSet(rig=rig, load_cases=LOAD_CASES if load_cases is None else load_cases,
                              n_draws=v.integer(n_scenarios, "n_scenarios", minimum=1), seed=seed)
    if rig is not None or load_cases is not None:
        raise ParameterError("give scenarios= or rig= / load_cases=, not both (the scenario set holds its rig "
                             "and load cases)")
    return v.instance(scenarios, "scenarios", mc.ScenarioSet)


def robust(
    model,
    settings: RobustSettings | None = None,
    *,
    scenarios=None,
    load_cases=None,
    n_scenarios: int = 1,
    rig=None,
    executor=None,
    client=None,
    progress: Callable[[RobustProgress], None] | None = None,
) -> RobustResult:
    """Robust PFC-O tuning: the design whose worst (or quantile) IAE over loads and twin draws is least.

    The paper tunes on its no-load model and names better tuning as future
    work (section 6); its 10 kg vertical case is 3.7 times worse than no load.
    This searches λ (eq. 7), the coincidence point n1 (integer) and the
    observer poles (eq. 13) -- and the disturbance pole with the disturbance
    observer -- with scipy's differential evolution (the search of
    :func:`optimise`, seeded, a generation at a time), minimising over the
    scenarios of `scenarios` -- the paper's eight load cases (0/1/5/10 kg ×
    horizontal/vertical) × Monte Carlo draws of the twin's parameters
    (:class:`pneusid.montecarlo.ScenarioSet`, its stated distributions
    :data:`~pneusid.montecarlo.DEFAULT_SPREADS`) -- the worst IAE (or its
    quantile, :class:`RobustSettings`) of a 100 mm step over 5 s on the twin.

    Constraints: a design must pass the design gate of ``pneusid design``
    (:func:`pneusid.gains.gains_verdict`: both loops stable, dominant pole
    within 0.05 of λ, no ringing, delay margin ≥ 0.5 sample, model not
    rejected) and have a sensitivity peak Ms ≤ ``settings.max_ms``; a refused design is
    not simulated and scores :data:`ROBUST_REFUSED_PENALTY_MM_S`. Scenarios in
    which the rod cannot reach the setpoint's band even at full command
    (:func:`pneusid.montecarlo.full_command`: a draw with too little supply
    pressure to lift 10 kg) are left out of the objective and counted in
    ``table`` and ``conditions``.

    Every generation's designs run on every scenario through
    :func:`pneusid.montecarlo.evaluate_scenarios`, cut into chunks of ``settings.chunk_size``
    (design, scenario) pairs on one executor for the whole search; every
    result depends on its design and scenario alone, so the search, and its
    result, are the same on any executor.

    Parameters
    ----------
    model : ModelFile, PolynomialModel, control.TransferFunction or StateSpace
        The identified model the law is designed on (:func:`pneusid.pfc.design_pfc`).
    settings : RobustSettings or None
        What is searched and how; None: ``RobustSettings()``.
    scenarios : pneusid.montecarlo.ScenarioSet, optional, keyword-only
        Default ``ScenarioSet(rig=rig, load_cases=load_cases, n_draws=n_scenarios,
        seed=settings.seed)``: the load cases × `n_scenarios` parameter draws (draw 0
        the nominal twin).
    load_cases : sequence of LoadCase or (load_kg, orientation), optional, keyword-only
        The load cases of the default set; default the paper's eight
        (:data:`pneusid.loadcases.LOAD_CASES`).
    n_scenarios : int, keyword-only
        Parameter draws of the default set.
    rig : RigParameters, optional, keyword-only
        The nominal twin of the default set (default the shipped calibrated
        twin, :func:`pneusid.rig.paper_twin`).
    executor, client : keyword-only
        As :func:`pneusid.montecarlo.evaluate_scenarios`; the default executor is one
        local process pool over the cores, opened once for the whole search.
    progress : callable or None, keyword-only
        Called with a :class:`RobustProgress` after each chunk of simulations
        and after each generation (``str(event)`` is a line to show; the
        caller prints it -- ``pneusid tune --robust`` draws a progress bar).

    Returns
    -------
    RobustResult

    Raises
    ------
    ParameterError
        Every scenario unreachable; both `executor` and `client`; both
        `scenarios` and `rig` / `load_cases`.
    ParameterTypeError
        `settings` not a :class:`RobustSettings`, `progress` not callable.
    DesignError
        No design of the search passes the gate.

    Examples
    --------
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> from pneusid.montecarlo import ScenarioSet
    >>> s = ScenarioSet(load_cases=[(0.0, "horizontal"), (10.0, "vertical")])
    >>> res = robust(PAPER_EQ1, RobustSettings(popsize=2, maxiter=1, duration_s=3.0), scenarios=s)
    >>> res.verdict.status, len(res.history), list(res.table["orientation"])
    ('safe', 1, ['horizontal', 'vertical'])
    """
    settings = RobustSettings() if settings is None else v.instance(settings, "settings", RobustSettings)
    scenarios = _robust_scenarios(scenarios, load_cases, n_scenarios, rig, settings.seed)
    if progress is not None and not callable(progress):
        raise ParameterTypeError(f"progress must be None or a callable; got {v.describe(progress)}")
    n_states = realize(model, form=settings.form).A.shape[0]
    # screen the scenarios: those full command cannot settle in are left out of the objective
    bound = mc.full_command(scenarios, step_mm=settings.step_mm, duration_s=settings.duration_s,
                            options=settings.options)
    if not bound.reachable.any():
        o = settings.options
        raise ParameterError(f"no scenario of the set is reachable: the rod never enters the "
                             f"{100 * o.settling_threshold:g} % band of the {settings.step_mm:g} mm step within "
                             f"{settings.duration_s:g} s even at full command "
                             f"({scenarios.describe().splitlines()[0]})")
    size = mc.DEFAULT_CHUNK_SIZE if settings.chunk_size is None else settings.chunk_size
    n_chunks = -(-settings.popsize * len(settings.bounds) * len(scenarios) // size)
    pool, where, owned = mc.executor_for(executor, client, n_chunks)
    setpoint = single_step(settings.step_mm, duration_s=settings.duration_s, ts_s=scenarios.rig.ts_s)
    try:
        settings, chatter_bound = _chatter_bound(model, settings, scenarios, bound, pool, size, setpoint)
        search = _Search(model, settings, scenarios, bound, n_states=n_states, pool=pool, chunk_size=size,
                         progress=progress, setpoint_mm=setpoint)
        search.chatter_bound = chatter_bound
        res = _differential_evolution(search.evaluate_generation, settings.bounds, settings.integrality,
                                      seed=settings.seed, maxiter=settings.maxiter, popsize=settings.popsize,
                                      tol=settings.tol, on_generation=search.end_generation)
        gains, chosen, final = search.choose(res.x)
    finally:
        if owned is not None:
            (owned.shutdown if isinstance(owned, cf.Executor) else owned.close)()
    return search.report(res, gains, chosen, final, where)


#: The reference of the default chatter bound (``max_u_sign_changes="paper"``): the
#: grid rule of ``pneusid tune`` on the same model -- λ = 0.95, the n1 whose dominant
#: pole is nearest (section 4.1), the paper's observer poles -- plain PFC-O.
ROBUST_CHATTER_REFERENCE = {"rule": "paper", "chosen_lam": 0.95}


def _chatter_bound(model, settings: RobustSettings, scenarios, bound, pool, chunk_size, setpoint_mm):
    """`settings` with ``max_u_sign_changes="paper"`` resolved to the paper rule's count on
    these scenarios, and the sentence that states the bound (for the study's conditions)."""
    if settings.max_u_sign_changes is None:
        return settings, "none: max_u_sign_changes=None (u may chatter after settling)"
    if settings.max_u_sign_changes != "paper":
        return settings, f"at most {settings.max_u_sign_changes} u sign changes after settling in any reachable " \
                         "scenario (given)"
    n_states = realize(model, form=settings.form).A.shape[0]
    poles = PAPER_OBSERVER_POLES if n_states == len(PAPER_OBSERVER_POLES) else \
        robust_observer_poles(max(PAPER_OBSERVER_POLES), n_states)
    grid = tune_grid(model, n1_max=settings.n1_max, chosen_lam=ROBUST_CHATTER_REFERENCE["chosen_lam"],
                     observer_poles=poles, step_mm=settings.step_mm, duration_s=settings.duration_s,
                     form=settings.form or "observable", options=settings.options)
    try:
        row = select(grid, ROBUST_CHATTER_REFERENCE["rule"])
    except DesignError as exc:
        return settings._with_chatter_bound(None), (
            f"none: the paper rule, its reference, admits no design on this model ({exc})")
    paper = design_gains(model, lam=float(row["lam"]), n1=int(row["n1"]), observer_poles=poles,
                         form=settings.form or "observable", margins=False)
    ev = mc.evaluate_checked([paper], scenarios, setpoint_mm, step_mm=settings.step_mm,
                             duration_s=settings.duration_s, options=settings.options, chunk_size=chunk_size,
                             executor=pool)
    count = int(_sign_changes(ev, bound.reachable)[0])
    return settings._with_chatter_bound(count), (
        f"at most {count} u sign changes after settling in any reachable scenario: the count of the paper rule's "
        f"design (lambda = {float(row['lam']):g}, n1 = {int(row['n1'])}, observer poles "
        f"{', '.join(f'{p:g}' for p in poles)}) on the same scenarios")


def _sign_changes(ev, ok: np.ndarray) -> np.ndarray:
    """The most u sign changes after settling of each design over the reachable scenarios (never settled: 0)."""
    n = ev.values("u_sign_changes_settled")[:, ok]
    return np.where(np.isnan(n), 0.0, n).max(axis=1)


def _robust_table(ev, bound) -> pd.DataFrame:
    """Per load case of one design's Evaluation: worst and median IAE over the reachable draws, nominal metrics."""
    s = ev.scenarios
    ok = bound.reachable
    iae = ev.values("iae_mm_s")[0]
    rows = []
    for c, case in enumerate(s.load_cases):
        idx = np.arange(c, len(s), s.n_cases)
        good = idx[ok[idx]]
        row = {"load_kg": case.load_kg, "orientation": case.orientation, "draws": int(idx.size),
               "unreachable_draws": int(idx.size - good.size),
               "iae_worst_mm_s": float(iae[good].max()) if good.size else np.nan,
               "iae_median_mm_s": float(np.median(iae[good])) if good.size else np.nan,
               "iae_bound_worst_mm_s": float(bound.iae_lower_bound_mm_s[good].max()) if good.size else np.nan}
        for name in ("iae_mm_s", "steady_state_error_percent", "overshoot_percent", "u_sign_changes_settled",
                     "u_rms_settled_pwm"):
            row[name] = float(ev.values(name)[0, c]) if s.nominal else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- the robust targets
#: The robust design's targets against today's, on the load cases (a design tuned at no load
#: is 3.7-fold worse at 10 kg vertical in the paper):
#: (name, what, bound) -- the worst case over the cases at least 15 % lower, no case more than 5 % worse.
ROBUST_TARGETS = (
    ("worst-case IAE over the load cases", "times the baseline's at most", 0.85),
    ("no case's IAE worse than today's by more than 5 %", "times the baseline's at most", 1.05),
)


def robust_targets(table: pd.DataFrame, *, baseline: str, candidate: str) -> pd.DataFrame:
    """The robust design's targets, computed from a :func:`pneusid.loadcases.compare_designs` table.

    The sibling of :func:`pneusid.loadcases.offset_free_targets` (same
    columns): the candidate's worst IAE over the cases of `table` at most
    0.85 × the baseline's worst (at least 15 % below), and in every case its
    IAE at most 1.05 × the baseline's there (shown for the case where the
    ratio is largest). A table with a ``reachable`` column (:func:`pneusid.
    loadcases.compare_designs`) is judged on its reachable cases only, as
    :func:`robust` leaves out the scenarios full command cannot settle (their
    IAE is the same for every design).

    Returns
    -------
    pandas.DataFrame
        One row per :data:`ROBUST_TARGETS` entry: ``target, case, metric,
        baseline, candidate, required, met``.

    Raises
    ------
    ParameterError
        A design missing from `table`, or the two designs not on the same cases.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"design": ["a", "a", "b", "b"], "load_kg": [0.0, 10.0] * 2,
    ...                   "orientation": ["horizontal", "vertical"] * 2,
    ...                   "iae_mm_s": [50.0, 160.0, 51.0, 130.0]})
    >>> robust_targets(t, baseline="a", candidate="b")[["case", "candidate", "met"]].to_numpy().tolist()
    [['10 kg vertical', 130.0, True], ['0 kg horizontal', 51.0, True]]
    """
    if "reachable" in table.columns:
        table = table[table["reachable"].astype(bool)]
    iae = {}
    for design in (baseline, candidate):
        got = table[table["design"] == design].set_index(["load_kg", "orientation"])["iae_mm_s"]
        if got.empty:
            raise ParameterError(f"table must hold design {design!r}; its designs are "
                                 f"{list(dict.fromkeys(table['design']))}")
        iae[design] = got
    b, c = iae[baseline], iae[candidate]
    if set(b.index) != set(c.index):
        raise ParameterError(f"designs {baseline!r} and {candidate!r} must be on the same load cases")
    c = c.reindex(b.index)
    (name_w, _, bound_w), (name_c, _, bound_c) = ROBUST_TARGETS
    worst_b, worst_c = b.idxmax(), c.idxmax()
    ratio = (c / b).astype(float)
    case = ratio.idxmax()
    rows = [{"target": name_w, "case": LoadCase(*worst_c).label(), "metric": "iae_mm_s",
             "baseline": float(b.max()), "candidate": float(c.max()),
             "required": f"<= {bound_w:g} x {float(b.max()):.4g} (today's worst, {LoadCase(*worst_b).label()})",
             "met": bool(c.max() <= bound_w * b.max())},
            {"target": name_c, "case": LoadCase(*case).label(), "metric": "iae_mm_s",
             "baseline": float(b[case]), "candidate": float(c[case]),
             "required": f"<= {bound_c:g} x {float(b[case]):.4g} (today's)", "met": bool(ratio.max() <= bound_c)}]
    return pd.DataFrame(rows)
