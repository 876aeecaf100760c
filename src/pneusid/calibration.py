"""Grey-box calibration of the twin: make :class:`~pneusid.rig.Rig` *your* rig.

Two modes, both ``scipy.optimize.least_squares`` (trust-region reflective, with
bounds, from a few starts) over named :class:`~pneusid.rig.RigParameters` fields:

:func:`calibrate` -- **from logs** (what a user with a real rig needs)
    Each log's recorded valve duties are replayed through the twin in its
    averaged valve mode (:meth:`pneusid.rig.Rig.replay`: the physics of
    ``Rig.step`` without the sensor models), from the log's first reading,
    and the residuals are the position and chamber-1 pressure errors of every
    sample, weighted (default 1 per mm and 100 per MPa, i.e. 1 mm weighs like
    10 kPa). Open-loop and closed-loop logs alike: a closed-loop log is
    replayed with the command its controller recorded. This is the
    simulation-error (output-error) criterion of grey-box identification
    (Ljung, *System Identification*, 2nd ed., sec. 4.5 and 7.3).
:func:`calibrate_to_indices` -- **to reported step indices**
    When only a paper's tables exist: the residuals are the relative errors
    of chosen step indices (IAE and rise time by default) of closed-loop
    100 mm steps per load case against the reported ones. The shipped twin
    :data:`pneusid.rig.PAPER_TWIN_FILE` was calibrated this way to Tables 2–4
    of Osman et al. (2015) with the paper's own controller (eq. (1), λ = 0.95,
    n1 = 2, observer poles 0.05, 0.04, 0.001), not to any log.

Both return a :class:`CalibrationResult`: the estimates with standard deviations
from the Jacobian at the solution and their correlation, the fit (per log and
signal, or per case and index), the cost history, one row per start, and the
calibrated ``RigParameters`` (``write_rig`` stores all of it in ``rig.json``).

Replay. A log is replayed from its first reading, and -- by default -- again
from the measured state wherever the rod has rested with both valves shut
(:data:`REST_SAMPLES`) before a valve opens: at rest at the read position, p1
the mean reading at rest (multiple shooting). An integrating plant replayed
open loop for 70 s drifts by more than any parameter explains, which buries
the parameters under the drift and leaves the least-squares problem with
false minima; restarting at rest points keeps each manoeuvre's error its own.

Uncertainty. With the Jacobian J of the weighted residuals r at the solution:

* **cluster-robust** (logs with restarts, at least 20 segments and 5 per
  parameter): ``cov = (JᵀJ)⁻¹ (Σ_c J_cᵀ r_c r_cᵀ J_c) (JᵀJ)⁻¹ · C/(C−1)`` over
  the C replay segments (the sandwich of Liang & Zeger 1986). The residuals
  of one segment share the error of its measured initial state and are not
  white; the segments are independent, so this estimate stays honest.
* **per-group variance** otherwise: ``cov = (Σ_g J_gᵀ J_g / s_g²)⁻¹`` over
  groups g of residuals with one noise level each (one log's position, one
  log's pressure; the step indices are one group), ``s_g²`` the group's
  residual variance with the degrees of freedom shared out (the classical
  nonlinear-regression estimate, Bates & Watts 1988, sec. 2.3, per group).
  It assumes white residuals; coloured ones make it too small.

Either way a twin that cannot follow a real rig leaves systematic residuals:
read the standard deviations with the fit beside them. An estimate on a bound
has no standard deviation (NaN, ``at_bound``).

Finite differences. The twin is deterministic, but stick-slip and the end
stops make its output depend on the parameters in small steps, so the
Jacobian is taken by forward differences of ``diff_step`` (relative, on
parameters scaled to about 1): 1e-3 for logs, and 2e-2 for step indices,
which are read at the samples (0.01 s) and move only when a parameter moves
them by a sample.

Calibration is a study on the twin, not part of it: calibrating to step indices
runs the load cases (:mod:`pneusid.loadcases`) with the paper's controller, so this
module sits above both the simulator (:mod:`pneusid.rig`) and the load cases.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy.optimize import least_squares
from scipy.stats import qmc

from pneusid import _validate as v
from pneusid._files import sha256_of
from pneusid.constants import ORIENTATIONS
from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.gains import design_gains, read_gains, write_gains
from pneusid.ident import fit_percent
from pneusid.ident.verdict import FIT_ACCEPT_PERCENT, FIT_REJECT_PERCENT, RELATIVE_STD_LIMIT, Check, Verdict
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.loadcases import LOAD_CASES, METRIC_OPTIONS, paper_indices, run_load_cases
from pneusid.logs import RunLog, read_log
from pneusid.observer import PAPER_OBSERVER_POLES
from pneusid.rig.parameters import RigParameters
from pneusid.rig.rigfile import read_rig
from pneusid.rig.simulator import VALVE_MODES, Rig, Trajectory

__all__ = [
    "CALIBRATABLE",
    "DEFAULT_LOG_WEIGHTS",
    "PAPER_TARGET_INDICES",
    "CalibrationResult",
    "TargetCheck",
    "calibrate",
    "check_paper_targets",
    "calibrate_to_indices",
    "judge_calibration",
    "paper_gains",
    "paper_targets",
    "parse_bounds",
    "replay_log",
]

#: Fields that can be calibrated: (unit, default lower bound, default upper bound).
#: Geometry, the sample time and the sensor models are facts of the rig, not
#: estimates, and are left out.
CALIBRATABLE: dict[str, tuple[str, float, float]] = {
    "coulomb_friction_n": ("N", 0.0, 100.0),
    "static_friction_n": ("N", 0.0, 150.0),
    "stribeck_velocity_mm_s": ("mm/s", 0.1, 100.0),
    "viscous_friction_n_s_m": ("N·s/m", 0.0, 2000.0),
    "payload_friction_n_per_n": ("N/N", 0.0, 1.0),
    "inlet_conductance_dm3_s_bar": ("dm³/(s·bar)", 0.01, 2.0),
    "outlet_conductance_dm3_s_bar": ("dm³/(s·bar)", 0.01, 2.0),
    "inlet_critical_ratio": ("-", 0.0, 0.9),
    "outlet_critical_ratio": ("-", 0.0, 0.9),
    "dead_volume_cm3": ("cm³", 0.5, 200.0),
    "valve_open_time_constant_ms": ("ms", 0.1, 50.0),
    "valve_close_time_constant_ms": ("ms", 0.1, 50.0),
    "piston_mass_kg": ("kg", 0.05, 10.0),
    "leakage_kg_s_mpa": ("kg/(s·MPa)", 0.0, 1e-4),
    "supply_pressure_mpa": ("MPa", 0.1, 1.0),
    "chamber2_pressure_mpa": ("MPa", 0.1, 1.0),
    "polytropic_inflow": ("-", 1.0, 1.4),
    "polytropic_outflow": ("-", 1.0, 1.4),
    "polytropic_volume": ("-", 1.0, 1.4),
}

#: Residual weights of :func:`calibrate`, per signal: 1 per mm, 100 per MPa.
DEFAULT_LOG_WEIGHTS = {"position_mm": 1.0, "p1_mpa": 100.0}
_SIGNALS = tuple(DEFAULT_LOG_WEIGHTS)
_SIGNAL_UNITS = {"position_mm": "mm", "p1_mpa": "MPa"}

#: The step indices :func:`calibrate_to_indices` fits by default.
PAPER_TARGET_INDICES = ("iae_mm_s", "rise_time_s")
_INDEX_NAMES = ("settling_time_s", "rise_time_s", "steady_state_error_percent", "iae_mm_s",
                "overshoot_percent")

_LOG_DIFF_STEP = 1e-3
_INDEX_DIFF_STEP = 2e-2


# --------------------------------------------------------------------------- result
@dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` / :func:`calibrate_to_indices` found.

    Attributes
    ----------
    mode : {"logs", "step-indices"}
    parameters : RigParameters
        The start with the estimates put in: the calibrated twin.
    start : RigParameters
        The parameter set the first start began from (the uncalibrated fields
        keep its values).
    names : tuple of str
        The calibrated fields, in order.
    initial, estimates, standard_deviations, lower, upper : numpy.ndarray, shape (n,)
        Read-only, in each field's own unit. A standard deviation is NaN
        where it is undefined (estimate on a bound, or not identifiable).
    correlation : numpy.ndarray, shape (n, n)
        Correlation of the estimates (read-only).
    fit : pandas.DataFrame
        Logs: one row per log and signal -- ``run_id, file, signal, unit,
        n_samples, fit_percent`` (MATLAB ``compare`` NRMSE fit of the replayed
        twin), ``rmse`` (signal unit), ``initial_fit_percent``. Step indices:
        one row per case and index -- ``load_kg, orientation, index, target,
        initial, calibrated, error_percent``.
    cost : float
        ``½ Σ r²`` at the solution (weighted residuals).
    cost_history : numpy.ndarray
        Cost after each iteration of the best start, the start's own cost first.
    starts : pandas.DataFrame
        One row per start: ``start, initial_cost, cost, iterations,
        evaluations, seconds, status`` and the start's values.
    n_residuals : int
    iterations : int
        Iterations of the best start.
    seconds : float
        Wall time of the whole calibration.
    data : tuple of dict
        What was fitted (logs: file, SHA-256, run id, load, mounting; step
        indices: the targets' source per case).
    conditions : dict
        Valve mode, weights, finite-difference step, tolerances, controller.
    message : str
        The optimiser's termination message (best start).
    """

    mode: str
    parameters: RigParameters
    start: RigParameters
    names: tuple[str, ...]
    initial: np.ndarray
    estimates: np.ndarray
    standard_deviations: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    correlation: np.ndarray
    fit: pd.DataFrame
    cost: float
    cost_history: np.ndarray
    starts: pd.DataFrame
    n_residuals: int
    iterations: int
    seconds: float
    data: tuple
    conditions: dict
    message: str

    @property
    def at_bound(self) -> np.ndarray:
        """True where an estimate sits on (within 1e-6 of the range of) a bound."""
        span = self.upper - self.lower
        return (self.estimates - self.lower <= 1e-6 * span) | (self.upper - self.estimates <= 1e-6 * span)

    @property
    def verdict(self) -> Verdict:
        """Accept, caution or reject, with the reasons: :func:`judge_calibration` at its defaults."""
        return judge_calibration(self)

    def table(self) -> pd.DataFrame:
        """The estimates as a table: name, unit, initial, estimate, standard
        deviation (absolute and in % of the estimate), bounds, at_bound."""
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = 100.0 * self.standard_deviations / np.abs(self.estimates)
        return pd.DataFrame({
            "name": self.names,
            "unit": [CALIBRATABLE[n][0] for n in self.names],
            "initial": self.initial,
            "estimate": self.estimates,
            "standard_deviation": self.standard_deviations,
            "relative_sd_percent": rel,
            "lower": self.lower,
            "upper": self.upper,
            "at_bound": self.at_bound,
        })

    def calibration_record(self) -> dict:
        """The ``calibration`` section of a rig file (see ``schemas/rig.schema.json``)."""
        description = (
            "fitted to logs: each log's recorded valve duties replayed through the twin "
            f"({self.conditions.get('valve_mode')} valves); position and p1 errors"
            if self.mode == "logs" else
            "fitted to reported step indices (not to logs): relative errors of "
            f"{', '.join(self.conditions.get('indices', ()))} of closed-loop "
            f"{self.conditions.get('step_mm', 100.0):g} mm steps per load case, controller: "
            f"{self.conditions.get('controller')}"
        )
        return {
            "mode": self.mode,
            "description": description,
            "estimates": [
                {"name": n, "initial": float(i), "estimate": float(e),
                 "standard_deviation": float(s), "lower": float(lo), "upper": float(hi)}
                for n, i, e, s, lo, hi in zip(self.names, self.initial, self.estimates,
                                              self.standard_deviations, self.lower, self.upper)
            ],
            "correlation": self.correlation.tolist(),
            "cost": float(self.cost),
            "n_residuals": int(self.n_residuals),
            "iterations": int(self.iterations),
            "seconds": float(self.seconds),
            "starts": self.starts.to_dict(orient="records"),
            "fit": self.fit.to_dict(orient="records"),
            "data": [dict(d) for d in self.data],
            "conditions": dict(self.conditions),
            "verdict": self.verdict.to_dict(),
        }


