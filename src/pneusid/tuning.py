"""Tuning PFC-O: the paper's λ/n1 grid, selection rules, and a global optimiser.

Section 4.1 of Osman et al. (2015): choose λ; for n1 = 1, 2, ... find the law;
keep the n1 whose closed-loop dynamics are closest to the chosen λ; simulate;
otherwise re-choose λ, searched in 0.05 increments (the paper's alternative to
a PSO global search).

Every design of the grid is evaluated by simulating the *saturated* closed
loop -- PFC-O with its observer, the command clipped to ±u_limit and the
clipped value fed to the observer -- on the linear model, all designs in one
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

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd
import scipy.optimize

from pneusid import _validate as v
from pneusid.constants import PWM_LIMIT
from pneusid.errors import DesignError, ParameterError
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, MetricOptions, StepMetrics, batch_step_metrics
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import (DEFAULT_LAM_TOLERANCE, DEFAULT_MAX_RINGING_MODULUS, DEFAULT_MIN_DELAY_MARGIN_SAMPLES,
                         MAX_HORIZON, check_horizon, check_lam, closed_loop_poles, pfc_gains, realize, ringing)
from pneusid.robustness import delay_margin, sensitivity_peak
from pneusid.simulate import pfco_batch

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
    g = pfc_gains(s.A, s.B, s.C, lam, n1)  # the one PFC law (eq. 12), as design_pfc
    authority = g.authority
    n = s.A.shape[0]
    m = g.lam.size
    poles = np.full((m, n), np.nan + 0j)  # no law, no poles
    if authority.any():
        poles[authority] = closed_loop_poles(s.A, s.B, g.K[authority])
    dominant = poles[:, 0]
    r = np.full(s.n_samples, float(step_mm))
    metrics = {f: np.full(m, np.nan) for f in StepMetrics.__dataclass_fields__}
    if authority.any():
        run = pfco_batch(s.A, s.B, s.C, g.K[authority], g.beta[authority], s.Kob, r,
                         ts_s=s.ts_s, u_limit=u_limit)
        res = batch_step_metrics(run.time_s, run.position_mm, r_final=float(step_mm),
                                 u=run.u_pwm, options=options)
        for f, val in res.as_dict().items():
            metrics[f][authority] = val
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
    # the design gate of pneusid.pfc.check_design, row by row (the observer poles
    # are inside the unit circle and below the ringing limit by construction of
    # the grid's one observer, checked in _setup)
    ringing_rows = ringing(poles, DEFAULT_MAX_RINGING_MODULUS).any(axis=1)
    cols["ringing"] = ringing_rows
    ms, dm = np.full(m, np.nan), np.full(m, np.nan)
    if stable.any():  # Ms and the delay margin of the PFC-O loop at the plant input (pneusid.robustness)
        ms[stable] = sensitivity_peak(s.A, s.B, s.C, g.K[stable], s.Kob, ts_s=s.ts_s)[0]
        dm[stable] = delay_margin(s.A, s.B, s.C, g.K[stable], s.Kob, ts_s=s.ts_s)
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
        ``ringing`` (a pole :func:`pneusid.pfc.ringing` flags), ``gate_pass``
        (stable, not ringing, dominant pole within
        :data:`pneusid.pfc.DEFAULT_LAM_TOLERANCE` of λ, delay margin at least
        :data:`pneusid.pfc.DEFAULT_MIN_DELAY_MARGIN_SAMPLES`: the design gate),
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
    return evaluate(model, L.ravel(), N1.ravel(), chosen_lam=chosen_lam,
                    observer_poles=observer_poles, step_mm=step_mm, duration_s=duration_s,
                    u_limit=u_limit, form=form, options=options)


def _ringing(df: pd.DataFrame, max_modulus: float) -> np.ndarray:
    poles = df[[c for c in df.columns if c.startswith("pole_")]].to_numpy(complex)
    return ringing(poles, max_modulus).any(axis=1)  # the one definition (pneusid.pfc)


def _gate(cand: pd.DataFrame, rule: str, lam_tolerance, max_ringing_modulus, max_ms,
          min_delay_margin=DEFAULT_MIN_DELAY_MARGIN_SAMPLES) -> pd.DataFrame:
    """Leave out the designs the design gate (pneusid.pfc.check_design) refuses, and
    those above the Ms bound; the message says which limit left nothing."""
    for name, limit, keep in (
        ("max_ringing_modulus", max_ringing_modulus,
         lambda c, x: ~_ringing(c, float(x))),
        ("lam_tolerance", lam_tolerance,
         lambda c, x: (c["dist_to_lam"] <= float(x)).to_numpy()),
        ("min_delay_margin_samples", min_delay_margin,
         lambda c, x: (c["delay_margin_samples"] >= float(x)).to_numpy()),
        ("max_ms", max_ms,
         lambda c, x: (c["ms"] <= float(x)).to_numpy()),
    ):
        if limit is None:
            continue
        kept = cand[keep(cand, limit)]
        if kept.empty:
            what = {"max_ringing_modulus": "has a closed-loop pole of negative real part (or complex) with "
                                           f"modulus > max_ringing_modulus = {limit}",
                    "lam_tolerance": f"has its dominant pole more than lam_tolerance = {limit} from its lambda",
                    "min_delay_margin_samples": f"has a delay margin below min_delay_margin_samples = {limit}",
                    "max_ms": f"has a sensitivity peak Ms above max_ms = {limit}"}[name]
            raise DesignError(f"rule {rule!r}: every stable candidate design {what}")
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
    :func:`pneusid.pfc.check_design` (stable, no ringing, dominant pole within
    `lam_tolerance` of λ, delay margin at least
    :data:`pneusid.pfc.DEFAULT_MIN_DELAY_MARGIN_SAMPLES`), so what they pick can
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
        modulus above this are left out (:func:`pneusid.pfc.ringing`). Such a
        pole makes the command alternate sign from sample to sample
        ("ringing"); with n1 = 1 the PFC law places poles exactly on the
        model's zeros (a cancellation), which for eq. (1) puts one at -0.73,
        so its dominant pole equals λ exactly and the bare rule would always
        pick it (Åström & Wittenmark, *Computer-Controlled Systems*, on
        cancelling zeros near -1). None keeps every design.
    lam_tolerance : float or None, keyword-only
        Designs whose dominant pole lies further than this from their λ are
        left out (:data:`pneusid.pfc.DEFAULT_LAM_TOLERANCE`); None keeps them.
    max_ms : float or None, keyword-only
        Bound on the sensitivity peak Ms of the PFC-O loop (column ``ms``,
        :func:`pneusid.robustness.sensitivity_peak`), e.g. 2
        (:data:`pneusid.robustness.MS_GUIDELINE`); None: no bound.
    min_delay_margin_samples : float or None, keyword-only
        Designs whose PFC-O loop has a smaller delay margin (column
        ``delay_margin_samples``) are left out (the gate's
        :data:`pneusid.pfc.DEFAULT_MIN_DELAY_MARGIN_SAMPLES`); None keeps them.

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
        objective)``; ``True`` prints one line per generation.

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
        x = np.atleast_2d(np.asarray(x, dtype=float).T).T  # (2, S)
        lam = np.clip(x[0], lo, hi)
        n1 = np.clip(np.round(x[1]), 1, n1_max).astype(int)
        df = _evaluate(s, lam, n1, chosen_lam=float(lam[0]), step_mm=step_mm, u_limit=ul,
                       options=options)
        count[0] += lam.size
        return objective_values(df, objective)

    generation = [0]

    def callback(intermediate_result):
        generation[0] += 1
        lam_b, n1_b = intermediate_result.x
        f_b = float(intermediate_result.fun)
        if progress is True:
            print(f"generation {generation[0]}: lam={lam_b:.4f} n1={int(round(n1_b))} objective={f_b:.4f}",
                  flush=True)
        elif callable(progress):
            progress(generation[0], float(lam_b), int(round(n1_b)), f_b)

    res = scipy.optimize.differential_evolution(
        evaluate_population, bounds=[(lo, hi), (1, n1_max)], integrality=[False, True],
        vectorized=True, updating="deferred", polish=False, maxiter=maxiter,
        popsize=popsize, tol=tol, rng=np.random.default_rng(seed),
        callback=callback if progress else None,
    )
    lam_best, n1_best = float(res.x[0]), int(round(res.x[1]))
    row = _evaluate(s, np.array([lam_best]), np.array([n1_best]), chosen_lam=lam_best,
                    step_mm=step_mm, u_limit=ul, options=options).iloc[0]
    return OptimiseResult(lam=lam_best, n1=n1_best, objective=float(res.fun), row=row,
                          n_evaluations=count[0], scipy_result=res)
