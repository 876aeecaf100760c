"""Step-response metrics: overshoot, rise and settling time, ess, IAE, ISE, effort.

Every function measures with one :class:`MetricOptions` object (``options=``,
default :data:`DEFAULT_METRIC_OPTIONS`, the project's one set of definitions),
and :func:`format_metric` prints a figure rounded to what it means with the
definition it used, so a run shows the same figure in every place.

Definitions (rise and settling follow ``control.step_info`` of python-control
0.10.2, which follows MATLAB's ``stepinfo``), for a step from ``y_initial`` to
``r_final`` of size ``Δ = r_final − y_initial`` and the normalised response
``z = (y − y_initial) / Δ``:

overshoot_percent
    ``max(0, max(z) − 1) · 100`` (step_info's ``Overshoot``).
rise_time_s
    Time from the first sample with ``z ≥ lo`` to the first sample with
    ``z ≥ hi``, ``(lo, hi) = options.rise_limits`` (10–90 % by default). With
    ``method="sample"`` (default) these are sample times, exactly as step_info;
    with ``method="interpolate"`` the crossing instants are linearly
    interpolated between samples.
settling_time_s
    Time, from the step instant ``time_s[0]``, of the first sample after the
    last sample with ``|z − 1| ≥ options.settling_threshold`` (step_info's
    ``SettlingTime`` is the same sample, as an absolute time). With
    ``method="interpolate"`` the last exit from the band is interpolated.
    NaN when the response has not settled by its last sample.
steady_state_error_percent
    ``|r_final − mean(y over the last ss_window samples)| / |Δ| · 100``
    (the window is 10 samples, i.e. 0.1 s at Ts = 0.01 s, by default; all
    samples if the run is shorter).
iae_mm_s, ise
    ``∫|r − y| dt`` (mm·s) and ``∫(r − y)² dt`` (mm²·s), by the left rectangle
    rule (default, ``integration="rectangle"``: ``Ts·Σ|e_k|``, the
    discrete-time accumulator the paper's Simulink model computes) or the
    trapezoid rule over the samples (``integration="trapezoid"``).
control_effort
    ``Σ|u_k|·Ts`` (PWM counts · s): the input is held between samples
    (zero-order hold), so the rectangle rule is exact for it.
peak_abs_u
    ``max |u_k|`` (PWM counts).
u_sign_changes_settled
    Chatter after settling: the number of samples k after the settling
    sample (the first sample of the final stay in the settling band, the one
    ``settling_time_s`` names) with ``u_k · u_{k-1} < 0``; NaN when not settled
    or no input was given.
u_rms_settled_pwm
    ``sqrt(mean(u_k²))`` over the same samples (PWM counts): what the valves
    still do once the rod is on target.

The metrics are vectorised: :func:`batch_step_metrics` evaluates many
responses (rows of a 2-D array) at once, as the tuning grid needs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pandas as pd

from pneusid import _validate as v
from pneusid.errors import ParameterError, PneusidError

__all__ = [
    "MetricOptions",
    "DEFAULT_METRIC_OPTIONS",
    "METRIC_UNITS",
    "METRIC_DECIMALS",
    "StepMetrics",
    "step_metrics",
    "batch_step_metrics",
    "run_step_metrics",
    "multistep_metrics",
    "find_steps",
    "round_metric",
    "format_metric",
    "reached_setpoint",
]

_METHODS = ("sample", "interpolate")
_INTEGRATIONS = ("trapezoid", "rectangle")
_SS_WINDOW = 10  # default steady-state window: 10 samples = 0.1 s at Ts = 0.01 s


@dataclass(frozen=True)
class MetricOptions:
    """The definitions behind every printed step metric, as one frozen object.

    The command line, the tuning grid, the load cases, the paper reproduction
    and the report all measure with :data:`DEFAULT_METRIC_OPTIONS` unless told
    otherwise, so one run shows the same figure everywhere; :meth:`describe`
    is the text that goes beside a printed figure.

    Attributes
    ----------
    rise_limits : (float, float)
        Fractions of the step between which the rise time is measured
        (10-90 %, as ``control.step_info``).
    settling_threshold : float
        Half-width of the settling band as a fraction of the step (2 %).
    method : {"sample", "interpolate"}
        Crossing instants at samples (``control.step_info``) or interpolated.
    integration : {"rectangle", "trapezoid"}
        Quadrature of IAE and ISE. The default "rectangle" is ``Ts·Σ|e_k|``,
        the discrete accumulator the paper's Simulink model computes (our
        Table 1 IAE 38.85 against its 38.92 with it).
    ss_window : int
        Final samples averaged for the steady-state error (10 = 0.1 s at
        Ts = 0.01 s; fewer if the run is shorter).

    Examples
    --------
    >>> DEFAULT_METRIC_OPTIONS.describe()
    'rise 10-90 % (at samples), settling band ±2 %, IAE = Ts·Σ|e| (rectangle rule), ess = mean of the last 10 samples'
    """

    rise_limits: tuple[float, float] = (0.1, 0.9)
    settling_threshold: float = 0.02
    method: str = "sample"
    integration: str = "rectangle"
    ss_window: int = _SS_WINDOW

    def __post_init__(self) -> None:
        lo, hi = (v.real(x, "rise_limits", minimum=0.0, maximum=1.0) for x in self.rise_limits)
        if not lo < hi:
            raise ParameterError(f"rise_limits must satisfy lo < hi; got {self.rise_limits!r}")
        object.__setattr__(self, "rise_limits", (lo, hi))
        object.__setattr__(self, "settling_threshold", v.real(
            self.settling_threshold, "settling_threshold", minimum=0.0, maximum=1.0,
            include_minimum=False, include_maximum=False))
        v.choice(self.method, "method", _METHODS)
        v.choice(self.integration, "integration", _INTEGRATIONS)
        object.__setattr__(self, "ss_window", v.integer(self.ss_window, "ss_window", minimum=1))

    def describe(self) -> str:
        """One line naming every definition, for beside a printed figure."""
        lo, hi = (round(100 * x) for x in self.rise_limits)
        at = "at samples" if self.method == "sample" else "interpolated"
        iae = "Ts·Σ|e| (rectangle rule)" if self.integration == "rectangle" else "∫|e|dt (trapezoid rule)"
        return (f"rise {lo}-{hi} % ({at}), settling band ±{100 * self.settling_threshold:g} %, "
                f"IAE = {iae}, ess = mean of the last {self.ss_window} samples")

    def as_dict(self) -> dict:
        """Plain dict (JSON-ready: the rise limits as a list)."""
        d = dataclasses.asdict(self)
        d["rise_limits"] = list(self.rise_limits)
        return d

    def definition(self, metric: str) -> str:
        """The short definition of one :class:`StepMetrics` field, for beside its figure.

        Examples
        --------
        >>> DEFAULT_METRIC_OPTIONS.definition("iae_mm_s")
        'Ts·Σ|e|, rectangle rule'
        >>> MetricOptions(rise_limits=(0.05, 0.95)).definition("rise_time_s")
        '5-95 % of the step, at samples'
        """
        at = "at samples" if self.method == "sample" else "interpolated"
        rect = self.integration == "rectangle"
        lo, hi = (f"{100 * x:g}" for x in self.rise_limits)
        texts = {
            "overshoot_percent": "peak beyond the setpoint, % of the step",
            "rise_time_s": f"{lo}-{hi} % of the step, {at}",
            "settling_time_s": f"±{100 * self.settling_threshold:g} % band, {at}",
            "steady_state_error_percent": f"mean of the last {self.ss_window} samples, % of the step",
            "iae_mm_s": "Ts·Σ|e|, rectangle rule" if rect else "∫|e|dt, trapezoid rule",
            "ise": "Ts·Σe², rectangle rule" if rect else "∫e²dt, trapezoid rule",
            "control_effort": "Ts·Σ|u|",
            "peak_abs_u": "max |u|",
            "u_sign_changes_settled": f"sign changes of u after settling in the ±{100 * self.settling_threshold:g} % band",
            "u_rms_settled_pwm": f"RMS of u after settling in the ±{100 * self.settling_threshold:g} % band",
        }
        if metric not in texts:
            raise ParameterError(f"metric must be one of {', '.join(texts)}; got {metric!r}")
        return texts[metric]


#: The project's one set of metric definitions (see :class:`MetricOptions`).
DEFAULT_METRIC_OPTIONS = MetricOptions()

#: Unit of each :class:`StepMetrics` field.
METRIC_UNITS = {
    "overshoot_percent": "%", "rise_time_s": "s", "settling_time_s": "s",
    "steady_state_error_percent": "%", "iae_mm_s": "mm·s", "ise": "mm²·s",
    "control_effort": "PWM·s", "peak_abs_u": "PWM counts",
    "u_sign_changes_settled": "sign changes", "u_rms_settled_pwm": "PWM counts",
}

#: Decimals each figure is printed with: what the number means, not what the
#: float holds (percentages to 0.01 %, times to 0.01 s -- one sample at the
#: paper's Ts --, IAE to 0.1 mm·s), so no ``5.31e-12 %`` overshoot is printed.
METRIC_DECIMALS = {
    "overshoot_percent": 2, "rise_time_s": 2, "settling_time_s": 2,
    "steady_state_error_percent": 2, "iae_mm_s": 1, "ise": 0,
    "control_effort": 1, "peak_abs_u": 1,
    "u_sign_changes_settled": 0, "u_rms_settled_pwm": 1,
}

# What a NaN figure means, in words.
_NAN_TEXT = {"rise_time_s": "not reached", "settling_time_s": "not settled",
             "control_effort": "no input", "peak_abs_u": "no input",
             "u_sign_changes_settled": "not settled", "u_rms_settled_pwm": "not settled"}

def _check_options(value, name: str = "options") -> MetricOptions:
    # One way to give the definitions: a MetricOptions (no dicts, no loose keywords).
    return v.instance(value, name, MetricOptions)


def round_metric(metric: str, value: float) -> float:
    """`value` rounded to :data:`METRIC_DECIMALS` of `metric` (never ``-0.0``); NaN stays NaN.

    >>> round_metric("overshoot_percent", 5.31e-12), round_metric("iae_mm_s", 153.96)
    (0.0, 154.0)
    """
    return round(float(value), METRIC_DECIMALS[metric]) + 0.0


def reached_setpoint(rise_time_s, settling_time_s):
    """Whether a step run got the rod there: it rose through the step and settled in the
    band (both times finite), the one definition ``pneusid simulate``'s "NOT REACHED" and
    the design's load-case verdict (:mod:`pneusid.fitness`) use. Floats or arrays.

    Examples
    --------
    >>> reached_setpoint(0.4, 1.2), reached_setpoint(0.4, float("nan"))
    (True, False)
    """
    out = np.isfinite(np.asarray(rise_time_s, dtype=float)) & np.isfinite(np.asarray(settling_time_s, dtype=float))
    return bool(out) if out.ndim == 0 else out


def format_metric(metric: str, value: float, *, options: MetricOptions = DEFAULT_METRIC_OPTIONS,
                  definition: bool = True) -> str:
    """One figure as printed everywhere: rounded, with its unit and (by default) its definition.

    Parameters
    ----------
    metric : str
        A :class:`StepMetrics` field.
    value : float
    options : MetricOptions, keyword-only
        The definitions the figure was computed with.
    definition : bool, keyword-only
        Append ``(definition)``.

    Examples
    --------
    >>> format_metric("iae_mm_s", 153.96)
    '154.0 mm·s (Ts·Σ|e|, rectangle rule)'
    >>> format_metric("settling_time_s", float("nan"), definition=False)
    'not settled'
    """
    if metric not in METRIC_DECIMALS:
        raise ParameterError(f"metric must be one of {', '.join(METRIC_DECIMALS)}; got {metric!r}")
    v = float(value)
    text = (_NAN_TEXT.get(metric, "n/a") if v != v
            else f"{round_metric(metric, v):.{METRIC_DECIMALS[metric]}f} {METRIC_UNITS[metric]}")
    return f"{text} ({options.definition(metric)})" if definition else text


@dataclass(frozen=True)
class StepMetrics:
    """Performance indices of one step response (floats) or of a batch (arrays).

    Attributes
    ----------
    overshoot_percent : float or ndarray
        Peak overshoot in percent of the step size (0 when none).
    rise_time_s : float or ndarray
        Rise time between the two `rise_limits` (s); NaN if never reached.
    settling_time_s : float or ndarray
        Settling time from the step instant (s); NaN if not settled.
    steady_state_error_percent : float or ndarray
        Final error in percent of the step size.
    iae_mm_s : float or ndarray
        Integral of the absolute error (mm·s).
    ise : float or ndarray
        Integral of the squared error (mm²·s).
    control_effort : float or ndarray
        ``Σ|u|·Ts`` (PWM counts·s); NaN when no input was given.
    peak_abs_u : float or ndarray
        ``max|u|`` (PWM counts); NaN when no input was given.
    u_sign_changes_settled : float or ndarray
        Sign changes of u after settling (chatter); NaN when not settled or no input.
    u_rms_settled_pwm : float or ndarray
        RMS of u after settling (PWM counts); NaN when not settled or no input.
    """

    overshoot_percent: float | np.ndarray
    rise_time_s: float | np.ndarray
    settling_time_s: float | np.ndarray
    steady_state_error_percent: float | np.ndarray
    iae_mm_s: float | np.ndarray
    ise: float | np.ndarray
    control_effort: float | np.ndarray
    peak_abs_u: float | np.ndarray
    u_sign_changes_settled: float | np.ndarray
    u_rms_settled_pwm: float | np.ndarray

    def as_dict(self) -> dict:
        """The fields as a plain ``dict`` (e.g. for a DataFrame row or JSON)."""
        return dataclasses.asdict(self)


# --------------------------------------------------------------------------- checks
def _as_time(time_s) -> np.ndarray:
    t = np.asarray(time_s, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise PneusidError(f"time_s must be a 1-D array of at least 2 samples; got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise PneusidError("time_s must be finite; it contains NaN or inf")
    if np.any(np.diff(t) <= 0):
        row = int(np.argmax(np.diff(t) <= 0)) + 1
        raise PneusidError(f"time_s must be strictly increasing; sample {row} is not")
    return t


def _as_responses(name: str, y, n_samples: int, *, allow_1d: bool = True) -> np.ndarray:
    arr = np.asarray(y, dtype=float)
    if arr.ndim == 1 and allow_1d:
        arr = arr[np.newaxis, :]
    if arr.ndim != 2 or arr.shape[1] != n_samples:
        raise PneusidError(
            f"{name} must have shape (n_responses, {n_samples}) matching time_s; got {np.shape(y)}"
        )
    if not np.all(np.isfinite(arr)):
        raise PneusidError(f"{name} must be finite; it contains NaN or inf")
    return arr


def _as_per_response(name: str, value, n_responses: int) -> np.ndarray:
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n_responses,))
    except (ValueError, TypeError):
        arr = None
    if arr is None or not np.all(np.isfinite(arr)):
        raise PneusidError(
            f"{name} must be a finite scalar or {n_responses} values (one per response); got {value!r}"
        )
    return arr


# --------------------------------------------------------------------------- helpers
# numpy's pairwise summation (PW_BLOCKSIZE 128, eight accumulators per block), the order in
# which np.sum adds a contiguous row: written out so that the compiled sweep's sums are those
# of np.sum bit for bit (a plain running sum drifts by ~1e-13 over 1800 samples, enough to turn
# an exact figure such as 500.0 mm·s into 500.0000000000001).
_PW_BLOCK = 128


def _block_sum(a, lo, n):
    """Sum of ``a[lo:lo + n]``, n ≤ 128, in numpy's order (eight interleaved accumulators)."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