# --------------------------------------------------------------------------- verdict
def judge_calibration(result: CalibrationResult, *, fit_accept_percent: float = FIT_ACCEPT_PERCENT,
                      fit_reject_percent: float = FIT_REJECT_PERCENT) -> Verdict:
    """Can the calibrated twin be trusted? Accept, caution or reject, as an identified model is judged.

    The checks (:class:`pneusid.ident.verdict.Check`, with the thresholds of
    :func:`pneusid.ident.verdict.judge`):

    ``fit`` (reject below `fit_reject_percent`, caution below `fit_accept_percent`)
        The worst fit (NRMSE, %) of any log's weighted signal replayed as
        calibrated (restarted at the rest points when the calibration was).
    ``free_run`` (reject when negative)
        The worst fit of a replay from the first reading only: a negative fit
        means the twin run open loop over the log strays further from it than
        the log's own mean does -- it does not describe the rig between restarts.
    ``bounds`` (caution)
        No estimate on a bound of its range: the optimum lies outside it, so
        the estimate is the bound, not the rig's value.
    ``conditioning`` (caution)
        No standard deviation above :data:`pneusid.ident.verdict.RELATIVE_STD_LIMIT`
        times its estimate, and none undetermined (NaN off a bound): the data do
        not determine that parameter.

    A calibration to step indices has no replay: ``fit`` and ``free_run`` do not
    apply (their errors per index are in ``result.fit``).

    Parameters
    ----------
    result : CalibrationResult
    fit_accept_percent, fit_reject_percent : float, keyword-only

    Returns
    -------
    pneusid.ident.verdict.Verdict

    Raises
    ------
    ParameterError
        A threshold outside 0..100 %, or the reject threshold above the accept one.
    """
    if not isinstance(result, CalibrationResult):
        raise ParameterTypeError(f"result must be a CalibrationResult; got {type(result).__name__}")
    accept = v.real(fit_accept_percent, "fit_accept_percent", maximum=100.0)
    reject = v.real(fit_reject_percent, "fit_reject_percent", maximum=accept)
    checks = [*_fit_checks(result, accept, reject), _bounds_check(result), _sd_check(result)]
    failed = [c for c in checks if c.passed is False]
    status = ("reject" if any(c.severity == "reject" for c in failed) else "caution" if failed else "accept")
    failed.sort(key=lambda c: ("reject", "caution").index(c.severity))
    reasons = [c.message for c in failed]
    if status == "accept":
        reasons.append("every check passes: " + "; ".join(c.message for c in checks if c.passed))
    reasons += [c.message for c in checks if c.passed is None]
    return Verdict(status=status, reasons=tuple(reasons), checks={c.name: c for c in checks})


def _fit_checks(result: CalibrationResult, accept: float, reject: float) -> list[Check]:
    if result.mode != "logs":
        why = "fitted to step indices, not replayed on logs: the index errors are in the fit table"
        return [Check("fit", None, None, None, "reject", f"fit does not apply: {why}"),
                Check("free_run", None, None, None, "reject", f"free-run fit does not apply: {why}")]
    fit = result.fit[result.fit["weight"] > 0]  # a signal given no weight was not fitted
    out = []
    for name, column, low, what in (("fit", "fit_percent", reject, "replayed as calibrated"),
                                    ("free_run", "free_run_fit_percent", 0.0, "replayed from the first reading only")):
        worst = fit.loc[fit[column].idxmin()]
        value = float(worst[column])
        where = f"{worst['run_id']} {worst['signal']}"
        if name == "fit":
            passed = value >= accept
            severity = "reject" if value < reject else "caution"
            limit = f"reject below {reject:g} %, accepted from {accept:g} %"
            threshold = reject if value < reject else accept
        else:
            passed, severity, threshold = value >= 0.0, "reject", 0.0
            limit = "reject below 0 %: worse than the log's mean"
        out.append(Check(name, bool(passed), value, threshold, severity,
                         f"worst {'free-run ' if name == 'free_run' else ''}fit {value:.1f} % ({where}, "
                         f"{what}; {limit})", {"run_id": str(worst["run_id"]), "signal": str(worst["signal"])}))
    return out


