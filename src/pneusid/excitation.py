"""Excitation signals for identifying the rig, and the 8-bit PWM valve drive.

The paper (Osman et al. 2015, section 2, fig. 3) identifies the rig with a
*continuous step* signal at the levels +255, 0 and -255 PWM counts (one valve
fully open, both closed, the other fully open). Extension is slower than
retraction, so positive runs are made longer than negative ones; the design
keeps the rod off both end stops, which a PRBS would not. Each command goes
through the appendix comparator (u -> valve A / valve B duty) and an 8-bit PWM
whose sawtooth carrier turns a duty into on/off valve states.

- :func:`continuous_step` designs the signal, shortening or reversing runs so
  the *predicted* rod position stays inside the stroke with a margin.
- :func:`prbs` gives a PRBS of the same length for comparison, and
  :func:`predicted_position` shows where each signal would drive the rod.
- :func:`comparator` and :func:`pwm_states` are the valve drive.
- :class:`StrokeGuard` and :class:`GuardedPlayer` play a plan sample by
  sample with the stroke guard in the loop, as the target does (the C header
  of :func:`pneusid.codegen.excitation_header` follows them bit for bit), and
  :func:`run_guarded` runs that against any plant (the twin, a DAQ adapter).

An open-loop plan is a prediction: played as a DAQ plays a file, the rod
integrates every error of the predicted speeds and drifts onto an end stop.
The guard closes the loop on the one thing that matters for safety -- as
relay-feedback identification does (Astrom & Hagglund 1984), it switches the
command to full amplitude *toward the middle* whenever the measured position
leaves a band inside the stroke, until the rod is back inside by a hysteresis;
between, the plan plays unchanged. So no plan reaches a stop, whatever the
plant does, and the log says which samples the guard commanded.

The position is predicted either from the maximum rod speeds at +255 and at
-255 (a kinematic estimate, asymmetric like the rig) or from an identified
model in MATLAB's z^-1 layout (``a = [1, a1, ...]``, ``b = [0]*nk + [...]``,
eq. (1) of the paper), simulated with :func:`scipy.signal.lfilter`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.signal

from pneusid import _validate as v
from pneusid.constants import DUTY_MAX, PWM_LIMIT, STROKE_MM, TS_S
from pneusid.errors import ExcitationError, ParameterError, ParameterTypeError
from pneusid.model import as_model

__all__ = [
    "GUARD_CODES",
    "StrokeGuard",
    "GuardedPlayer",
    "run_guarded",
    "ExcitationDesign",
    "continuous_step",
    "prbs",
    "predicted_position",
    "comparator",
    "comparator_duties",
    "pwm_states",
    "pwm_time_grid",
]

_DEFAULT_SPEEDS_MM_S = (150.0, 180.0)  # (extension at +255, retraction at -255)
_DEFAULT_STROKE_MM = (0.0, STROKE_MM)  # the paper's 200 mm cylinder


@dataclass(frozen=True, eq=False)
class ExcitationDesign:
    """A continuous-step excitation and the rod position it is predicted to give.

    Attributes
    ----------
    u_pwm : ndarray, shape (N,)
        The command, levels +amplitude / 0 / -amplitude (PWM counts).
    time_s : ndarray, shape (N,)
        Sample times, ``arange(N) * ts_s``.
    ts_s : float
        Sample time in s.
    run_levels : ndarray of int, shape (R,)
        Level of each run in order (+amplitude, 0 or -amplitude).
    run_lengths : ndarray of int, shape (R,)
        Length of each run in samples; ``run_lengths.sum() == N`` and
        ``np.repeat(run_levels, run_lengths)`` equals `u_pwm`.
    predicted_position_mm : ndarray, shape (N,)
        :func:`predicted_position` of `u_pwm` with the design's predictor.
    start_mm : float
        Predicted (and assumed) rod position at sample 0.
    stroke_mm : tuple of float
        (lower, upper) end stops in mm.
    margin_mm : float
        Distance kept from each end stop.
    ratio : float
        Designed length ratio of positive to negative runs.
    predictor : {"speeds", "model"}
        What the position was predicted with.
    max_speed_mm_s : tuple of float or None
        (extension, retraction) speeds when ``predictor == "speeds"``.
    seed : int or None
        Seed of the run-length generator (None when a Generator was passed or
        the lengths were given).
    n_shortened, n_flipped : int
        How many runs the stroke guard shortened, and how many it reversed.
    """

    u_pwm: np.ndarray
    time_s: np.ndarray
    ts_s: float
    run_levels: np.ndarray
    run_lengths: np.ndarray
    predicted_position_mm: np.ndarray
    start_mm: float
    stroke_mm: tuple[float, float]
    margin_mm: float
    ratio: float
    predictor: str
    max_speed_mm_s: tuple[float, float] | None
    seed: int | None
    n_shortened: int
    n_flipped: int

    @property
    def band_mm(self) -> tuple[float, float]:
        """(lower, upper) limits the predicted position is kept inside."""
        lo, hi = self.stroke_mm
        return lo + self.margin_mm, hi - self.margin_mm

    def __len__(self) -> int:
        return len(self.u_pwm)


# --------------------------------------------------------------------------
# Position predictors (private): simulate a segment from a carried state
# --------------------------------------------------------------------------


class _SpeedPredictor:
    """Rod speed proportional to the command, asymmetric per direction.

    ``x[k+1] = x[k] + ts * v(u[k])`` with ``v(u) = u/255 * v_ext`` for u > 0
    and ``u/255 * v_ret`` for u < 0: a kinematic estimate of the rig, the
    one-line model behind the paper's choice of longer positive runs.
    """

    settle_samples = 0  # no dynamics: nothing moves once the valves close

    def __init__(self, speeds: tuple[float, float], ts_s: float):
        self.v_ext, self.v_ret = speeds
        self.ts_s = ts_s

    def initial_state(self, start_mm: float) -> float:
        return start_mm

    def run(self, u: np.ndarray, state: float) -> tuple[np.ndarray, float]:
        """Positions *after* each sample of `u`, and the state at the end."""
        speed = np.where(u > 0, self.v_ext, self.v_ret) * (u / PWM_LIMIT)
        x = state + self.ts_s * np.cumsum(speed)
        return x, (float(x[-1]) if len(x) else state)

    def trajectory(self, u: np.ndarray, start_mm: float) -> np.ndarray:
        x, _ = self.run(u, start_mm)
        return np.concatenate(([start_mm], x[:-1])) if len(u) else x


class _ModelPredictor:
    """An identified model B(z^-1)/A(z^-1) (MATLAB layout), in deviation from
    the start position, simulated by :func:`scipy.signal.lfilter` with its
    state carried across segments."""

    def __init__(self, a: np.ndarray, b: np.ndarray):
        self.a, self.b = a, b
        self.order = max(len(a), len(b)) - 1
        poles = np.roots(a) if len(a) > 1 else np.array([])
        # After the valves close the rod coasts until the fast modes die out
        # (the slow one is the near-integrator that *is* the position).
        fast = np.abs(poles[np.abs(poles) < 0.99])
        if fast.size and fast.max() > 0:
            self.settle_samples = int(min(1000, math.ceil(math.log(0.01) / math.log(fast.max()))))
        else:
            self.settle_samples = 100
        self.settle_samples = max(self.settle_samples, 1)

    def initial_state(self, start_mm: float) -> tuple[float, np.ndarray]:
        return start_mm, np.zeros(self.order)

    def run(self, u: np.ndarray, state: tuple[float, np.ndarray]):
        start, zi = state
        if self.order == 0:
            y = scipy.signal.lfilter(self.b, self.a, u)
            return start + y, state
        y, zf = scipy.signal.lfilter(self.b, self.a, u, zi=zi)
        return start + y, (start, zf)

    def trajectory(self, u: np.ndarray, start_mm: float) -> np.ndarray:
        return start_mm + scipy.signal.lfilter(self.b, self.a, u)


# --------------------------------------------------------------------------
# Public functions
# --------------------------------------------------------------------------


def predicted_position(
    u_pwm: Any,
    *,
    ts_s: float = TS_S,
    start_mm: float = 100.0,
    max_speed_mm_s: tuple[float, float] = _DEFAULT_SPEEDS_MM_S,
    model: Any = None,
) -> np.ndarray:
    """Predict the rod position a command would produce.

    With no `model`, the rod speed is taken proportional to the command,
    ``v = u/255 * v_ext`` (u > 0) or ``u/255 * v_ret`` (u < 0), and integrated:
    ``x[0] = start_mm``, ``x[k+1] = x[k] + ts_s * v(u[k])``. With a `model`,
    ``x = start_mm + lfilter(b, a, u)``: the model's output is read as the
    deviation from the start position (the model is at rest at sample 0).

    Parameters
    ----------
    u_pwm : array_like, shape (N,)
        Command in PWM counts (-255..255).
    ts_s : float, keyword-only
        Sample time in s (> 0).
    start_mm : float, keyword-only
        Position at sample 0 in mm.
    max_speed_mm_s : (float, float), keyword-only
        Rod speed in mm/s at +255 (extension) and at -255 (retraction), both
        > 0. Ignored when `model` is given.
    model : PolynomialModel, ArxResult, ModelFile, control.TransferFunction or StateSpace, optional
        Discrete SISO model from PWM counts to mm (:func:`pneusid.model.as_model`;
        e.g. :data:`pneusid.ident.modelfile.PAPER_EQ1`, eq. (1) of the paper).

    Returns
    -------
    ndarray, shape (N,)
        Predicted position in mm at each sample.

    Raises
    ------
    ParameterError
        Bad command, speeds, sample time or model (naming the parameter).
    ExcitationError
        An unstable model (it cannot predict the position over an experiment).

    Examples
    --------
    >>> predicted_position([255, 255, 0, -255], ts_s=0.01, start_mm=100.0).round(2)
    array([100. , 101.5, 103. , 103. ])
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> predicted_position([255, 255, 255], model=PAPER_EQ1).round(4)
    array([100.    , 100.3236, 101.064 ])
    """
    u = _as_command(u_pwm, "u_pwm")
    ts_s = v.positive(ts_s, "ts_s")
    start_mm = v.real(start_mm, "start_mm")
    predictor = _make_predictor(model, max_speed_mm_s, ts_s)
    return predictor.trajectory(u, start_mm)


def continuous_step(
    n_samples: int,
    *,
    ts_s: float = TS_S,
    ratio: float = 1.2,
    run_samples: Any = None,
    run_range: tuple[int, int] = (20, 60),
    hold_samples: int | tuple[int, int] = (5, 25),
    min_run_samples: int = 5,
    amplitude: int = DUTY_MAX,
    start_mm: float = 100.0,
    stroke_mm: tuple[float, float] = _DEFAULT_STROKE_MM,
    margin_mm: float = 20.0,
    max_speed_mm_s: tuple[float, float] = _DEFAULT_SPEEDS_MM_S,
    model: Any = None,
    first_level: int = 1,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
) -> ExcitationDesign:
    """Design the paper's continuous-step excitation (fig. 3).

    The signal repeats the pattern ``+A`` for ``round(ratio * L)`` samples,
    ``0`` for a hold, ``-A`` for ``L`` samples, ``0`` for a hold, ... with a
    base length L per pair of runs (given, or drawn uniformly from
    `run_range`). A run that would carry the predicted position outside the
    band ``[stroke[0] + margin, stroke[1] - margin]`` -- including the rod's
    coasting after the valves close, when predicting with a model -- is
    shortened to the longest length that stays inside; if that is shorter
    than `min_run_samples` the run is reversed instead. So the predicted
    position never leaves the band (checked again on the whole signal).

    With the default speeds (150 mm/s extending, 180 mm/s retracting) the
    default ratio 1.2 = 180/150 balances the two directions, so the guard
    rarely has to act; a ratio that does not balance the rig makes it drift,
    and the guard then shortens or reverses runs at the band's edges.

    Parameters
    ----------
    n_samples : int
        Length N of the signal (>= 1).
    ts_s : float, keyword-only
        Sample time in s (the paper's 0.01).
    ratio : float, keyword-only
        Length of a positive run over the negative one of its pair (> 0; the
        paper's "slightly longer" is > 1).
    run_samples : array_like of int, keyword-only, optional
        Base lengths L (samples of each negative run), used in order and
        cycled until N samples are filled. Default: drawn from `run_range`.
    run_range : (int, int), keyword-only
        Inclusive range of drawn base lengths, in samples.
    hold_samples : int or (int, int), keyword-only
        Length of the zero run after each nonzero run: fixed, or drawn from
        an inclusive range. 0 gives no zero runs.
    min_run_samples : int, keyword-only
        The guard reverses a run rather than shorten it below this length.
    amplitude : int, keyword-only
        Level in PWM counts (1..255; the paper's 255 opens a valve fully).
    start_mm : float, keyword-only
        Rod position at sample 0; must lie inside the band.
    stroke_mm : (float, float), keyword-only
        End stops (lower, upper) in mm.
    margin_mm : float, keyword-only
        Distance kept from each end stop (>= 0, less than half the stroke).
    max_speed_mm_s : (float, float), keyword-only
        Predictor without a model: rod speed at +255 and at -255 in mm/s.
    model : keyword-only, optional
        Predict with an identified model instead (as in
        :func:`predicted_position`).
    first_level : {1, -1}, keyword-only
        Sign of the first run.
    seed : int, keyword-only, optional
        Seed for ``np.random.default_rng`` drawing the lengths (default 0).
    rng : numpy.random.Generator, keyword-only, optional
        A generator to draw from instead of `seed` (not both).

    Returns
    -------
    ExcitationDesign

    Raises
    ------
    ParameterError
        Impossible requests, naming the parameter: margin >= half the stroke,
        start outside the band, non-positive speeds or ratio, bad lengths.
    ParameterTypeError
        A parameter of the wrong type (a string for a number, ...).
    ExcitationError
        An unstable model, or a band too narrow for even the shortest run.

    Examples
    --------
    >>> d = continuous_step(600, seed=1)
    >>> sorted(set(d.u_pwm.tolist()))
    [-255.0, 0.0, 255.0]
    >>> lo, hi = d.band_mm
    >>> bool(lo <= d.predicted_position_mm.min() and d.predicted_position_mm.max() <= hi)
    True
    >>> bool((np.repeat(d.run_levels, d.run_lengths) == d.u_pwm).all())
    True
    """
    n = v.integer(n_samples, "n_samples", minimum=1)
    ts_s = v.positive(ts_s, "ts_s")
    ratio = v.positive(ratio, "ratio")
    amplitude = v.integer(amplitude, "amplitude", minimum=1, maximum=DUTY_MAX)
    min_run = v.integer(min_run_samples, "min_run_samples", minimum=1)
    first_level = v.choice(first_level, "first_level", (1, -1))
    lo, hi = _as_stroke(stroke_mm)
    margin_mm = v.real(margin_mm, "margin_mm")
    if margin_mm < 0 or margin_mm >= (hi - lo) / 2:
        raise ParameterError(
            f"margin_mm must be >= 0 and less than half the stroke ({(hi - lo) / 2:g} mm); "
            f"got {margin_mm:g}"
        )
    band = (lo + margin_mm, hi - margin_mm)
    start_mm = v.real(start_mm, "start_mm")
    if not band[0] <= start_mm <= band[1]:
        raise ParameterError(
            f"start_mm must lie inside the stroke {lo:g}..{hi:g} mm less the margin, i.e. in "
            f"{band[0]:g}..{band[1]:g} mm; got {start_mm:g}"
        )
    predictor = _make_predictor(model, max_speed_mm_s, ts_s)
    generator, used_seed = _as_generator(seed, rng, needed=run_samples is None
                                         or np.ndim(hold_samples) != 0)
    bases = _base_lengths(run_samples, run_range, generator)
    holds = _hold_lengths(hold_samples, generator)

    levels: list[int] = []
    lengths: list[int] = []
    state = predictor.initial_state(start_mm)
    total, sign, n_shortened, n_flipped = 0, first_level, 0, 0
    half = 0  # 0: first run of a (+, -) pair, 1: second; a pair shares its base length
    # A loop over runs (tens of samples each), not samples: how long a run may
    # be depends on where the runs before it left the predicted position.
    while total < n:
        if half == 0:
            base = next(bases)
        hold = next(holds)
        half = 1 - half
        desired = {1: max(1, round(ratio * base)), -1: base}
        coast = max(hold, predictor.settle_samples)
        choice = None
        for s in (sign, -sign):
            length = _longest_inside(predictor, state, s * amplitude, desired[s], min_run,
                                     coast, band)
            if length is not None:
                choice = (s, length)
                break
        if choice is None:
            raise ExcitationError(
                f"cannot keep the predicted position inside {band[0]:g}..{band[1]:g} mm at "
                f"sample {total}: even a run of min_run_samples={min_run} leaves the band in "
                f"both directions; reduce margin_mm, min_run_samples or amplitude"
            )
        s, length = choice
        n_flipped += s != sign
        n_shortened += s == sign and length < desired[s]
        for level, m in ((s * amplitude, length), (0, hold)):
            if m > 0 and total < n:
                m = min(m, n - total)
                _, state = predictor.run(np.full(m, float(level)), state)
                levels.append(level)
                lengths.append(m)
                total += m
        sign = -s

    run_levels = np.asarray(levels, dtype=np.int64)
    run_lengths = np.asarray(lengths, dtype=np.int64)
    u = np.repeat(run_levels, run_lengths).astype(np.float64)
    position = predictor.trajectory(u, start_mm)
    # The guard checked every run with its coast; re-check the whole signal.
    tol = 1e-9 * max(1.0, hi - lo)
    if position.min() < band[0] - tol or position.max() > band[1] + tol:
        raise ExcitationError(  # pragma: no cover - guard invariant
            f"internal: designed signal leaves the band {band}; please report"
        )
    speeds = None if model is not None else _as_speeds(max_speed_mm_s)
    return ExcitationDesign(
        u_pwm=_frozen(u),
        time_s=_frozen(np.arange(n) * ts_s),
        ts_s=ts_s,
        run_levels=_frozen(run_levels),
        run_lengths=_frozen(run_lengths),
        predicted_position_mm=_frozen(position),
        start_mm=start_mm,
        stroke_mm=(lo, hi),
        margin_mm=margin_mm,
        ratio=ratio,
        predictor="speeds" if model is None else "model",
        max_speed_mm_s=speeds,
        seed=used_seed,
        n_shortened=int(n_shortened),
        n_flipped=int(n_flipped),
    )


def prbs(
    n_samples: int,
    *,
    amplitude: float = PWM_LIMIT,
    hold_samples: int = 10,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """A pseudo-random binary sequence of ±amplitude, for comparison.

    A maximum-length sequence from :func:`scipy.signal.max_len_seq` (shortest
    register whose period covers the signal), started from a random nonzero
    register state, each bit held for `hold_samples` samples (the clock period
    of MATLAB's ``idinput(N, 'prbs', [0 1/hold])``).

    Parameters
    ----------
    n_samples : int
        Length N (>= 1).
    amplitude : float, keyword-only
        Level in PWM counts (0 < amplitude <= 255).
    hold_samples : int, keyword-only
        Samples per bit (>= 1).
    seed : int, keyword-only, optional
        Seed of ``np.random.default_rng`` for the register state (default 0).
    rng : numpy.random.Generator, keyword-only, optional
        A generator instead of `seed` (not both).

    Returns
    -------
    ndarray, shape (N,)
        Values +amplitude and -amplitude.

    Raises
    ------
    ParameterError
        Bad length, amplitude or hold (naming the parameter).
    ParameterTypeError
        A parameter of the wrong type.

    Examples
    --------
    >>> u = prbs(1000, seed=3)
    >>> u.shape, sorted(set(u.tolist()))
    ((1000,), [-255.0, 255.0])
    """
    n = v.integer(n_samples, "n_samples", minimum=1)
    amplitude = v.positive(amplitude, "amplitude", maximum=PWM_LIMIT)
    hold = v.integer(hold_samples, "hold_samples", minimum=1)
    generator, _ = _as_generator(seed, rng, needed=True)
    n_bits = -(-n // hold)
    nbits = max(2, int(math.ceil(math.log2(n_bits + 1))))
    state = generator.integers(0, 2, size=nbits, dtype=np.int8)
    if not state.any():
        state[generator.integers(nbits)] = 1  # the all-zero register never leaves zero
    bits, _ = scipy.signal.max_len_seq(nbits, state=state, length=n_bits)
    return np.repeat(np.where(bits > 0, amplitude, -amplitude), hold)[:n].astype(np.float64)


def comparator_duties(u_pwm: float) -> tuple[int, int]:
    """The appendix comparator on one command, for per-sample loops.

    Same rule and rounding as :func:`comparator` (a test checks they agree on
    every command); scalar because a real-time loop (``Rig.step``, a DAQ
    adapter) runs it once per sample, where a NumPy call would cost more than
    the rule itself. The caller has already checked the range.

    Examples
    --------
    >>> comparator_duties(200.4), comparator_duties(-12.5), comparator_duties(0.3)
    ((200, 0), (0, 13), (0, 0))
    """
    d = int(math.floor(abs(u_pwm) + 0.5))  # half away from zero, as comparator()
    if u_pwm > 0:
        return d, 0
    if u_pwm < 0:
        return 0, d
    return 0, 0


def comparator(u_pwm: Any) -> tuple[np.ndarray, np.ndarray]:
    """The paper's appendix comparator: command -> valve A / valve B duties.

    ``u > 0``: A = u, B = 0 (extend); ``u < 0``: A = 0, B = -u (retract);
    ``u == 0``: both 0 (valves closed). Non-integer commands are first rounded
    half away from zero (``2.5 -> 3``, ``-2.5 -> -3``) to the 8-bit grid, so a
    command smaller than 0.5 in magnitude closes both valves.

    Parameters
    ----------
    u_pwm : array_like, any shape
        Command in PWM counts, finite, in -255..255.

    Returns
    -------
    valve_a_duty, valve_b_duty : ndarray of int64, shape of `u_pwm`
        Duties 0..255; never both nonzero in one sample.

    Raises
    ------
    ParameterError
        A non-finite or out-of-range command (naming its sample index).
    ParameterTypeError
        A non-numeric input.

    Examples
    --------
    >>> a, b = comparator([255, 0, -255, 12.5, -0.4])
    >>> a.tolist(), b.tolist()
    ([255, 0, 0, 13, 0], [0, 0, 255, 0, 0])
    """
    u = _as_command(u_pwm, "u_pwm", any_shape=True)
    q = (np.sign(u) * np.floor(np.abs(u) + 0.5)).astype(np.int64)  # half away from zero
    return np.where(q > 0, q, 0), np.where(q < 0, -q, 0)


def pwm_time_grid(
    n_samples: int, *, ts_s: float = TS_S, carrier_hz: float = 100.0, samples_per_period: int = DUTY_MAX
) -> np.ndarray:
    """Fine time grid on which :func:`pwm_states` returns valve states.

    Parameters
    ----------
    n_samples : int
        Number of control samples N.
    ts_s, carrier_hz, samples_per_period : keyword-only
        As in :func:`pwm_states`.

    Returns
    -------
    ndarray, shape (N * M,)
        Times in s, M fine points per control sample.

    Examples
    --------
    >>> pwm_time_grid(2, ts_s=0.01, carrier_hz=100.0, samples_per_period=4)
    array([0.    , 0.0025, 0.005 , 0.0075, 0.01  , 0.0125, 0.015 , 0.0175])
    """
    n = v.integer(n_samples, "n_samples", minimum=0)
    m, dt = _fine_grid(ts_s, carrier_hz, samples_per_period)
    return np.arange(n * m) * dt


def pwm_states(
    duty: Any, *, ts_s: float = TS_S, carrier_hz: float = 100.0, samples_per_period: int = DUTY_MAX
) -> np.ndarray:
    """On/off valve states of an 8-bit PWM with a sawtooth carrier.

    The carrier counts 0, 1, ..., 254 over one period like an 8-bit PWM
    module's counter (PSoC, the paper's target) and the output is on while
    the carrier is below the duty: duty 0 is always off, duty 255 always on,
    and the on-fraction of each carrier period is ``ceil(duty * S / 255) / S``
    for S fine points per period -- exactly ``duty / 255`` with the default
    S = 255 (one point per count), and within 1/S otherwise. Each duty is held
    over its control sample (zero-order hold). The carrier runs continuously
    across samples; when a sample spans an integer number of carrier periods
    the mean over the sample equals the per-period on-fraction.

    Parameters
    ----------
    duty : array_like, shape (..., N)
        Duties 0..255 per control sample (last axis is time).
    ts_s : float, keyword-only
        Control sample time in s.
    carrier_hz : float, keyword-only
        Carrier (PWM) frequency in Hz.
    samples_per_period : int, keyword-only
        Fine points per carrier period S (>= 1); ``ts_s * carrier_hz * S``
        must be an integer M, the fine points per control sample.

    Returns
    -------
    ndarray of bool, shape (..., N * M)
        Valve open (True) / closed, on the grid of :func:`pwm_time_grid`.

    Raises
    ------
    ExcitationError
        Duty outside 0..255 or not finite (naming its index); a grid that
        does not tile the control sample.

    Examples
    --------
    >>> s = pwm_states([0, 128, 255], ts_s=0.01, carrier_hz=100.0)
    >>> s.shape, s.reshape(3, -1).mean(axis=1).round(4).tolist()
    ((765,), [0.0, 0.502, 1.0])
    """
    d = _as_duty(duty)
    m, _ = _fine_grid(ts_s, carrier_hz, samples_per_period)
    s = v.integer(samples_per_period, "samples_per_period", minimum=1)
    n = d.shape[-1]
    # Sawtooth from the integer index, not frac(t * f): no rounding drift.
    carrier = DUTY_MAX * (np.arange(n * m) % s) / s
    return np.repeat(d, m, axis=-1) > carrier


# --------------------------------------------------------------------------
# The stroke guard: the plan played in closed loop on the position
# --------------------------------------------------------------------------

#: What the guard did at a sample (the ``guarded`` column of a guarded log):
#: 0 the plan's command; 1 centring, the rod outside the band (full amplitude
#: toward the middle); 2 a reading that is not finite or lies beyond the stroke by
#: more than the sensor margin, answered by the safe state 0 (both valves shut).
GUARD_CODES = {"PLAN": 0, "CENTRING": 1, "SENSOR": 2}


@dataclass(frozen=True)
class StrokeGuard:
    """Where the guard takes over from the plan (see :class:`GuardedPlayer`).

    Attributes
    ----------
    stroke_mm : (float, float)
        End stops (lower, upper), mm.
    margin_mm : float
        The band is ``[lower + margin, upper - margin]``: leaving it starts a
        centring move. Default 15 mm: on the shipped twin the rod travels at
        most 4.5 mm past the point where the valves reverse at full speed (8
        load cases), so it stays more than 10 mm from either stop.
    release_mm : float
        Hysteresis: the centring move ends once the rod is `release_mm` back
        inside the band (default 10 mm), then the plan resumes.
    amplitude : float
        |command| of the centring move, PWM counts (default 255, full opening).
    sensor_margin_mm : float
        A reading further than this beyond either stop (or not finite) is no
        position the rod can have: a sensor fault, answered with both valves
        shut (default 5 mm).

    Raises
    ------
    ParameterError
        A band that is empty, a negative hysteresis or margin, an amplitude
        outside 1..255.

    Examples
    --------
    >>> g = StrokeGuard()
    >>> g.band_mm, g.release_band_mm, g.sensor_range_mm
    ((15.0, 185.0), (25.0, 175.0), (-5.0, 205.0))
    """

    stroke_mm: tuple[float, float] = _DEFAULT_STROKE_MM
    margin_mm: float = 15.0
    release_mm: float = 10.0
    amplitude: float = PWM_LIMIT
    sensor_margin_mm: float = 5.0

    def __post_init__(self) -> None:
        lo, hi = _as_stroke(self.stroke_mm)
        object.__setattr__(self, "stroke_mm", (lo, hi))
        margin = v.real(self.margin_mm, "margin_mm", minimum=0.0)
        release = v.real(self.release_mm, "release_mm", minimum=0.0)
        if 2 * (margin + release) >= hi - lo:
            raise ParameterError(
                f"margin_mm + release_mm must be less than half the stroke ({(hi - lo) / 2:g} mm), so "
                f"that a centring move can end inside the band; got {margin:g} + {release:g}"
            )
        object.__setattr__(self, "margin_mm", margin)
        object.__setattr__(self, "release_mm", release)
        object.__setattr__(self, "amplitude", v.positive(self.amplitude, "amplitude", maximum=PWM_LIMIT))
        object.__setattr__(self, "sensor_margin_mm", v.real(self.sensor_margin_mm, "sensor_margin_mm",
                                                            minimum=0.0))

    @property
    def band_mm(self) -> tuple[float, float]:
        """(lower, upper) limits outside which the guard centres the rod."""
        lo, hi = self.stroke_mm
        return lo + self.margin_mm, hi - self.margin_mm

    @property
    def release_band_mm(self) -> tuple[float, float]:
        """(lower, upper) positions at which a centring move upward / downward ends."""
        lo, hi = self.band_mm
        return lo + self.release_mm, hi - self.release_mm

    @property
    def sensor_range_mm(self) -> tuple[float, float]:
        """(lower, upper) readings a working sensor can give."""
        lo, hi = self.stroke_mm
        return lo - self.sensor_margin_mm, hi + self.sensor_margin_mm

    def as_dict(self) -> dict:
        """JSON-ready settings (the plan file's ``guard``)."""
        return {"stroke_mm": list(self.stroke_mm), "margin_mm": self.margin_mm,
                "release_mm": self.release_mm, "amplitude": self.amplitude,
                "sensor_margin_mm": self.sensor_margin_mm}


class GuardedPlayer:
    """A plan played one sample at a time with the stroke guard in the loop.

    The definition the target's C (:func:`pneusid.codegen.excitation_header`)
    follows operation for operation. Per sample, with the reading y (mm):

    1. the plan's command of this sample (its runs' levels and lengths, in order);
    2. y not finite, or outside :attr:`StrokeGuard.sensor_range_mm`: command 0
       (both valves shut), code ``SENSOR``; the centring state is kept;
    3. else a centring move upward ends once y >= the release band's lower
       limit, downward once y <= its upper limit; then y above the band starts
       (or keeps) a move downward, y below it one upward;
    4. during a centring move the command is ±amplitude toward the middle
       (code ``CENTRING``), else the plan's (code ``PLAN``).

    After the plan's last sample the command is 0 and :attr:`done` is True.

    Parameters
    ----------
    plan : ExcitationDesign, pneusid.planfile.PlanFile or (levels, lengths)
        The plan: a design of :func:`continuous_step`, a plan file read by
        :func:`pneusid.planfile.read_plan` (anything with ``run_levels`` and
        ``run_lengths``), or its runs' levels (PWM counts, |level| <= 255) and
        lengths (samples >= 1).
    guard : StrokeGuard, keyword-only
        Default ``StrokeGuard()``.

    Raises
    ------
    ParameterError
        Levels and lengths of different sizes, a level outside -255..255 or
        not an integer, a length < 1.

    Examples
    --------
    >>> p = GuardedPlayer(([255, -255], [3, 2]))
    >>> [p.step(y) for y in (100.0, 190.0, 180.0, 170.0, 100.0)], p.codes
    ([255.0, -255.0, -255.0, -255.0, -255.0], [0, 1, 1, 0, 0])
    >>> p.step(100.0), p.done
    (0.0, True)
    """

    def __init__(self, plan, *, guard: StrokeGuard | None = None):
        if hasattr(plan, "run_levels") and hasattr(plan, "run_lengths"):
            levels, lengths = _as_runs((plan.run_levels, plan.run_lengths))
        else:
            levels, lengths = _as_runs(plan)
        self.levels = [float(x) for x in levels]
        self.lengths = [int(x) for x in lengths]
        self.guard = StrokeGuard() if guard is None else v.instance(guard, "guard", StrokeGuard)
        self.n_samples = int(sum(self.lengths))
        g = self.guard
        self._band = g.band_mm
        self._release = g.release_band_mm
        self._sensor = g.sensor_range_mm
        self._amplitude = float(g.amplitude)
        self.reset()

    def reset(self) -> None:
        """Back to the plan's first sample, no centring move."""
        self._run = 0
        self._left = self.lengths[0] if self.lengths else 0
        self._mode = 0
        self.k = 0
        self.codes: list[int] = []

    @property
    def done(self) -> bool:
        """Whether every sample of the plan has been played."""
        return self.k >= self.n_samples

    @property
    def n_guarded(self) -> int:
        """Samples so far whose command was the guard's (codes other than ``PLAN``)."""
        return sum(1 for c in self.codes if c)

    def step(self, y_mm: float) -> float:
        """One sample: the reading (mm) -> the command (PWM counts); see the class docstring."""
        y = float(y_mm)
        if self.done:
            return 0.0
        u = self.levels[self._run]
        self._left -= 1
        if self._left == 0 and self._run + 1 < len(self.lengths):
            self._run += 1
            self._left = self.lengths[self._run]
        self.k += 1
        if not (self._sensor[0] <= y <= self._sensor[1]):  # NaN fails both comparisons
            self.codes.append(GUARD_CODES["SENSOR"])
            return 0.0
        if self._mode < 0 and y <= self._release[1]:
            self._mode = 0
        elif self._mode > 0 and y >= self._release[0]:
            self._mode = 0
        if y > self._band[1]:
            self._mode = -1
        elif y < self._band[0]:
            self._mode = 1
        if self._mode != 0:
            self.codes.append(GUARD_CODES["CENTRING"])
            return self._mode * self._amplitude
        self.codes.append(GUARD_CODES["PLAN"])
        return u


def run_guarded(plan, plant, *, guard: StrokeGuard | None = None, position_mm: float | None = None,
                load_kg: float = 0.0, orientation: str = "horizontal", run_id: str = "guarded",
                kind: str = "identification", description: str = ""):
    """Play a plan on a plant with the stroke guard in the loop; the run as a raw log.

    The loop of a DAQ or a target: read the position, let the
    :class:`GuardedPlayer` choose the command, apply it for one sample.

    Parameters
    ----------
    plan : ExcitationDesign, pneusid.planfile.PlanFile or (levels, lengths)
        As :class:`GuardedPlayer`.
    plant : pneusid.rig.Plant
        ``reset(position_mm=, load_kg=, orientation=)`` -> first reading,
        ``step(u_pwm)`` -> next, ``ts_s``: the twin (:class:`pneusid.rig.Rig`)
        or a DAQ adapter. Its ``provenance()``, when it has one, labels the
        log (the twin's is "simulated"); otherwise the log is "measured".
    guard : StrokeGuard, keyword-only
        Default ``StrokeGuard()``.
    position_mm : float, keyword-only, optional
        Where the plant starts; default the plan's ``start_mm`` (100 mm for runs).
    load_kg, orientation : keyword-only
        The load case, passed to ``plant.reset`` and recorded.
    run_id, kind, description : keyword-only
        Manifest id (file ``run_id + ".csv"``), kind ("identification" or
        "validation") and free text.

    Returns
    -------
    pneusid.logs.RunLog
        The raw-log columns and ``guarded`` (:data:`GUARD_CODES`, 0 where the
        plan commanded); the command column is what the plant received.

    Raises
    ------
    ParameterError
        A bad plan, guard or load case (from the plant's reset).

    Examples
    --------
    >>> from pneusid.rig import Rig
    >>> log = run_guarded(continuous_step(3000, seed=3), Rig(), run_id="demo")
    >>> y = log.data["position_mm"]
    >>> bool(y.min() > 2.0 and y.max() < 198.0), int((log.data["guarded"] > 0).sum()) > 0
    (True, True)
    """
    # pneusid.logs loads pandas: imported here, when a log is made, not with the rig
    from pneusid.logs import ManifestEntry, Provenance, RunLog, make_frame

    player = GuardedPlayer(plan, guard=guard)
    if position_mm is None:
        position_mm = getattr(plan, "start_mm", 100.0)
    v.choice(kind, "kind", ("identification", "validation"))
    n = player.n_samples
    meas = plant.reset(position_mm=position_mm, load_kg=load_kg, orientation=orientation)
    cols = {k: np.empty(n) for k in ("u_pwm", "position_mm", "p1_mpa")}
    duty = np.empty((2, n), dtype=np.int64)
    # A closed loop through the plant: each command depends on the reading the last one produced.
    for k in range(n):
        cols["position_mm"][k], cols["p1_mpa"][k] = meas.position_mm, meas.p1_mpa
        cols["u_pwm"][k] = u = player.step(meas.position_mm)
        meas = plant.step(u)
        duty[0, k], duty[1, k] = meas.valve_a_duty, meas.valve_b_duty
    ts = v.positive(plant.ts_s, "plant.ts_s")
    frame = make_frame(time_s=np.round(np.arange(n) * ts, 9), u_pwm=cols["u_pwm"], valve_a_duty=duty[0],
                       valve_b_duty=duty[1], position_mm=cols["position_mm"], p1_mpa=cols["p1_mpa"],
                       extra={"guarded": np.asarray(player.codes, dtype=np.int64)})
    provenance = plant.provenance() if callable(getattr(plant, "provenance", None)) else Provenance("measured")
    g = player.guard
    text = (f"excitation plan with the stroke guard in the loop (band {g.band_mm[0]:g}..{g.band_mm[1]:g} mm, "
            f"release {g.release_mm:g} mm); {player.n_guarded} of {n} samples guarded")
    entry = ManifestEntry(id=run_id, file=f"{run_id}.csv", kind=kind, ts_s=ts, load_kg=float(load_kg),
                          orientation=orientation, controller="open-loop (stroke guard)",
                          provenance=provenance, description=f"{description}; {text}" if description else text)
    return RunLog(data=frame, ts_s=ts, path=Path(entry.file), entry=entry)


# --------------------------------------------------------------------------
# Private helpers: one per kind of input
# --------------------------------------------------------------------------


def _as_runs(plan: Any) -> tuple[np.ndarray, np.ndarray]:
    """(levels, lengths) of a plan given as two sequences."""
    try:
        levels, lengths = plan
    except (TypeError, ValueError):
        raise ParameterTypeError(
            f"plan must be an ExcitationDesign or (levels, lengths); got {v.describe(plan)}"
        ) from None
    levels = v.vector(levels, "plan levels", min_size=1)
    lengths = v.vector(lengths, "plan lengths", size=levels.size)
    for name, x, bad in (
        ("levels", levels, levels != np.round(levels)),
        ("lengths", lengths, lengths != np.round(lengths)),
    ):
        bad = bad | ((np.abs(x) > DUTY_MAX) if name == "levels" else (x < 1))
        if bad.any():
            i = int(np.argmax(bad))
            what = f"an integer in -{DUTY_MAX}..{DUTY_MAX} (PWM counts)" if name == "levels" else \
                "an integer >= 1 (samples)"
            raise ParameterError(f"plan {name}[{i}] must be {what}; got {float(x[i])!r}")
    return levels, lengths.astype(np.int64)



def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _as_speeds(speeds: Any) -> tuple[float, float]:
    v_ext, v_ret = v.vector(speeds, "max_speed_mm_s (extension, retraction)", size=2)
    return (v.positive(v_ext, "max_speed_mm_s[0] (extension)"),
            v.positive(v_ret, "max_speed_mm_s[1] (retraction)"))


def _as_stroke(stroke: Any) -> tuple[float, float]:
    lo, hi = (float(x) for x in v.vector(stroke, "stroke_mm (lower, upper)", size=2))
    if hi <= lo:
        raise ParameterError(f"stroke_mm must have lower < upper; got ({lo:g}, {hi:g})")
    return lo, hi


def _as_command(u: Any, name: str, *, any_shape: bool = False) -> np.ndarray:
    return v.array(u, name, minimum=-PWM_LIMIT, maximum=PWM_LIMIT, ndim=None if any_shape else 1,
                   what="a finite command")


def _as_duty(duty: Any) -> np.ndarray:
    return v.array(duty, "duty", minimum=0, maximum=DUTY_MAX, min_ndim=1, what="a duty")


def _fine_grid(ts_s: Any, carrier_hz: Any, samples_per_period: Any) -> tuple[int, float]:
    ts_s = v.positive(ts_s, "ts_s")
    carrier_hz = v.positive(carrier_hz, "carrier_hz")
    s = v.integer(samples_per_period, "samples_per_period", minimum=1)
    m_exact = ts_s * carrier_hz * s
    m = round(m_exact)
    if m < 1 or abs(m_exact - m) > 1e-9 * max(1.0, m_exact):
        raise ParameterError(
            f"ts_s * carrier_hz * samples_per_period must be a whole number of fine points "
            f"per sample; got {ts_s:g} * {carrier_hz:g} * {s} = {m_exact:g}"
        )
    return m, 1.0 / (carrier_hz * s)


def _as_generator(seed: Any, rng: Any, *, needed: bool) -> tuple[np.random.Generator | None, int | None]:
    if seed is not None and rng is not None:
        raise ParameterError("give seed or rng, not both")
    if rng is not None:
        if not isinstance(rng, np.random.Generator):
            raise ParameterTypeError(f"rng must be a numpy.random.Generator; got {v.describe(rng)}")
        return rng, None
    if not needed:
        return None, None
    seed = 0 if seed is None else v.seed(seed)
    return np.random.default_rng(seed), seed


def _base_lengths(run_samples: Any, run_range: Any, generator):
    """Infinite iterator of base run lengths (given and cycled, or drawn)."""
    if run_samples is not None:
        values = [v.integer(x, f"run_samples[{i}]", minimum=1)
                  for i, x in enumerate(v.vector(run_samples, "run_samples"))]
        while True:
            yield from values
    lo, hi = _as_range(run_range, "run_range", minimum=1)
    while True:
        yield from (int(x) for x in generator.integers(lo, hi + 1, size=64))


def _hold_lengths(hold_samples: Any, generator):
    if np.ndim(hold_samples) == 0:
        hold = v.integer(hold_samples, "hold_samples", minimum=0)
        while True:
            yield hold
    lo, hi = _as_range(hold_samples, "hold_samples", minimum=0)
    while True:
        yield from (int(x) for x in generator.integers(lo, hi + 1, size=64))


def _as_range(r: Any, name: str, *, minimum: int) -> tuple[int, int]:
    lo, hi = (v.integer(x, f"{name}[{i}]", minimum=minimum)
              for i, x in enumerate(v.vector(r, f"{name} (low, high)", size=2)))
    if hi < lo:
        raise ParameterError(f"{name} must have low <= high; got ({lo}, {hi})")
    return lo, hi


def _make_predictor(model: Any, speeds: Any, ts_s: float):
    if model is None:
        return _SpeedPredictor(_as_speeds(speeds), ts_s)
    m = as_model(model)
    if abs(m.ts_s - ts_s) > 1e-9 * ts_s:
        raise ParameterError(f"model sample time {m.ts_s:g} s differs from ts_s = {ts_s:g} s")
    poles = m.poles
    if poles.size and np.abs(poles).max() > 1 + 1e-9:
        raise ExcitationError(
            f"model is unstable (pole of modulus {np.abs(poles).max():.6g} > 1); it cannot "
            "predict the position over a whole experiment"
        )
    return _ModelPredictor(m.a, m.b)


def _inside(predictor, state, level: float, length: int, coast: int, band) -> bool:
    seg = np.concatenate((np.full(length, level), np.zeros(coast)))
    x, _ = predictor.run(seg, state)
    return bool(x.min() >= band[0] and x.max() <= band[1])


def _longest_inside(predictor, state, level, desired, min_run, coast, band) -> int | None:
    """Longest run length in [min_run, desired] whose predicted position, with
    the coast after it, stays in the band; None if even min_run leaves it.
    Bisection: the excursion of one constant-level run grows with its length."""
    if _inside(predictor, state, level, desired, coast, band):
        return desired
    lo = min(min_run, desired)
    if not _inside(predictor, state, level, lo, coast, band):
        return None
    hi = desired  # invariant: lo inside, hi outside
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _inside(predictor, state, level, mid, coast, band):
            lo = mid
        else:
            hi = mid
    return lo