def _pairwise_sum(a, n):
    """``np.sum(a[:n])`` bit for bit: numpy's recursive halving, with an explicit stack.

    Examples
    --------
    >>> x = np.random.default_rng(0).normal(size=1799) * 1e3
    >>> bool(_pairwise_sum(x, x.size) == np.sum(x))
    True
    """
    depth = 64  # halving 2**63 samples to blocks of 128 takes 57 levels
    lo_s, n_s, stage = np.zeros(depth, np.int64), np.zeros(depth, np.int64), np.zeros(depth, np.int64)
    left = np.zeros(depth)
    sp, ret = 0, 0.0
    n_s[0] = n
    while sp >= 0:
        lo, k = lo_s[sp], n_s[sp]
        if k <= _PW_BLOCK:
            ret = _block_sum(a, lo, k)
            sp -= 1
            continue
        half = k // 2
        half -= half % 8
        if stage[sp] == 0:  # the first half
            stage[sp] = 1
            sp += 1
            lo_s[sp], n_s[sp], stage[sp] = lo, half, 0
        elif stage[sp] == 1:  # the first half's sum is in; the second half
            left[sp] = ret
            stage[sp] = 2
            sp += 1
            lo_s[sp], n_s[sp], stage[sp] = lo + half, k - half, 0
        else:
            ret = left[sp] + ret
            sp -= 1
    return ret