def _bounds_check(result: CalibrationResult) -> Check:
    on = [n for n, b in zip(result.names, result.at_bound) if b]
    if not on:
        return Check("bounds", True, 0.0, 0.0, "caution", "no estimate on a bound of its range")
    text = ", ".join(f"{n} = {getattr(result.parameters, n):.4g} {CALIBRATABLE[n][0]}" for n in on)
    return Check("bounds", False, float(len(on)), 0.0, "caution",
                 f"{len(on)} estimate(s) on a bound of its range, so the optimum lies beyond it: {text} "
                 "(widen --bounds, or fix the parameter)", {"parameters": ", ".join(on)})


def _sd_check(result: CalibrationResult) -> Check:
    est, sd = np.abs(result.estimates), result.standard_deviations
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = sd / est
    loose = [(n, r) for n, r, b in zip(result.names, rel, result.at_bound)
             if not b and not (r <= RELATIVE_STD_LIMIT)]  # NaN off a bound: undetermined
    worst = float(np.nanmax(rel)) if np.isfinite(rel).any() else float("nan")
    if not loose:
        return Check("conditioning", True, worst, RELATIVE_STD_LIMIT, "caution",
                     f"every standard deviation at most {RELATIVE_STD_LIMIT:g} times its estimate "
                     f"(largest {100 * worst:.0f} %)" if worst == worst else
                     "no standard deviation to judge (every estimate on a bound)")
    text = ", ".join(f"{n} ±{100 * r:.0f} %" if r == r else f"{n} (undetermined)" for n, r in loose)
    return Check("conditioning", False, worst, RELATIVE_STD_LIMIT, "caution",
                 f"{len(loose)} parameter(s) the data do not determine (SD above "
                 f"{100 * RELATIVE_STD_LIMIT:g} % of the estimate): {text}",
                 {"parameters": ", ".join(n for n, _ in loose)})


# --------------------------------------------------------------------------- checks
def _as_names(parameters) -> tuple[str, ...]:
    if isinstance(parameters, str):
        parameters = (parameters,)
    try:
        names = tuple(parameters)
    except TypeError:
        raise ParameterTypeError(
            f"parameters must be a sequence of RigParameters field names; got {v.describe(parameters)}"
        ) from None
    if not names:
        raise ParameterError(
            "parameters must name at least one field to calibrate; the calibratable fields are "
            + ", ".join(CALIBRATABLE)
        )
    for n in names:
        if n not in CALIBRATABLE:
            raise ParameterError(
                f"parameters: {n!r} is not a calibratable RigParameters field; the calibratable "
                f"fields are {', '.join(CALIBRATABLE)}"
            )
    if len(set(names)) != len(names):
        raise ParameterError(f"parameters must not repeat a field; got {list(names)}")
    return names


def _as_start(start) -> RigParameters:
    if start is None:
        return RigParameters()
    if isinstance(start, (str, os.PathLike)):
        return read_rig(start).parameters
    if not isinstance(start, RigParameters):
        raise ParameterTypeError(
            f"start must be a RigParameters or the path of a rig JSON file; got {v.describe(start)}"
        )
    return start