def _row_passes(t, Y, y0, step, R, U, lo, hi, thr, rectangle, index_out, value_out) -> None:
    """Every per-sample pass of the step metrics, one row (response) at a time.

    The kernel of :func:`batch_step_metrics`, compiled by numba (:func:`_compiled_row_passes`);
    it runs as plain Python too, to the same bits. One sweep of a row reads each sample once
    (with ``z = (y - y_initial) / Δ`` formed as the module docstring defines it) where the
    numpy form made some twenty passes over the whole (responses, samples) array. The sums
    are numpy's pairwise sums of the row's terms (:func:`_pairwise_sum`), so a row's figures
    are those of ``np.sum`` and do not depend on the batch it is measured in.

    Parameters
    ----------
    t : ndarray, shape (n,)
    Y : ndarray, shape (m, n)
    y0, step : ndarray, shape (m,)
        ``y_initial`` and ``Δ = r_final - y_initial`` per row.
    R : ndarray, shape (1 or m, 1 or n)
        Setpoint signal of the error integrals.
    U : ndarray, shape (m, n) or (0, 0)
        Input; empty when none was given.
    lo, hi, thr : float
        Rise limits and settling half-band.
    rectangle : bool
        Whether to form the IAE and ISE by the rectangle rule (else they are left 0).
    index_out : ndarray of int, shape (m, 3)
        Filled with the first sample with z ≥ lo, the first with z ≥ hi (-1 when none) and the
        last sample with ``|z - 1| ≥ thr`` (-1 when none).
    value_out : ndarray, shape (m, 7)
        Filled with max z, ``Σ_{k<n-1} |e_k|·dt_k + |e_{n-1}|·dt_{n-1}``, the same of ``e_k²``
        (``dt_k = t[k+1] - t[k]``, ``dt_{n-1} = t[-1] - t[-2]``), ``Σ|u_k|·dt_k``,
        ``max|u_k|``, the number of k ≥ s + 1 with ``u_k u_{k-1} < 0`` and ``Σ_{k≥s} u_k²``
        (s the settling sample, the one after the last outside the band).
    """
    m, n = Y.shape
    dt = np.empty(n)  # dt_k = t[k+1] - t[k], the last held for t[-1] - t[-2]
    for k in range(n - 1):
        dt[k] = t[k + 1] - t[k]
    dt[n - 1] = t[n - 1] - t[n - 2]
    abs_terms, sq_terms = np.empty(n), np.empty(n)
    r_rows, r_cols = R.shape[0] > 1, R.shape[1] > 1
    # simple loops, one quantity each: the compiler vectorises them (the same operations in
    # the same order, so the same bits as one loop doing everything)
    for i in range(m):
        y0_i, step_i = y0[i], step[i]
        ri = i if r_rows else 0
        z_max = -np.inf
        i_lo, i_hi, last_out = -1, -1, -1
        for k in range(n):
            z = (Y[i, k] - y0_i) / step_i
            if z > z_max:
                z_max = z
            if abs(z - 1.0) >= thr:
                last_out = k
        for k in range(n):
            if (Y[i, k] - y0_i) / step_i >= lo:
                i_lo = k
                break
        for k in range(n):
            if (Y[i, k] - y0_i) / step_i >= hi:
                i_hi = k
                break
        index_out[i, 0], index_out[i, 1], index_out[i, 2] = i_lo, i_hi, last_out
        value_out[i, 0] = z_max
        if rectangle:
            for k in range(n):
                e = R[ri, k if r_cols else 0] - Y[i, k]
                abs_terms[k] = abs(e) * dt[k]
                sq_terms[k] = e * e * dt[k]
            value_out[i, 1] = _pairwise_sum(abs_terms, n - 1) + abs_terms[n - 1]
            value_out[i, 2] = _pairwise_sum(sq_terms, n - 1) + sq_terms[n - 1]
        if U.shape[0] > 0:
            settled = last_out + 1
            peak, flips = 0.0, 0.0
            for k in range(n):
                abs_terms[k] = abs(U[i, k]) * dt[k]
            for k in range(n):
                peak = max(peak, abs(U[i, k]))
            for k in range(n):
                sq_terms[k] = 0.0
            for k in range(settled, n):
                sq_terms[k] = U[i, k] * U[i, k]
            for k in range(settled + 1, n):
                if U[i, k] * U[i, k - 1] < 0:
                    flips += 1.0
            value_out[i, 3] = _pairwise_sum(abs_terms, n)
            value_out[i, 4], value_out[i, 5] = peak, flips
            value_out[i, 6] = _pairwise_sum(sq_terms, n)