def parse_bounds(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    """Bounds from ``NAME=LO:HI`` texts (the command line's ``--bounds``).

    Parameters
    ----------
    items : sequence of str
        E.g. ``["coulomb_friction_n=2:30", "dead_volume_cm3=1:50"]``.

    Returns
    -------
    dict
        ``{name: (lo, hi)}``; checked against the fields by :func:`calibrate`.

    Raises
    ------
    pneusid.errors.ParameterError
        A text not of the form NAME=LO:HI, or LO / HI not numbers.

    Examples
    --------
    >>> parse_bounds(["coulomb_friction_n=2:30"])
    {'coulomb_friction_n': (2.0, 30.0)}
    >>> parse_bounds(["coulomb_friction_n=2-30"])
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: --bounds 'coulomb_friction_n=2-30': expected NAME=LO:HI, e.g. coulomb_friction_n=2:30
    """
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        name, eq, rng = str(item).partition("=")
        lo_text, colon, hi_text = rng.partition(":")
        if not (eq and colon and name):
            raise ParameterError(f"--bounds {item!r}: expected NAME=LO:HI, e.g. coulomb_friction_n=2:30")
        try:
            out[name.strip()] = (float(lo_text), float(hi_text))
        except ValueError:
            raise ParameterError(f"--bounds {item!r}: LO and HI must be numbers; got {lo_text!r}:{hi_text!r}") from None
    return out


def _bounds(names, start: RigParameters, bounds) -> tuple[np.ndarray, np.ndarray]:
    given = {} if bounds is None else bounds
    if not isinstance(given, Mapping):
        raise ParameterTypeError(f"bounds must be a mapping name -> (lo, hi); got {v.describe(bounds)}")
    unknown = [k for k in given if k not in names]
    if unknown:
        raise ParameterError(
            f"bounds given for {unknown}, which are not being calibrated; the calibrated fields "
            f"are {list(names)}"
        )
    lower, upper = [], []
    for n in names:
        if n in given:
            try:
                lo, hi = given[n]
            except (TypeError, ValueError):
                raise ParameterTypeError(f"bounds[{n!r}] must be a pair (lo, hi); got {v.describe(given[n])}") from None
            lo = v.real(lo, f"bounds[{n!r}] lower")
            hi = v.real(hi, f"bounds[{n!r}] upper")
        else:
            _, lo, hi = CALIBRATABLE[n]
        if not lo < hi:
            raise ParameterError(f"bounds[{n!r}] must satisfy lower < upper; got {lo!r}:{hi!r}")
        value = getattr(start, n)
        if not lo <= value <= hi:
            raise ParameterError(
                f"bounds[{n!r}] = {lo!r}:{hi!r} must contain the start value {value!r}"
            )
        try:  # both ends must be valid RigParameters values
            for end in (lo, hi):
                RigParameters(**{**_fixed_pair(start, n, end), n: end})
        except ParameterError as exc:
            raise ParameterError(f"bounds[{n!r}] = {lo!r}:{hi!r} leaves the field's range: {exc}") from None
        lower.append(lo)
        upper.append(hi)
    lower, upper = np.array(lower), np.array(upper)
    _check_friction_order(names, start, lower, upper, given)
    return lower, upper


def _fixed_pair(start: RigParameters, name: str, value: float) -> dict:
    """The static/Coulomb partner of `name` moved out of the way, to check one bound alone."""
    if name == "coulomb_friction_n":
        return {"static_friction_n": max(start.static_friction_n, value)}
    if name == "static_friction_n":
        return {"coulomb_friction_n": min(start.coulomb_friction_n, value)}
    return {}


def _check_friction_order(names, start, lower, upper, given) -> None:
    """Static friction must stay >= Coulomb friction over the whole box of bounds."""
    ic = names.index("coulomb_friction_n") if "coulomb_friction_n" in names else None
    is_ = names.index("static_friction_n") if "static_friction_n" in names else None
    if ic is None and is_ is None:
        return
    if is_ is None:
        cap = start.static_friction_n
        if upper[ic] > cap:
            if "coulomb_friction_n" in given:
                raise ParameterError(
                    f"bounds['coulomb_friction_n'] upper {float(upper[ic])!r} exceeds static_friction_n="
                    f"{cap!r}, which is not calibrated (static friction must stay >= Coulomb); "
                    "lower the bound or calibrate static_friction_n too"
                )
            upper[ic] = cap
        return
    if ic is None:
        floor = start.coulomb_friction_n
        if lower[is_] < floor:
            if "static_friction_n" in given:
                raise ParameterError(
                    f"bounds['static_friction_n'] lower {float(lower[is_])!r} is below coulomb_friction_n="
                    f"{floor!r}, which is not calibrated (static friction must stay >= Coulomb)"
                )
            lower[is_] = floor
        return
    # Both calibrated: _Problem.params keeps static >= Coulomb at every point.


def _as_progress(progress) -> Callable[[str], None] | None:
    return v.progress(progress)


def _as_starts(starts) -> int:
    return v.integer(starts, "starts", minimum=1, maximum=100)


# --------------------------------------------------------------------------- core
@dataclass
class _Problem:
    """Scaled parameters θ = value / scale and the residual function of one calibration."""

    names: tuple[str, ...]
    start: RigParameters
    lower: np.ndarray
    upper: np.ndarray
    residuals: Callable[[RigParameters], np.ndarray]
    groups: np.ndarray  # group index of every residual (one noise level each)
    clusters: np.ndarray | None = None  # replay segment of every residual (logs mode)

    def __post_init__(self) -> None:
        x0 = np.array([getattr(self.start, n) for n in self.names])
        span = self.upper - self.lower
        self.scale = np.where(x0 > 0, x0, span)

    def params(self, theta: np.ndarray) -> RigParameters:
        values = dict(zip(self.names, np.clip(theta * self.scale, self.lower, self.upper).tolist()))
        if "coulomb_friction_n" in values and "static_friction_n" in values:
            # Where the search puts the breakaway level below the Coulomb level the
            # twin runs with the two equal (no Stribeck hump): the box of bounds
            # then needs no split, and every point of it is a valid rig.
            values["static_friction_n"] = max(values["static_friction_n"], values["coulomb_friction_n"])
        return dataclasses.replace(self.start, **values)

    def fun(self, theta: np.ndarray) -> np.ndarray:
        return self.residuals(self.params(theta))


def _starts(problem: _Problem, n_starts: int, seed: int) -> list[np.ndarray]:
    """The start itself, then Latin-hypercube points (log-uniform where lower > 0)."""
    out = [np.array([getattr(problem.start, n) for n in problem.names])]
    if n_starts > 1:
        u = qmc.LatinHypercube(d=len(problem.names), seed=seed).random(n_starts - 1)
        lo, hi = problem.lower, problem.upper
        log_ok = lo > 0
        with np.errstate(divide="ignore"):
            log_pts = np.exp(np.log(np.where(log_ok, lo, 1.0))
                             + u * (np.log(np.where(log_ok, hi, 1.0)) - np.log(np.where(log_ok, lo, 1.0))))
        lin_pts = lo + u * (hi - lo)
        out.extend(np.where(log_ok, log_pts, lin_pts))
    return out


def _solve(problem: _Problem, *, n_starts: int, seed: int, diff_step: float, max_iterations: int,
           say, label: str):
    lo_t, hi_t = problem.lower / problem.scale, problem.upper / problem.scale
    best = None
    rows = []
    histories = []
    for i, x0 in enumerate(_starts(problem, n_starts, seed)):
        t0 = time.perf_counter()
        theta0 = np.clip(x0 / problem.scale, lo_t, hi_t)
        r0 = problem.fun(theta0)
        history = [0.5 * float(r0 @ r0)]
        if say:
            say(f"{label}: start {i + 1}/{n_starts}: cost {history[0]:.6g} at "
                + _values_text(problem.names, theta0 * problem.scale))

        res = least_squares(problem.fun, theta0, jac="2-point", bounds=(lo_t, hi_t), method="trf",
                            x_scale=1.0, diff_step=diff_step, max_nfev=max_iterations * (len(theta0) + 2),
                            callback=_iteration_reporter(history, say, label, i, n_starts, problem))
        seconds = time.perf_counter() - t0
        row = {"start": i + 1, "initial_cost": history[0], "cost": float(res.cost),
               "iterations": len(history) - 1, "evaluations": int(res.nfev), "seconds": seconds,
               "status": int(res.status)}
        row.update({f"start_{n}": float(v) for n, v in zip(problem.names, theta0 * problem.scale)})
        rows.append(row)
        histories.append(history)
        if say:
            say(f"{label}: start {i + 1}/{n_starts} done in {seconds:.1f} s: cost {res.cost:.6g} "
                f"after {row['iterations']} iterations ({res.message})")
        if best is None or res.cost < best[0].cost:
            best = (res, theta0, i)
    res, theta0, i_best = best
    return res, theta0, histories[i_best], pd.DataFrame(rows)


def _iteration_reporter(history: list, say, label: str, i: int, n_starts: int, problem: _Problem):
    """least_squares' per-iteration callback: record the cost, report a progress line."""

    def callback(intermediate_result):  # scipy passes an OptimizeResult by this name
        cost = float(intermediate_result.cost)
        history.append(cost)
        if say:
            say(f"{label}: start {i + 1}/{n_starts}, iteration {len(history) - 1}: cost {cost:.6g} at "
                + _values_text(problem.names, intermediate_result.x * problem.scale))

    return callback


def _values_text(names, values) -> str:
    return ", ".join(f"{n}={v:.5g}" for n, v in zip(names, values))


#: Least number of replay segments for the cluster-robust covariance: 5 per
#: estimated parameter and 20 in all (with fewer the sandwich itself is too noisy,
#: and the per-group variance, optimistic for correlated residuals, is used).
_MIN_CLUSTERS_PER_PARAMETER = 5
_MIN_CLUSTERS = 20


def _uncertainty(problem: _Problem, res) -> tuple[np.ndarray, np.ndarray, str]:
    """Standard deviations and correlation (field units) from the Jacobian at the solution.

    Returns the method used too: "cluster-robust" (sandwich over replay
    segments) or "per-group variance" (see the module docstring).
    """
    J = np.asarray(res.jac, dtype=float)
    r = np.asarray(res.fun, dtype=float)
    m, n = J.shape
    scale = problem.scale
    free = ~_on_bound(res.x * scale, problem.lower, problem.upper)
    sd = np.full(n, np.nan)
    corr = np.full((n, n), np.nan)
    Jf = J[:, free]
    k = Jf.shape[1]
    clusters = problem.clusters
    n_clusters = 0 if clusters is None else np.unique(clusters).size
    if clusters is not None and n_clusters >= max(_MIN_CLUSTERS, _MIN_CLUSTERS_PER_PARAMETER * k):
        method = "cluster-robust"
        bread = Jf.T @ Jf
        # Σ_c (J_cᵀ r_c)(J_cᵀ r_c)ᵀ: the score of each segment (Liang & Zeger 1986).
        scores = np.zeros((n_clusters, k))
        _, idx = np.unique(clusters, return_inverse=True)
        np.add.at(scores, idx, Jf * r[:, None])
        meat = scores.T @ scores * n_clusters / (n_clusters - 1)
        inv = _inverse(bread)
        cov_t = None if inv is None else inv @ meat @ inv
    else:
        method = "per-group variance"
        fisher = np.zeros((k, k))
        for g in np.unique(problem.groups):
            rows = problem.groups == g
            dof = rows.sum() * (1.0 - n / m)
            s2 = float(r[rows] @ r[rows]) / dof if dof > 0 else np.nan
            if s2 > 0 and np.isfinite(s2):
                fisher += Jf[rows].T @ Jf[rows] / s2
        cov_t = _inverse(fisher)
    if k and cov_t is not None:
        cov = cov_t * np.outer(scale[free], scale[free])
        s = np.sqrt(np.diag(cov))
        sd[free] = s
        corr[np.ix_(free, free)] = cov / np.outer(s, s)
    return sd, corr, method


def _inverse(a: np.ndarray) -> np.ndarray | None:
    """Inverse of a symmetric information matrix, or None when it is singular."""
    if a.size == 0 or not np.all(np.isfinite(a)) or np.linalg.matrix_rank(a) < a.shape[0]:
        return None
    return np.linalg.inv(a)


def _on_bound(x, lower, upper) -> np.ndarray:
    span = upper - lower
    return (x - lower <= 1e-6 * span) | (upper - x <= 1e-6 * span)


# --------------------------------------------------------------------------- logs
@dataclass(frozen=True)
class _Replayed:
    """One log, ready to replay: duties, load case, measured signals, restart points."""

    label: str
    file: str
    sha256: str
    duty_a: np.ndarray
    duty_b: np.ndarray
    position_mm: np.ndarray
    p1_mpa: np.ndarray
    load_kg: float
    orientation: str
    restarts: np.ndarray  # sample indices where a replay segment starts (0 first)
    rest_p1_mpa: np.ndarray  # p1 at each restart: mean of the readings at rest before it

    def segments(self):
        """(start, stop) sample pairs; segment j replays samples start..stop inclusive."""
        ends = np.r_[self.restarts[1:], self.duty_a.size - 1]
        return list(zip(self.restarts.tolist(), ends.tolist()))


#: Samples the rod must have read the same position, valves shut, before a
#: restart point (``restart="rest"``): 5 samples = 50 ms at Ts = 0.01 s (a rod
#: still creeping below the 0.01 mm pitch per sample would make a worse start).
REST_SAMPLES = 5


def _rest_points(duty_a, duty_b, position_mm, p1_mpa, n_rest: int) -> tuple[np.ndarray, np.ndarray]:
    """Samples k where a valve opens after the rod has rested (same reading, valves
    shut) for `n_rest` samples; with the measured p1 there (the mean at rest)."""
    shut = (duty_a == 0) & (duty_b == 0)
    same = np.r_[False, np.diff(position_mm) == 0.0]
    n = duty_a.size
    # resting[k]: samples k - n_rest + 1 .. k all shut and unchanged.
    ok = shut & same
    run = np.convolve(ok.astype(int), np.ones(n_rest, dtype=int))[:n]
    resting = run == n_rest
    opens = np.r_[False, ~shut[1:] & shut[:-1]]
    ks = np.flatnonzero(opens & np.r_[False, resting[:-1]])
    # The valve opens at k; the rod rested at k - n_rest .. k - 1 and still reads
    # the same at k (the reading is taken before the command acts).
    ks = ks[position_mm[ks] == position_mm[ks - 1]]
    starts = np.r_[0, ks - 1].astype(np.int64)
    starts = np.unique(starts)
    p_rest = np.array([p1_mpa[max(0, k - n_rest + 1): k + 1].mean() if k > 0 else p1_mpa[0]
                       for k in starts])
    return starts, p_rest


def _as_logs(logs, restart: str) -> list[_Replayed]:
    if isinstance(logs, (str, os.PathLike, RunLog)):
        logs = [logs]
    try:
        items = list(logs)
    except TypeError:
        raise ParameterTypeError(f"logs must be a sequence of RunLog or log paths; got {v.describe(logs)}") from None
    if not items:
        raise ParameterError("logs must hold at least one log to calibrate on; got none")
    out = []
    for i, item in enumerate(items):
        if isinstance(item, (str, os.PathLike)):
            log = read_log(item)
        elif isinstance(item, RunLog):
            log = item
        else:
            raise ParameterTypeError(f"logs[{i}] must be a RunLog or the path of a log; got {v.describe(item)}")
        if log.entry is None:
            raise ParameterError(
                f"logs[{i}] ({log.path}) has no manifest entry, so its load and mounting are unknown; "
                "describe it in the manifest beside it (pneusid.logs.write_log)"
            )
        version = log.entry.provenance.simulator_version or ""
        if version.endswith("linear model"):
            raise ParameterError(
                f"logs[{i}] ({log.path}) was simulated on the linear model ({version}): it has no "
                "pressure (p1_mpa is a placeholder) and no physics to fit; calibrate on rig or "
                "measured logs"
            )
        missing = [c for c in ("valve_a_duty", "valve_b_duty", "p1_mpa") if not log.has(c)]
        if missing:
            raise ParameterError(
                f"logs[{i}] ({log.path}) has no {', '.join(missing)} column(s); the calibration replays the "
                "recorded valve duties and fits the chamber pressure, so it needs logs with both"
            )
        path = Path(log.path)
        duty_a = log.data["valve_a_duty"].to_numpy(dtype=np.int64)
        duty_b = log.data["valve_b_duty"].to_numpy(dtype=np.int64)
        y, p1 = log.position_mm, log.p1_mpa
        if restart == "rest":
            starts, p_rest = _rest_points(duty_a, duty_b, y, p1, REST_SAMPLES)
        else:
            starts, p_rest = np.array([0]), np.array([p1[0]])
        out.append(_Replayed(
            label=log.entry.id, file=path.name, sha256=sha256_of(path) if path.is_file() else "",
            duty_a=duty_a, duty_b=duty_b, position_mm=y, p1_mpa=p1,
            load_kg=float(log.entry.load_kg), orientation=log.entry.orientation,
            restarts=starts, rest_p1_mpa=p_rest,
        ))
    return out


# Fields that act on a log only in some load cases (pneusid.rig.physics): the
# payload's friction is mu * m_load * g on a horizontal mounting, nothing at 0 kg
# or vertical. On logs where none acts, the residuals do not depend on it at all.
_ACTS_ONLY_ON = {
    "payload_friction_n_per_n": (lambda log: log.load_kg > 0 and log.orientation == "horizontal",
                                 "a horizontal log with a payload (load_kg > 0)"),
}


def _check_determined(names, replays) -> None:
    """Refuse a field that no log can determine (it has no effect on any of them)."""
    for name in names:
        if name in _ACTS_ONLY_ON:
            acts, what = _ACTS_ONLY_ON[name]
            if not any(acts(log) for log in replays):
                cases = ", ".join(f"{log.file} ({log.load_kg:g} kg {log.orientation})" for log in replays)
                raise ParameterError(
                    f"{name} cannot be determined from these logs: it acts only on {what}, and none is one "
                    f"({cases}); add such a log or leave {name} out of the parameters")


def _as_weights(weights) -> dict[str, float]:
    if weights is None:
        return dict(DEFAULT_LOG_WEIGHTS)
    if not isinstance(weights, Mapping):
        raise ParameterTypeError(f"weights must be a mapping signal -> weight; got {v.describe(weights)}")
    unknown = [k for k in weights if k not in _SIGNALS]
    if unknown:
        raise ParameterError(f"weights: unknown signal(s) {unknown}; the signals are {list(_SIGNALS)}")
    out = dict(DEFAULT_LOG_WEIGHTS)
    out.update({k: v.real(w, f"weights[{k!r}]", minimum=0.0) for k, w in weights.items()})
    if not any(out.values()):
        raise ParameterError(f"weights must give at least one signal a weight > 0; got {out}")
    return out


def _replay(params: RigParameters, log: _Replayed, valve_mode: str, *, segmented: bool = True):
    """The twin's position and p1 at every sample of `log` (row 0: the first reading).

    Segmented: every segment starts again from the measured state at its
    restart point (rod at rest at the read position, p1 the mean reading at
    rest) -- multiple shooting, so an error does not carry from one
    manoeuvre into all the later ones. Otherwise one replay from sample 0.
    """
    p = params
    rig = Rig(p, valve_mode=valve_mode)
    n = log.duty_a.size
    out = {k: np.empty(n) for k in ("position_mm", "velocity_mm_s", "p1_mpa")}
    pieces = log.segments() if segmented else [(0, n - 1)]
    p_starts = log.rest_p1_mpa if segmented else log.rest_p1_mpa[:1]
    for (a, b), p0 in zip(pieces, p_starts):
        x0 = min(max(float(log.position_mm[a]), 0.0), p.stroke_mm)
        traj = rig.replay(log.duty_a[a:b + 1], log.duty_b[a:b + 1], position_mm=x0,
                          load_kg=log.load_kg, orientation=log.orientation,
                          p1_mpa=min(max(float(p0), 0.0), p.supply_pressure_mpa))
        for k, arr in out.items():
            arr[a:b + 1] = getattr(traj, k)
    time_s = np.round(np.arange(n) * p.ts_s, 9)
    for arr in (time_s, *out.values()):
        arr.setflags(write=False)
    return Trajectory(time_s=time_s, **out)


def replay_log(log, params: RigParameters | None = None, *, valve_mode: str = "averaged",
               restart: str = "none"):
    """The twin's replay of a log: what a calibration compares with it.

    Parameters
    ----------
    log : RunLog or path-like
        A raw log with a manifest entry (load and mounting come from it).
    params : RigParameters, optional
        Default ``RigParameters()``.
    valve_mode : {"averaged", "switching"}, keyword-only
    restart : {"none", "rest"}, keyword-only
        ``"none"`` (default): one replay of the whole log from its first
        reading (the free-run simulation); ``"rest"``: restarted from the
        measured state at every rest point, as :func:`calibrate` fits it.

    Returns
    -------
    pneusid.rig.Trajectory
        Position and p1 of the twin at every sample of the log (row 0 the
        first reading); the velocity is the twin's own.

    Examples
    --------
    >>> from pneusid.rig import Rig
    >>> log = Rig(seed=1).run([255.0] * 30 + [0.0] * 30, kind="identification", run_id="r",
    ...                       position_mm=50.0)
    >>> traj = replay_log(log)    # from the first readings: p1 with its sensor noise
    >>> bool(abs(traj.position_mm - log.position_mm).max() < 0.05)
    True
    """
    v.choice(valve_mode, "valve_mode", VALVE_MODES)
    v.choice(restart, "restart", ("rest", "none"))
    params = RigParameters() if params is None else _as_start(params)
    return _replay(params, _as_logs([log], restart)[0], valve_mode, segmented=restart == "rest")


def calibrate(
    logs,
    *,
    parameters: Sequence[str],
    bounds: Mapping[str, tuple[float, float]] | None = None,
    weights: Mapping[str, float] | None = None,
    start=None,
    starts: int = 1,
    seed: int = 0,
    valve_mode: str = "averaged",
    restart: str = "rest",
    max_iterations: int = 50,
    progress=None,
) -> CalibrationResult:
    """Fit named rig parameters to logs by replaying their recorded commands.

    Parameters
    ----------
    logs : sequence of RunLog or path-like
        Raw logs with manifest entries (their load and mounting are read from
        the entry), open-loop or closed-loop.
    parameters : sequence of str, keyword-only
        The fields to estimate, from :data:`CALIBRATABLE` (e.g.
        ``["coulomb_friction_n", "inlet_conductance_dm3_s_bar",
        "outlet_conductance_dm3_s_bar", "dead_volume_cm3"]``).
    bounds : mapping, keyword-only
        ``{name: (lo, hi)}`` in the field's unit; default the ranges of
        :data:`CALIBRATABLE`. Static friction is kept >= Coulomb friction over
        the whole search (a default bound is narrowed to that; a given one
        that breaks it is refused).
    weights : mapping, keyword-only
        Per-signal residual weights, ``{"position_mm": per mm, "p1_mpa": per MPa}``
        (default :data:`DEFAULT_LOG_WEIGHTS`); 0 leaves a signal out.
    start : RigParameters or path-like, keyword-only
        Where the first start begins and what the other fields keep (default
        ``RigParameters()``); a path reads a rig JSON file.
    starts : int, keyword-only
        Number of starts: the start itself, then Latin-hypercube points in the
        bounds (seeded by `seed`); the best solution is kept.
    seed : int, keyword-only
    valve_mode : {"averaged", "switching"}, keyword-only
        The twin's valve model in the replay (averaged: fast; equal to
        switching for the 0 / ±255 commands of a continuous-step excitation).
    restart : {"rest", "none"}, keyword-only
        ``"rest"`` (default): the replay starts again from the measured state
        wherever the rod has rested with the valves shut for
        :data:`REST_SAMPLES` samples before a valve opens (position read, at
        rest, p1 the mean reading at rest) -- multiple shooting, which keeps
        the open-loop drift of an integrating plant from burying the
        parameters' effect; ``"none"``: one replay of the whole log from its
        first reading (the free-run simulation error).
    max_iterations : int, keyword-only
        Per start.
    progress : None, True or callable, keyword-only
        One line per iteration (cost and current values), passed to the callable;
        True logs them (:func:`pneusid._validate.progress`).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    pneusid.errors.ParameterError
        An unknown or repeated field (the message lists the calibratable
        ones), bad bounds (naming the field), a log without a manifest entry,
        bad weights, or a field no log can determine (the payload's friction
        on logs without a horizontal payload).
    pneusid.errors.LogFormatError
        A path that is not a valid log.

    Examples
    --------
    A twin whose Coulomb friction is 12 N instead of 8 N, recovered from one
    short log of itself:

    >>> import dataclasses
    >>> from pneusid.rig import Rig, RigParameters
    >>> truth = dataclasses.replace(RigParameters(), coulomb_friction_n=12.0)
    >>> u = [255.0] * 40 + [0.0] * 20 + [-255.0] * 40 + [0.0] * 20
    >>> log = Rig(truth, seed=1).run(u * 3, kind="identification", run_id="demo", position_mm=60.0)
    >>> res = calibrate([log], parameters=["coulomb_friction_n"])
    >>> round(float(res.estimates[0]), 1)
    12.0
    """
    names = _as_names(parameters)
    base = _as_start(start)
    lower, upper = _bounds(names, base, bounds)
    w = _as_weights(weights)
    n_starts = _as_starts(starts)
    seed = v.seed(seed)
    v.choice(valve_mode, "valve_mode", VALVE_MODES)
    max_it = v.integer(max_iterations, "max_iterations", minimum=1)
    v.choice(restart, "restart", ("rest", "none"))
    say = _as_progress(progress)
    replays = _as_logs(logs, restart)
    _check_determined(names, replays)
    t0 = time.perf_counter()

    signals = [s for s in _SIGNALS if w[s] > 0]
    groups, clusters = [], []
    n_seen = 0
    for j, log in enumerate(replays):
        n = log.duty_a.size - 1  # row 0 is the initial state itself
        # Segment of samples 1..N-1: segment j ends at (and includes) its stop sample.
        seg = np.searchsorted(np.array([b for _, b in log.segments()]), np.arange(1, n + 1)) + n_seen
        n_seen = int(seg.max()) + 1
        for g, s in enumerate(signals):
            groups.append(np.full(n, j * len(signals) + g))
            clusters.append(seg)
    groups = np.concatenate(groups)
    clusters = np.concatenate(clusters)

    def residuals(params: RigParameters) -> np.ndarray:
        parts = []
        for log in replays:
            twin = _replay(params, log, valve_mode)
            for s in signals:
                parts.append(w[s] * (getattr(twin, s)[1:] - getattr(log, s)[1:]))
        return np.concatenate(parts)

    problem = _Problem(names=names, start=base, lower=lower, upper=upper, residuals=residuals,
                       groups=groups, clusters=clusters if restart == "rest" else None)
    res, theta0, history, starts_table = _solve(
        problem, n_starts=n_starts, seed=seed, diff_step=_LOG_DIFF_STEP, max_iterations=max_it,
        say=say, label="calibrate")
    sd, corr, sd_method = _uncertainty(problem, res)
    calibrated = problem.params(res.x)
    estimates = np.array([getattr(calibrated, n) for n in names])

    start_params = problem.params(theta0)
    fit_rows = []
    for log in replays:
        now, before = _replay(calibrated, log, valve_mode), _replay(start_params, log, valve_mode)
        free = _replay(calibrated, log, valve_mode, segmented=False)
        for s in _SIGNALS:
            y = getattr(log, s)
            fit_rows.append({
                "run_id": log.label, "file": log.file, "signal": s, "unit": _SIGNAL_UNITS[s],
                "n_samples": int(log.duty_a.size), "segments": int(log.restarts.size),
                "fit_percent": _fit(y, getattr(now, s)),
                "rmse": float(np.sqrt(np.mean((getattr(now, s) - y) ** 2))),
                "initial_fit_percent": _fit(y, getattr(before, s)),
                "free_run_fit_percent": _fit(y, getattr(free, s)),
                "weight": w[s],
            })
    initial, estimates, sd, lower_ro, upper_ro, corr = map(v.readonly, (
        theta0 * problem.scale, estimates, sd, lower, upper, corr))
    return CalibrationResult(
        mode="logs", parameters=calibrated, start=base, names=names, initial=initial,
        estimates=estimates, standard_deviations=sd, lower=lower_ro, upper=upper_ro,
        correlation=corr, fit=pd.DataFrame(fit_rows), cost=float(res.cost),
        cost_history=v.readonly(history), starts=starts_table, n_residuals=int(res.fun.size),
        iterations=len(history) - 1, seconds=time.perf_counter() - t0,
        data=tuple({"run_id": log.label, "file": log.file, "sha256": log.sha256,
                    "load_kg": log.load_kg, "orientation": log.orientation,
                    "n_samples": int(log.duty_a.size)} for log in replays),
        conditions={"valve_mode": valve_mode, "weights": w, "diff_step": _LOG_DIFF_STEP,
                    "starts": n_starts, "seed": seed, "max_iterations": max_it, "restart": restart,
                    "standard_deviations": sd_method,
                    "replay": "recorded valve duties through the twin without its sensor models, "
                              + ("restarted from the measured state at every rest point"
                                 if restart == "rest" else "from the first reading")},
        message=str(res.message),
    )


def _fit(y, y_hat) -> float:
    return fit_percent(y, y_hat)


# --------------------------------------------------------------------------- step indices
def paper_targets() -> dict[tuple[float, str], dict[str, float]]:
    """The paper's measured step indices per load case (Tables 2–4), as targets.

    No load horizontal: Table 2, experiment column; 1/5/10 kg: Tables 3
    (horizontal) and 4 (vertical). The paper has no vertical no-load run.

    Returns
    -------
    dict
        ``{(load_kg, orientation): {index: value}}`` for the seven cases.

    Examples
    --------
    >>> t = paper_targets()
    >>> len(t), t[(10.0, "vertical")]["iae_mm_s"]
    (7, 166.75)
    """
    out = {}
    for case in LOAD_CASES:
        values, _ = paper_indices(case.load_kg, case.orientation)
        if values is not None:
            out[(case.load_kg, case.orientation)] = values
    return out


@lru_cache(maxsize=1)
def paper_gains():
    """The paper's PFC-O as a :class:`pneusid.gains.Gains`: the controller its tables were measured with.

    Eq. (1), λ = 0.95, n1 = 2, observer poles 0.05, 0.04, 0.001 (section 4.1 and Table 2);
    built once, in memory (``path`` None).

    Examples
    --------
    >>> g = paper_gains()
    >>> g.design.lam, g.design.n1, g.path
    (0.95, 2, None)
    """
    built = design_gains(PAPER_EQ1, lam=0.95, n1=2, observer_poles=PAPER_OBSERVER_POLES,
                         provenance={"source": "the paper's PFC-O: eq. (1), lambda 0.95, n1 2, "
                                               "observer poles 0.05, 0.04, 0.001"})
    with tempfile.TemporaryDirectory() as tmp:
        path = write_gains(Path(tmp) / "paper_gains.json", built)
        gains = read_gains(path)
    return dataclasses.replace(gains, path=None)


def _as_targets(targets) -> dict[tuple[float, str], dict[str, float]]:
    if targets is None:
        return paper_targets()
    if not isinstance(targets, Mapping) or not targets:
        raise ParameterTypeError(
            "targets must be a non-empty mapping (load_kg, orientation) -> {index: value}; got "
            f"{v.describe(targets)}"
        )
    out = {}
    for key, values in targets.items():
        try:
            load, orientation = key
        except (TypeError, ValueError):
            raise ParameterError(f"targets key {key!r} must be a pair (load_kg, orientation)") from None
        load = v.real(load, f"targets key {key!r} load_kg", minimum=0.0)
        v.choice(orientation, f"targets key {key!r} orientation", ORIENTATIONS)
        if not isinstance(values, Mapping):
            raise ParameterTypeError(f"targets[{key!r}] must be a mapping index -> value; got {v.describe(values)}")
        out[(load, orientation)] = {k: v.real(x, f"targets[{key!r}][{k!r}]") for k, x in values.items()}
    return out


def calibrate_to_indices(
    targets=None,
    *,
    parameters: Sequence[str],
    indices: Sequence[str] = PAPER_TARGET_INDICES,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    weights: Mapping[str, float] | None = None,
    start=None,
    gains=None,
    starts: int = 1,
    seed: int = 0,
    step_mm: float = 100.0,
    duration_s: float = 5.0,
    valve_mode: str = "averaged",
    max_iterations: int = 50,
    progress=None,
) -> CalibrationResult:
    """Fit named rig parameters to reported step indices per load case.

    For each target case (load, mounting) the controller of `gains` runs a
    single step of `step_mm` from rest at 0 mm over `duration_s` on the twin
    (:func:`pneusid.loadcases.run_load_cases`, with its metric definitions:
    rise 10–90 % and settling 2 % at the samples, IAE = Ts·Σ|e| in mm·s); the
    residuals are ``weight · (ours − target) / target`` for each index.

    Parameters
    ----------
    targets : mapping, optional
        ``{(load_kg, orientation): {index: value}}``; default
        :func:`paper_targets` (the paper's Tables 2–4).
    parameters : sequence of str, keyword-only
        The fields to estimate (:data:`CALIBRATABLE`).
    indices : sequence of str, keyword-only
        Which indices of the targets to fit: any of ``settling_time_s,
        rise_time_s, steady_state_error_percent, iae_mm_s, overshoot_percent``
        (default IAE and rise time).
    bounds, start, starts, seed, max_iterations, progress : keyword-only
        As in :func:`calibrate`.
    weights : mapping, keyword-only
        Per-index weights (default 1 each).
    gains : pneusid.gains.Gains or path-like, keyword-only
        The controller; default the paper's PFC-O (eq. (1), λ = 0.95, n1 = 2,
        observer poles 0.05, 0.04, 0.001) -- the controller the paper's tables
        were measured with.
    step_mm, duration_s, valve_mode : keyword-only
        The step and the twin's valve model.

    Returns
    -------
    CalibrationResult
        ``mode="step-indices"``; ``fit`` has one row per case and index.

    Raises
    ------
    pneusid.errors.ParameterError
        As :func:`calibrate`; an unknown index, or a target without that index.

    Examples
    --------
    The inlet conductance that gives the paper's 10 kg vertical IAE (Table 4)
    under the paper's controller, all else as ``RigParameters()``:

    >>> res = calibrate_to_indices({(10.0, "vertical"): {"iae_mm_s": 166.75}},
    ...                            parameters=["inlet_conductance_dm3_s_bar"], indices=["iae_mm_s"])
    >>> res.mode, bool(abs(res.fit["error_percent"].iloc[0]) < 1.0)
    ('step-indices', True)
    """
    names = _as_names(parameters)
    base = _as_start(start)
    lower, upper = _bounds(names, base, bounds)
    wanted = _as_names_from(indices, "indices", _INDEX_NAMES)
    goals = _as_targets(targets)
    for key, values in goals.items():
        missing = [i for i in wanted if i not in values]
        if missing:
            raise ParameterError(f"targets[{key!r}] has no value for {missing}; it has {list(values)}")
        for i in wanted:
            if values[i] == 0:
                raise ParameterError(f"targets[{key!r}][{i!r}] is 0; relative errors need a non-zero target")
    w = {i: 1.0 for i in wanted}
    if weights is not None:
        if not isinstance(weights, Mapping):
            raise ParameterTypeError(f"weights must be a mapping index -> weight; got {v.describe(weights)}")
        for k, val in weights.items():
            if k not in wanted:
                raise ParameterError(f"weights: {k!r} is not one of the fitted indices {list(wanted)}")
            w[k] = v.real(val, f"weights[{k!r}]", minimum=0.0)
    n_starts = _as_starts(starts)
    seed = v.seed(seed)
    max_it = v.integer(max_iterations, "max_iterations", minimum=1)
    step = v.positive(step_mm, "step_mm")
    duration = v.positive(duration_s, "duration_s")
    v.choice(valve_mode, "valve_mode", VALVE_MODES)
    say = _as_progress(progress)
    controller = paper_gains() if gains is None else gains
    controller_text = ("the paper's PFC-O (eq. (1), lambda 0.95, n1 2, observer poles 0.05, 0.04, 0.001)"
                       if gains is None else f"gains {getattr(gains, 'path', None) or gains}")
    t0 = time.perf_counter()
    cases = list(goals)
    target_vec = np.array([goals[c][i] for c in cases for i in wanted])
    weight_vec = np.array([w[i] for c in cases for i in wanted])

    def indices_of(params: RigParameters) -> np.ndarray:
        table = _step_table(controller, params, cases, step, duration, valve_mode)
        return np.array([table[c][i] for c in cases for i in wanted])

    def residuals(params: RigParameters) -> np.ndarray:
        ours = indices_of(params)
        r = weight_vec * (ours - target_vec) / np.abs(target_vec)
        # A response that never reaches the index (NaN) is a large, finite miss.
        return np.where(np.isfinite(r), r, 10.0 * np.maximum(weight_vec, 1.0))

    problem = _Problem(names=names, start=base, lower=lower, upper=upper, residuals=residuals,
                       groups=np.zeros(target_vec.size, dtype=int))
    res, theta0, history, starts_table = _solve(
        problem, n_starts=n_starts, seed=seed, diff_step=_INDEX_DIFF_STEP, max_iterations=max_it,
        say=say, label="calibrate to step indices")
    sd, corr, sd_method = _uncertainty(problem, res)
    calibrated = problem.params(res.x)
    estimates = np.array([getattr(calibrated, n) for n in names])
    before = indices_of(problem.params(theta0))
    after = indices_of(calibrated)
    fit_rows = []
    k = 0
    for (load, orientation) in cases:
        for i in wanted:
            fit_rows.append({"load_kg": load, "orientation": orientation, "index": i,
                             "target": float(target_vec[k]), "initial": float(before[k]),
                             "calibrated": float(after[k]),
                             "error_percent": float(100.0 * (after[k] - target_vec[k]) / abs(target_vec[k])),
                             "weight": w[i]})
            k += 1
    initial, estimates, sd, lower_ro, upper_ro, corr = map(v.readonly, (
        theta0 * problem.scale, estimates, sd, lower, upper, corr))
    data = tuple({"load_kg": load, "orientation": o,
                  "source": paper_indices(load, o)[1] if targets is None else "given targets"}
                 for load, o in cases)
    return CalibrationResult(
        mode="step-indices", parameters=calibrated, start=base, names=names, initial=initial,
        estimates=estimates, standard_deviations=sd, lower=lower_ro, upper=upper_ro,
        correlation=corr, fit=pd.DataFrame(fit_rows), cost=float(res.cost),
        cost_history=v.readonly(history), starts=starts_table, n_residuals=int(res.fun.size),
        iterations=len(history) - 1, seconds=time.perf_counter() - t0, data=data,
        conditions={"valve_mode": valve_mode, "indices": list(wanted), "weights": w,
                    "diff_step": _INDEX_DIFF_STEP, "starts": n_starts, "seed": seed,
                    "max_iterations": max_it, "step_mm": step, "duration_s": duration,
                    "controller": controller_text, "metric_options": METRIC_OPTIONS.as_dict(),
                    "standard_deviations": sd_method,
                    "targets": "the paper's Tables 2-4 (Osman et al. 2015)" if targets is None
                    else "given targets"},
        message=str(res.message),
    )


# --------------------------------------------------------------------------- targets
@dataclass(frozen=True)
class TargetCheck:
    """A load-case table against the targets the shipped twin was calibrated for.

    Attributes
    ----------
    cases : pandas.DataFrame
        One row per paper-valued case and index: ``load_kg, orientation,
        index, ours, paper, error_percent, within``.
    horizontal_ratio, paper_horizontal_ratio : float
        IAE at 10 kg over IAE at 0 kg, horizontal: ours and the paper's (1.38).
    worst_case : (float, str)
        The (load_kg, orientation) of the largest IAE in the table.
    tolerance, ratio_minimum : float
        The targets checked: every index within ±tolerance of the paper's, and
        the horizontal ratio at least ratio_minimum.
    """

    cases: pd.DataFrame
    horizontal_ratio: float
    paper_horizontal_ratio: float
    worst_case: tuple
    tolerance: float
    ratio_minimum: float

    @property
    def met(self) -> bool:
        """Every target met: indices within tolerance, ratio, 10 kg vertical the worst."""
        return (bool(self.cases["within"].all()) and self.horizontal_ratio >= self.ratio_minimum
                and tuple(self.worst_case) == (10.0, "vertical"))

    def describe(self) -> str:
        """One line per target, with the computed figures."""
        n_in = int(self.cases["within"].sum())
        worst = self.cases.loc[self.cases["error_percent"].abs().idxmax()]
        return "\n".join([
            f"{n_in}/{len(self.cases)} paper-valued indices within ±{100 * self.tolerance:g} % "
            f"(largest miss: {worst.load_kg:g} kg {worst.orientation} {worst['index']} "
            f"{worst.error_percent:+.1f} %)",
            f"horizontal 10 kg / 0 kg IAE {self.horizontal_ratio:.2f} (target >= {self.ratio_minimum:g}, "
            f"paper {self.paper_horizontal_ratio:.2f})",
            f"worst case {self.worst_case[0]:g} kg {self.worst_case[1]} (target: 10 kg vertical)",
        ])


def check_paper_targets(table: pd.DataFrame, *, indices: Sequence[str] = PAPER_TARGET_INDICES,
                        tolerance: float = 0.20, ratio_minimum: float = 1.2) -> TargetCheck:
    """Check a load-case table against the twin's calibration targets: the paper's Tables 2–4.

    Parameters
    ----------
    table : pandas.DataFrame
        A load-case table with the paper's columns (``run_load_cases(...).table``,
        or the ``load_cases.csv`` the pipeline writes): ``load_kg, orientation``,
        each index and its ``paper_`` column; the cases of 0 and 10 kg horizontal.
    indices : sequence of str, keyword-only
        The indices held to `tolerance` (default IAE and rise time).
    tolerance : float, keyword-only
        Largest relative miss of the paper's value (0.20: ±20 %).
    ratio_minimum : float, keyword-only
        Least horizontal 10 kg / 0 kg IAE ratio (paper: 62.10 / 44.90 = 1.38).

    Returns
    -------
    TargetCheck

    Raises
    ------
    pneusid.errors.ParameterError
        A column or the 0 / 10 kg horizontal case is missing.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"load_kg": [0.0, 10.0, 10.0], "orientation": ["horizontal", "horizontal", "vertical"],
    ...                   "iae_mm_s": [50.0, 62.0, 160.0], "paper_iae_mm_s": [44.9, 62.1, 166.75]})
    >>> check = check_paper_targets(t, indices=["iae_mm_s"])
    >>> check.met, round(check.horizontal_ratio, 2)
    (True, 1.24)
    """
    tol = v.real(tolerance, "tolerance", minimum=0.0, include_minimum=False)
    ratio_min = v.real(ratio_minimum, "ratio_minimum", minimum=0.0)
    wanted = _as_names_from(indices, "indices", _INDEX_NAMES)
    if not isinstance(table, pd.DataFrame):
        raise ParameterTypeError(f"table must be a pandas DataFrame; got {v.describe(table)}")
    needed = list(dict.fromkeys(["load_kg", "orientation", "iae_mm_s", "paper_iae_mm_s", *wanted,
                                 *(f"paper_{i}" for i in wanted)]))
    missing = [c for c in needed if c not in table.columns]
    if missing:
        raise ParameterError(f"table lacks the columns {missing}; it has {list(table.columns)}")
    rows = []
    for r in table.to_dict(orient="records"):
        for i in wanted:
            paper = r[f"paper_{i}"]
            if paper is None or not np.isfinite(paper):
                continue
            error = (r[i] - paper) / abs(paper)
            rows.append({"load_kg": float(r["load_kg"]), "orientation": r["orientation"], "index": i,
                         "ours": float(r[i]), "paper": float(paper), "error_percent": 100.0 * error,
                         "within": bool(abs(error) <= tol)})
    h = table[table["orientation"] == "horizontal"].set_index("load_kg")
    if not {0.0, 10.0} <= set(h.index):
        raise ParameterError("table must hold the 0 kg and 10 kg horizontal cases for the IAE ratio; "
                             f"it has {sorted(zip(table['load_kg'], table['orientation']))}")
    worst = table.loc[table["iae_mm_s"].idxmax()]
    return TargetCheck(
        cases=pd.DataFrame(rows),
        horizontal_ratio=float(h.loc[10.0, "iae_mm_s"] / h.loc[0.0, "iae_mm_s"]),
        paper_horizontal_ratio=float(h.loc[10.0, "paper_iae_mm_s"] / h.loc[0.0, "paper_iae_mm_s"]),
        worst_case=(float(worst["load_kg"]), str(worst["orientation"])),
        tolerance=tol, ratio_minimum=ratio_min,
    )


def _as_names_from(values, name: str, allowed) -> tuple[str, ...]:
    items = (values,) if isinstance(values, str) else tuple(values)
    if not items:
        raise ParameterError(f"{name} must name at least one of {', '.join(allowed)}; got none")
    for item in items:
        v.choice(item, name, allowed)
    if len(set(items)) != len(items):
        raise ParameterError(f"{name} must not repeat; got {list(items)}")
    return items


def _step_table(gains, params: RigParameters, cases, step_mm, duration_s, valve_mode) -> dict:
    """Single-step indices of every case: one run_load_cases call per mounting."""
    out = {}
    for orientation in dict.fromkeys(o for _, o in cases):
        loads = [load for load, o in cases if o == orientation]
        result = run_load_cases(gains, rig=params, loads_kg=loads, orientations=[orientation],
                                step_mm=step_mm, single_duration_s=duration_s,
                                profiles=("single-step",), valve_mode=valve_mode)
        for row in result.table.to_dict(orient="records"):
            out[(float(row["load_kg"]), row["orientation"])] = row
    return out