@lru_cache(maxsize=1)
def _compiled_row_passes():
    """:func:`_row_passes` compiled by numba (once per process, cached on disk).

    The summation helpers it calls are registered as compilable where they are (numba's
    ``register_jitable``); they and the kernel are all in this module, which keys numba's
    disk cache, so an edit of any recompiles. numba is imported here, not with the module, so that a command that
    measures no step loads no compiler.
    """
    # numba: its compiler loaded when the kernel is first built (docstring)
    import numba
    from numba.extending import register_jitable

    for fn in (_block_sum, _pairwise_sum):
        register_jitable(fn)
    return numba.njit(cache=True)(_row_passes)


def _crossing_time(t, Y, y0, step, idx, found, level, interpolate):
    # idx: the first sample at or above `level` (0 where none is found)
    t_cross = np.where(found, t[idx], np.nan)
    if interpolate:
        rows = np.arange(Y.shape[0])
        prev = np.maximum(idx - 1, 0)
        z0, z1 = (Y[rows, prev] - y0) / step, (Y[rows, idx] - y0) / step
        frac = np.where((idx > 0) & (z1 != z0), (level - z0) / np.where(z1 != z0, z1 - z0, 1.0), 0.0)
        t_cross = np.where(found & (idx > 0), t[prev] + frac * (t[idx] - t[prev]), t_cross)
    return t_cross


# --------------------------------------------------------------------------- API
def batch_step_metrics(
    time_s,
    y,
    *,
    r_final,
    y_initial=0.0,
    u=None,
    r=None,
    options: MetricOptions = DEFAULT_METRIC_OPTIONS,
) -> StepMetrics:
    """Step metrics of many responses at once (one per row).

    Parameters
    ----------
    time_s : array_like, shape (n_samples,)
        Sample times (s), strictly increasing; the step happens at ``time_s[0]``.
    y : array_like, shape (n_responses, n_samples)
        Responses (mm).
    r_final : float or array_like, shape (n_responses,)
        Setpoint after the step (mm).
    y_initial : float or array_like, shape (n_responses,), keyword-only
        Output before the step (mm); the step size is ``r_final − y_initial``.
    u : array_like, shape (n_responses, n_samples), optional
        Control input (PWM counts) for `control_effort` and `peak_abs_u`.
    r : array_like, shape (n_samples,) or (n_responses, n_samples), optional
        Setpoint signal for the error integrals; default the constant `r_final`.
    options : MetricOptions, keyword-only
        The definitions (rise band, settling band, crossing method, IAE rule,
        steady-state window); default :data:`DEFAULT_METRIC_OPTIONS`. The
        steady-state window shrinks to the run when the run is shorter.

    Returns
    -------
    StepMetrics
        Each field an ndarray of shape (n_responses,).

    Raises
    ------
    PneusidError
        On shapes that do not match, non-finite data, a zero step, or options
        out of range.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 5, 0.01)
    >>> y = np.vstack([100 * (1 - np.exp(-t / tau)) for tau in (0.2, 0.5)])
    >>> m = batch_step_metrics(t, y, r_final=100.0)
    >>> np.round(m.rise_time_s, 2)
    array([0.44, 1.1 ])
    """
    opts = _check_options(options)
    t = _as_time(time_s)
    n = t.size
    Y = _as_responses("y", y, n)
    m = Y.shape[0]
    (lo, hi), thr = opts.rise_limits, opts.settling_threshold
    ss_window = min(opts.ss_window, n)
    rf = _as_per_response("r_final", r_final, m)
    y0 = _as_per_response("y_initial", y_initial, m)
    step = rf - y0
    if np.any(step == 0):
        raise PneusidError("r_final equals y_initial: a step of size 0 has no step metrics")
    interpolate = opts.method == "interpolate"
    if r is None:
        R = rf[:, None]
    else:
        R = np.asarray(r, dtype=float)
        if R.ndim == 1:
            R = R[np.newaxis, :]
        if R.shape[-1] != n or R.shape[0] not in (1, m) or not np.all(np.isfinite(R)):
            raise PneusidError(f"r must be finite with shape ({n},) or ({m}, {n}); got {np.shape(r)}")
    if u is None:
        U = np.empty((0, 0))
    else:
        U = _as_responses("u", u, n)
        if U.shape[0] != m:
            raise PneusidError(f"u must have {m} rows like y; got {U.shape[0]}")
    rectangle = opts.integration == "rectangle"
    # one sweep per row of z = (y - y_initial) / Δ, the error and the input (_row_passes)
    index, value = np.empty((m, 3), dtype=np.int64), np.zeros((m, 7))
    _compiled_row_passes()(t, Y, y0, step, np.ascontiguousarray(R), U, lo, hi, thr, rectangle, index, value)

    overshoot = np.maximum(value[:, 0] - 1.0, 0.0) * 100.0

    f_lo, f_hi = index[:, 0] >= 0, index[:, 1] >= 0
    i_lo, i_hi = np.where(f_lo, index[:, 0], 0), np.where(f_hi, index[:, 1], 0)
    rise = (_crossing_time(t, Y, y0, step, i_hi, f_hi, hi, interpolate)
            - _crossing_time(t, Y, y0, step, i_lo, f_lo, lo, interpolate))

    # Settling: the sample after the last one outside the band (step_info).
    any_out = index[:, 2] >= 0
    last_out = np.where(any_out, index[:, 2], n - 1)
    settled_idx = np.where(any_out, last_out + 1, 0)
    ok = settled_idx < n
    rows = np.arange(m)
    t_settle = np.where(ok, t[np.minimum(settled_idx, n - 1)], np.nan)
    if interpolate:
        # Interpolate the last exit between the last outside and the first inside sample.
        j0, j1 = np.minimum(last_out, n - 1), np.minimum(last_out + 1, n - 1)
        d0 = np.abs((Y[rows, j0] - y0) / step - 1.0) - thr
        d1 = np.abs((Y[rows, j1] - y0) / step - 1.0) - thr
        frac = np.where(d0 != d1, d0 / np.where(d0 != d1, d0 - d1, 1.0), 0.0)
        t_interp = t[j0] + np.clip(frac, 0.0, 1.0) * (t[j1] - t[j0])
        t_settle = np.where(any_out & ok, t_interp, t_settle)
    settling = t_settle - t[0]

    ess = np.abs(rf - Y[:, -ss_window:].mean(axis=1)) / np.abs(step) * 100.0

    if rectangle:  # Ts·Σ|e_k| and Ts·Σe_k², summed in the row sweep
        iae, ise = value[:, 1], value[:, 2]
    else:
        e = R - Y
        iae, ise = np.trapezoid(np.abs(e), t, axis=1), np.trapezoid(e * e, t, axis=1)

    if u is None:
        effort = np.full(m, np.nan)
        peak_u = np.full(m, np.nan)
        chatter = np.full(m, np.nan)
        rms_settled = np.full(m, np.nan)
    else:
        # the input is held between samples: Σ|u_k|·dt_k with dt_{n-1} = t[-1] - t[-2] (row sweep)
        effort, peak_u = value[:, 3], value[:, 4]
        # chatter once settled: the samples from settled_idx on
        count = np.maximum(n - settled_idx, 1)
        chatter = np.where(ok, value[:, 5], np.nan)
        rms_settled = np.where(ok, np.sqrt(value[:, 6] / count), np.nan)

    return StepMetrics(
        overshoot_percent=overshoot,
        rise_time_s=rise,
        settling_time_s=settling,
        steady_state_error_percent=ess,
        iae_mm_s=iae,
        ise=ise,
        control_effort=effort,
        peak_abs_u=peak_u,
        u_sign_changes_settled=chatter,
        u_rms_settled_pwm=rms_settled,
    )


def step_metrics(
    time_s,
    y,
    *,
    r_final,
    y_initial=0.0,
    u=None,
    r=None,
    options: MetricOptions = DEFAULT_METRIC_OPTIONS,
) -> StepMetrics:
    """Step metrics of one response (definitions in the module docstring).

    Parameters
    ----------
    time_s : array_like, shape (n_samples,)
        Sample times (s); the step happens at ``time_s[0]``.
    y : array_like, shape (n_samples,)
        Response (mm).
    r_final : float
        Setpoint after the step (mm).
    y_initial, options : keyword-only
        As in :func:`batch_step_metrics`.
    u : array_like, shape (n_samples,), optional
        Control input (PWM counts).
    r : array_like, shape (n_samples,), optional
        Setpoint signal for IAE/ISE; default the constant `r_final`.

    Returns
    -------
    StepMetrics
        Fields are Python floats.

    Raises
    ------
    PneusidError
        As :func:`batch_step_metrics`; also if `y` is not 1-D.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 5, 0.01)
    >>> m = step_metrics(t, 100 * (1 - np.exp(-t / 0.2)), r_final=100.0)
    >>> round(m.rise_time_s, 2), m.overshoot_percent
    (0.44, 0.0)
    """
    if np.ndim(y) != 1:
        raise PneusidError(f"y must be 1-D for step_metrics (use batch_step_metrics); got shape {np.shape(y)}")
    if u is not None and np.ndim(u) != 1:
        raise PneusidError(f"u must be 1-D like y; got shape {np.shape(u)}")
    batch = batch_step_metrics(time_s, y, r_final=r_final, y_initial=y_initial, u=u, r=r, options=options)
    return StepMetrics(**{k: float(v[0]) for k, v in batch.as_dict().items()})


def run_step_metrics(log, *, options: MetricOptions = DEFAULT_METRIC_OPTIONS) -> StepMetrics:
    """Step metrics of a single-step closed-loop run, as every pneusid figure of one is measured.

    The step goes from the first measured position ``position_mm[0]`` to the
    final setpoint ``setpoint_mm[-1]``, with time from the first sample; the
    input is ``u_pwm``. ``pneusid simulate``, the load cases and the report all
    measure a run through this function, so one run shows one figure.

    Parameters
    ----------
    log : pneusid.logs.RunLog
        A run with a ``setpoint_mm`` column (e.g. from
        :func:`pneusid.simulate.closed_loop`).
    options : MetricOptions, keyword-only

    Returns
    -------
    StepMetrics

    Raises
    ------
    PneusidError
        The log has no setpoint column, or the metrics refuse the data.

    Examples
    --------
    >>> import control
    >>> from pneusid.observer import design_observer
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.controllers import PFCOController
    >>> from pneusid.simulate import LinearPlant, closed_loop, single_step
    >>> G = control.tf([0, 0.5], [1, -0.5], 0.01)
    >>> d = design_pfc(G, lam=0.8, n1=1)
    >>> log = closed_loop(PFCOController(d, design_observer(d.A, d.C, [0.1])), LinearPlant(G),
    ...                   single_step(50.0, duration_s=1.0))
    >>> m = run_step_metrics(log)  # the step from position_mm[0] to setpoint_mm[-1]
    >>> m.iae_mm_s == step_metrics(log.time_s, log.position_mm, r_final=50.0, u=log.u_pwm).iae_mm_s
    True
    """
    r = log.setpoint_mm
    if r is None:
        raise PneusidError(f"{getattr(log, 'path', 'the run')}: no setpoint_mm column; a closed-loop run needs one")
    y = log.position_mm
    return step_metrics(log.time_s, y, r_final=float(r[-1]), y_initial=float(y[0]), u=log.u_pwm,
                        options=options)


def find_steps(r) -> np.ndarray:
    """Indices where a setpoint signal changes value (index 0 always included).

    Parameters
    ----------
    r : array_like, shape (n_samples,)
        Setpoint (mm).

    Returns
    -------
    ndarray of int
        Start index of each constant segment.

    Examples
    --------
    >>> find_steps([0, 0, 5, 5, 5, 2])
    array([0, 2, 5])
    """
    r = np.asarray(r, dtype=float)
    if r.ndim != 1 or r.size == 0:
        raise PneusidError(f"r must be a non-empty 1-D array; got shape {r.shape}")
    return np.concatenate([[0], np.flatnonzero(np.diff(r) != 0) + 1])


def multistep_metrics(time_s, y, r, *, u=None, options: MetricOptions = DEFAULT_METRIC_OPTIONS) -> pd.DataFrame:
    """Per-step metrics of a multi-step run, one row per setpoint step.

    A step starts at each sample where `r` changes value (and at sample 0 when
    ``r[0]`` differs from ``y[0]``); it runs until the next step. Each step is
    measured from the output at its first sample (``y_initial = y[start]``) to
    the new setpoint, with time counted from the step instant.

    Parameters
    ----------
    time_s : array_like, shape (n_samples,)
        Sample times (s).
    y : array_like, shape (n_samples,)
        Output (mm).
    r : array_like, shape (n_samples,)
        Setpoint (mm).
    u : array_like, shape (n_samples,), optional
        Control input (PWM counts).
    options : MetricOptions, keyword-only
        The definitions; the steady-state window shrinks to a shorter step.

    Returns
    -------
    pandas.DataFrame
        Columns ``step, start_time_s, end_time_s, r_from_mm, r_to_mm`` and the
        :class:`StepMetrics` fields.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 4, 0.01)
    >>> r = np.where(t < 2, 50.0, 20.0)
    >>> y = np.where(t < 2, 50 * (1 - np.exp(-t / 0.1)), 20 + 30 * np.exp(-(t - 2) / 0.1))
    >>> multistep_metrics(t, y, r)[["r_from_mm", "r_to_mm"]].to_numpy().tolist()
    [[0.0, 50.0], [50.0, 20.0]]
    """
    t = _as_time(time_s)
    y = _as_responses("y", y, t.size)[0] if np.ndim(y) == 1 else None
    if y is None:
        raise PneusidError(f"y must be 1-D; got shape {np.shape(y)}")
    r = _as_responses("r", r, t.size)[0] if np.ndim(r) == 1 else None
    if r is None:
        raise PneusidError("r must be 1-D like time_s")
    if u is not None:
        u = _as_responses("u", u, t.size)[0]
    starts = find_steps(r)
    if r[0] == y[0]:
        starts = starts[1:]
    ends = np.append(starts[1:], t.size)
    rows = []
    for k, (i0, i1) in enumerate(zip(starts, ends)):  # a few steps: a loop is fine
        if i1 - i0 < 2:
            raise PneusidError(f"the step at sample {i0} lasts a single sample; steps need at least 2")
        r_from = r[i0 - 1] if i0 > 0 else y[0]
        m = step_metrics(
            t[i0:i1], y[i0:i1], r_final=r[i0], y_initial=y[i0],
            u=None if u is None else u[i0:i1], r=r[i0:i1], options=_check_options(options),
        )
        rows.append({"step": k, "start_time_s": t[i0], "end_time_s": t[i1 - 1],
                     "r_from_mm": float(r_from), "r_to_mm": float(r[i0]), **m.as_dict()})
    columns = ["step", "start_time_s", "end_time_s", "r_from_mm", "r_to_mm",
               *[f.name for f in dataclasses.fields(StepMetrics)]]
    return pd.DataFrame(rows, columns=columns)
