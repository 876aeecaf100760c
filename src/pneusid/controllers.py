"""Runtime controllers: one ``step`` per sample, saturated, with a safe state.

Each controller is a small object with ``reset(...)`` and
``step(y_mm, r_mm) -> u_pwm``; the same objects run in simulation, against the
rig simulator, and define what the gains JSON exports. ``step`` does plain
float / 3-vector arithmetic, so it is cheap enough to run at Ts = 0.01 s.

Saturation
    The command is clipped to [-u_limit, +u_limit] (8-bit PWM: 255), and the
    clipped value -- the one the valves actually receive -- is what feeds the
    internal model or the observer.

Sensor faults (the safe state)
    A measurement that is not finite, or that moved further than the rod
    physically can in the time since the last good measurement
    (``max_speed_mm_s * ts_s`` per sample, 10 mm at the default 1000 mm/s and
    Ts = 0.01 s -- several times the ~150 mm/s of full valve opening), is a
    sensor fault. So is a non-finite setpoint or state, or a non-finite command.
    A reading outside the stroke by more than :data:`STROKE_SENSOR_MARGIN_MM`
    is a fault however long it lasts (no rod position can give it, and the
    allowed jump, which grows with the time since the last good reading, does
    not make it good). The PFC-O controller also takes a *frozen* reading for a
    fault: one that moved less than :data:`FROZEN_TOLERANCE_MM` over
    :data:`FROZEN_SAMPLES` samples in which the command stayed at
    :data:`FROZEN_COMMAND_PWM` or more in magnitude (the valves well open: the
    model, and the rod, move); that fault lasts until the reading moves.
    The controller then commands 0.0 -- both valves shut, the rod holds --
    never a full-open valve, records ``(sample index, reason)`` in ``.faults``,
    and warns :class:`pneusid.errors.SensorFaultWarning` when the fault begins
    (once, not at every sample it lasts; again if its kind changes). The fault does not
    latch: the next good measurement resumes control. During a fault the PI
    integrator is frozen, and the internal model / observer advances with the
    command actually applied (0) and without the (bad) measurement. The PFC-O
    estimate is restarted at the first good reading after a fault, at rest
    there (:func:`pneusid.law.start_state`, as ``reset(position_mm=y)``) with
    the disturbance estimate d̂ kept from before the fault: a correction by the
    error accumulated over the fault would throw d̂ (and the command) far off.

Setpoints
    A setpoint beyond the stroke less :data:`SETPOINT_MARGIN_MM` at either end
    is clamped to it (the rod is never driven onto a stop), counted in
    ``.n_setpoint_clamps``.

Offset-free PFC-O
    :class:`PFCOController` with an observer of :func:`pneusid.observer.
    design_disturbance_observer` runs the law on the state augmented with the
    input-disturbance estimate, u = -K x̂ + β r - d̂ (:mod:`pneusid.law`), and
    optionally shuts the valves within a hold band of the setpoint and
    compensates the model's input map (:class:`InputCompensation`).
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass

import numpy as np

from pneusid import _validate as v
from pneusid import law
from pneusid.constants import PWM_LIMIT, STROKE_MM
from pneusid.errors import ParameterError, SensorFaultWarning
from pneusid.law import closed_loop_matrices  # defined with the law; kept importable from here
from pneusid.model import InputNonlinearity
from pneusid.observer import ObserverDesign
from pneusid.pfc import PfcDesign

__all__ = [
    "InputCompensation",
    "PIController",
    "PFCController",
    "PFCOController",
    "closed_loop_matrices",
    "DISCRETISATIONS",
    "ANTI_WINDUP",
    "STATE_SOURCES",
    "DEFAULT_MAX_SPEED_MM_S",
    "STROKE_SENSOR_MARGIN_MM",
    "SETPOINT_MARGIN_MM",
    "FROZEN_COMMAND_PWM",
    "FROZEN_TOLERANCE_MM",
    "FROZEN_SAMPLES",
    "DEFAULT_STROKE_MM",
    "sensor_range_mm",
    "setpoint_range_mm",
]

#: Integral discretisations of :class:`PIController`.
DISCRETISATIONS = ("backward-euler", "forward-euler", "tustin")
#: Anti-windup schemes of :class:`PIController`.
ANTI_WINDUP = ("conditional", "back-calculation", "none")
#: Where :class:`PFCController` takes its state from.
STATE_SOURCES = ("model", "measured")
#: Default of the sensor-fault rule: the fastest physically possible rod
#: speed, mm/s (several times the ~150 mm/s of a fully open valve).
DEFAULT_MAX_SPEED_MM_S = 1000.0
#: A reading further than this beyond either end stop (0 and STROKE_MM) is no
#: position the rod can have: a sensor fault, however long it lasts (as the
#: excitation's stroke guard takes it).
STROKE_SENSOR_MARGIN_MM = 5.0
#: Setpoints are clamped to the stroke less this at each end, mm. Near the retracted
#: stop chamber 1 is small and stiff, the loop gain rises, and on the shipped twin an
#: offset-free design of the pipeline's model (n1 3) hunts onto the 0 mm stop at a
#: setpoint of 10-15 mm; at 20 mm and at 180 mm every shipped design settles, with
#: at most 3.3 mm of overshoot (0, 5 and 10 kg).
SETPOINT_MARGIN_MM = 20.0
#: The frozen-reading rule of PFC-O: a reading that moved less than
#: FROZEN_TOLERANCE_MM (mm) over FROZEN_SAMPLES samples in which |u| stayed at
#: FROZEN_COMMAND_PWM or more. At 100 PWM the valves are well open (the rod moves
#: at tens of mm/s); on the shipped twin a healthy reading stays still under such
#: a command for at most 22 samples (the rod breaking away from rest at 10 kg
#: vertical, 8 load cases, single and multi-step runs), so 40 (0.4 s at 10 ms)
#: leaves a margin; 0.05 mm is five encoder pitches.
FROZEN_COMMAND_PWM = 100.0
FROZEN_TOLERANCE_MM = 0.05
FROZEN_SAMPLES = 40


#: The end stops a controller protects by default, mm (the paper's cylinder).
DEFAULT_STROKE_MM = (0.0, STROKE_MM)


def sensor_range_mm(stroke_mm=DEFAULT_STROKE_MM) -> tuple[float, float]:
    """The readings a sensor can give for a rod within `stroke_mm` (lower, upper), mm:
    beyond them by more than :data:`STROKE_SENSOR_MARGIN_MM`, a fault; None: any."""
    if stroke_mm is None:
        return -math.inf, math.inf
    return stroke_mm[0] - STROKE_SENSOR_MARGIN_MM, stroke_mm[1] + STROKE_SENSOR_MARGIN_MM


def setpoint_range_mm(stroke_mm=DEFAULT_STROKE_MM) -> tuple[float, float]:
    """Where setpoints are clamped to, mm: `stroke_mm` less :data:`SETPOINT_MARGIN_MM` at
    each end; None: anywhere."""
    if stroke_mm is None:
        return -math.inf, math.inf
    return stroke_mm[0] + SETPOINT_MARGIN_MM, stroke_mm[1] - SETPOINT_MARGIN_MM


def _as_stroke(stroke_mm):
    """`stroke_mm` checked: None, or (lower, upper) with room for the setpoint margins."""
    if stroke_mm is None:
        return None
    values = v.vector(stroke_mm, "stroke_mm", size=2)
    lo, hi = float(values[0]), float(values[1])
    if hi - lo <= 2 * SETPOINT_MARGIN_MM:
        raise ParameterError(f"stroke_mm must be (lower, upper) with upper - lower > {2 * SETPOINT_MARGIN_MM:g} mm "
                             f"(the setpoint margins); got ({lo:g}, {hi:g})")
    return lo, hi


def _floats(x, n: int, name: str) -> list:
    """A state-length vector as a list of Python floats (the law's arithmetic)."""
    return [float(c) for c in v.vector(x, name, size=n)]


@dataclass(frozen=True)
class InputCompensation:
    """The model's operating point and input map, inverted on the command.

    A model identified about an operating point u0 (:class:`pneusid.model.Offsets`)
    with a Hammerstein input map f (:class:`pneusid.model.InputNonlinearity`:
    a deadband and a gain per direction, friction and the valves' asymmetry)
    relates v = f(u - u0) to y. With this compensation the PFC-O law computes
    the v it wants for the linear block and the valves receive
    u = sat(u0 + f⁻¹(v)) (:func:`pneusid.law.input_inverse`); the observer is
    fed f(u - u0) (:func:`pneusid.law.input_map`). Off (None) by default: the
    law's v is the command.

    Attributes
    ----------
    u0_pwm : float
        The operating point's command, PWM counts.
    nonlinearity : pneusid.model.InputNonlinearity or None
        None: f is the identity (only u0 is compensated).

    Examples
    --------
    >>> from pneusid.model import InputNonlinearity
    >>> c = InputCompensation(nonlinearity=InputNonlinearity(gain_negative=1.25))
    >>> c.command(-100.0), c.linear_input(-80.0)
    (-80.0, -100.0)
    """

    u0_pwm: float = 0.0
    nonlinearity: object = None

    def __post_init__(self) -> None:
        # u0 and the deadbands are PWM counts: at or beyond the 8-bit limit the compensated
        # command sits on the saturation (u0) or can never open a valve (a deadband)
        object.__setattr__(self, "u0_pwm", v.real(self.u0_pwm, "compensation u0_pwm", minimum=-PWM_LIMIT,
                                                  maximum=PWM_LIMIT, include_minimum=False, include_maximum=False))
        if self.nonlinearity is not None:
            v.instance(self.nonlinearity, "compensation nonlinearity", InputNonlinearity)
            for name in ("deadband_positive", "deadband_negative"):
                v.real(getattr(self.nonlinearity, name), f"compensation {name}", maximum=PWM_LIMIT,
                       include_maximum=False)

    @classmethod
    def from_model(cls, model) -> "InputCompensation":
        """The compensation of a model's own operating point and input map
        (``model.offsets.u0``, ``model.nonlinearity``; a model without them gives u0 = 0, f = identity)."""
        offsets = getattr(model, "offsets", None)
        return cls(u0_pwm=0.0 if offsets is None else float(offsets.u0),
                   nonlinearity=getattr(model, "nonlinearity", None))

    @property
    def parameters(self) -> tuple[float, float, float, float, float]:
        """``(u0, deadband_positive, deadband_negative, gain_positive, gain_negative)`` of
        :func:`pneusid.law.input_map` (the identity map when `nonlinearity` is None)."""
        nl = (0.0, 0.0, 1.0, 1.0) if self.nonlinearity is None else self.nonlinearity.parameters
        return (self.u0_pwm, *nl)

    def command(self, v_lin: float) -> float:
        """``u0 + f⁻¹(v)``, before the saturation."""
        return law.input_inverse(v_lin, *self.parameters)

    def linear_input(self, u: float) -> float:
        """``f(u - u0)``: what the linear block receives from the command `u`."""
        return law.input_map(u, *self.parameters)

    def as_dict(self) -> dict:
        """JSON-ready: ``u0_pwm`` and the map's four parameters (or None)."""
        nl = self.nonlinearity
        return {"u0_pwm": self.u0_pwm, "nonlinearity": None if nl is None else dict(zip(
            ("deadband_positive", "deadband_negative", "gain_positive", "gain_negative"), nl.parameters))}


def _fault_kind(reason: str) -> str:
    """A fault's reason without its numbers: the same kind of fault from one sample to the next."""
    return re.sub(r"[-+]?(?:\d+\.?\d*(?:e[-+]?\d+)?|nan|inf)", "#", reason)


class _Guarded:
    """Saturation, sensor-fault detection and fault bookkeeping shared by all."""

    def __init__(self, *, ts_s: float, u_limit: float, max_speed_mm_s: float, stroke_mm):
        self.ts_s = v.positive(ts_s, "ts_s")
        self.u_limit = v.positive(u_limit, "u_limit")
        self.max_speed_mm_s = v.positive(max_speed_mm_s, "max_speed_mm_s")
        self._max_jump_mm = self.max_speed_mm_s * self.ts_s
        #: End stops (lower, upper), mm, or None (a model in deviation coordinates: no stroke).
        self.stroke_mm = _as_stroke(stroke_mm)
        self._sensor_range = sensor_range_mm(self.stroke_mm)
        self._setpoint_range = setpoint_range_mm(self.stroke_mm)
        self._reset_guard(None)

    def _reset_guard(self, position_mm) -> None:
        self._k = 0
        self._faults: list[tuple[int, str]] = []
        self._y_good = None if position_mm is None else v.real(position_mm, "position_mm")
        self._since_good = 1
        self._n_clamps = 0
        self._frozen_ref = math.nan  # the reading a frozen window started at
        self._frozen_count = 0       # samples of that window so far
        self._frozen = False         # the frozen-reading fault holds until the reading moves
        self.last_u = 0.0

    @property
    def n_setpoint_clamps(self) -> int:
        """Samples since the last reset whose setpoint was clamped into :func:`setpoint_range_mm`."""
        return self._n_clamps

    def _setpoint(self, r: float) -> float:
        """The setpoint clamped into :func:`setpoint_range_mm` (counted when it was)."""
        clamped = law.clamp(r, *self._setpoint_range)
        if clamped != r:
            self._n_clamps += 1
        return clamped

    def _track_frozen(self, y: float, u: float) -> None:
        """After a good sample with command `u`: extend or restart the frozen window."""
        if abs(u) >= FROZEN_COMMAND_PWM and abs(y - self._frozen_ref) <= FROZEN_TOLERANCE_MM:
            self._frozen_count += 1
            self._frozen = self._frozen_count >= FROZEN_SAMPLES
        else:
            self._frozen_ref = y
            self._frozen_count = 0

    @property
    def faults(self) -> tuple[tuple[int, str], ...]:
        """Sensor faults since the last reset, as (sample index, reason)."""
        return tuple(self._faults)

    @property
    def n_faults(self) -> int:
        """Number of sensor faults since the last reset."""
        return len(self._faults)

    @property
    def n_samples(self) -> int:
        """Number of ``step`` calls since the last reset."""
        return self._k

    def _measurement_fault(self, y: float, r: float) -> str | None:
        if not math.isfinite(y):
            return f"measurement y_mm={y!r} is not finite"
        if not math.isfinite(r):
            return f"setpoint r_mm={r!r} is not finite"
        lo, hi = self._sensor_range
        if y < lo or y > hi:
            return (f"measurement y_mm={y:g} is outside the stroke [{self.stroke_mm[0]:g}, {self.stroke_mm[1]:g}] "
                    f"mm by more than {STROKE_SENSOR_MARGIN_MM:g} mm: no rod position gives it")
        if self._y_good is not None:
            allowed = self._max_jump_mm * self._since_good
            if abs(y - self._y_good) > allowed:
                return (
                    f"measurement jumped {y - self._y_good:+.3f} mm in {self._since_good} "
                    f"sample(s); at most {allowed:.3f} mm is physically possible "
                    f"(max_speed_mm_s={self.max_speed_mm_s:g})"
                )
        return None

    def _accept(self, y: float) -> None:
        self._y_good = y
        self._since_good = 1

    def _frozen_lost(self) -> None:
        """After a faulty sample: a frozen window not yet declared starts again."""
        if not self._frozen:
            self._frozen_ref = math.nan
            self._frozen_count = 0

    def _frozen_fault(self, y: float) -> str | None:
        """The frozen-reading fault, while it holds: the reading has not moved since it was declared."""
        if not self._frozen:
            return None
        if abs(y - self._frozen_ref) <= FROZEN_TOLERANCE_MM:
            return (f"measurement frozen at {self._frozen_ref:g} mm: it moved less than {FROZEN_TOLERANCE_MM:g} mm "
                    f"over {FROZEN_SAMPLES} samples with |u| >= {FROZEN_COMMAND_PWM:g} PWM, and has not moved since")
        self._frozen = False
        self._frozen_ref = y
        self._frozen_count = 0
        return None

    def _fault(self, reason: str) -> float:
        # One warning when a fault begins (or changes kind), not one per sample: a frozen sensor
        # over a 10 s run at 100 Hz would otherwise print a thousand lines; every sample is in .faults.
        last = self._faults[-1] if self._faults else None
        continues = last is not None and last[0] == self._k - 1 and _fault_kind(last[1]) == _fault_kind(reason)
        self._faults.append((self._k, reason))
        self._since_good += 1
        if not continues:
            # stacklevel=3: the warning points at the caller of step(), not here
            warnings.warn(
                f"{type(self).__name__}: sensor fault at sample {self._k}: {reason}; "
                "commanding 0 (both valves shut) until a good reading (its further samples are recorded "
                "in .faults, not warned again)",
                SensorFaultWarning,
                stacklevel=3,
            )
        return 0.0

    def _saturate(self, u: float) -> float:
        return law.saturate(u, self.u_limit)


class PIController(_Guarded):
    """Discrete PI controller, parallel form, with anti-windup.

    u(k) = Kp e(k) + I(k), e = r - y, with the integral term I discretised as

    - "backward-euler" (default): I(k) = I(k-1) + Ki Ts e(k)
    - "forward-euler":            I(k) = I(k-1) + Ki Ts e(k-1)
    - "tustin":                   I(k) = I(k-1) + Ki Ts (e(k) + e(k-1)) / 2

    (MATLAB ``pid(Kp, Ki, 'Ts', Ts, 'IFormula', ...)`` names: BackwardEuler,
    ForwardEuler, Trapezoidal).

    Parameters
    ----------
    kp : float
        Proportional gain, PWM counts per mm.
    ki : float
        Integral gain, PWM counts per (mm s).
    ts_s : float, keyword-only
        Sample time in seconds.
    u_limit : float, keyword-only
        Saturation: the command is clipped to [-u_limit, u_limit].
    discretisation : {"backward-euler", "forward-euler", "tustin"}, keyword-only
    anti_windup : {"conditional", "back-calculation", "none"}, keyword-only
        "conditional" (default, conditional integration / clamping): the
        integral is not updated in a sample where the unsaturated command
        exceeds the limit and the error pushes further into it.
        "back-calculation": I(k) += (Ts / Tt) (u_sat - u_unsat), tracking time
        ``tracking_time_s`` (default Ti = Kp / Ki, or Ts when Kp = 0).
        "none": the integral runs free (for comparison).
    tracking_time_s : float or None, keyword-only
        Tt of back-calculation.
    max_speed_mm_s : float, keyword-only
        Fastest physically possible rod speed; see the module docstring.
    stroke_mm : (float, float) or None, keyword-only
        End stops (lower, upper) in the reading's coordinates, mm (default the
        paper's 0 and 200 mm): readings beyond them are faults and setpoints are
        clamped inside them (module docstring). None: no stroke (a model in
        deviation coordinates, whose y and r may be anything).

    Examples
    --------
    >>> pi = PIController(2.0, 1.0, ts_s=0.01)
    >>> pi.step(0.0, 100.0)  # 2*100 + 1*0.01*100
    201.0
    >>> pi.step(0.0, 200.0)  # saturated; the integral is held
    255.0
    """

    def __init__(
        self,
        kp: float,
        ki: float,
        *,
        ts_s: float,
        u_limit: float = PWM_LIMIT,
        discretisation: str = "backward-euler",
        anti_windup: str = "conditional",
        tracking_time_s: float | None = None,
        max_speed_mm_s: float = DEFAULT_MAX_SPEED_MM_S,
        stroke_mm=DEFAULT_STROKE_MM,
    ):
        self.kp = v.real(kp, "kp")
        self.ki = v.real(ki, "ki")
        self.discretisation = v.choice(discretisation, "discretisation", DISCRETISATIONS)
        self.anti_windup = v.choice(anti_windup, "anti_windup", ANTI_WINDUP)
        super().__init__(ts_s=ts_s, u_limit=u_limit, max_speed_mm_s=max_speed_mm_s, stroke_mm=stroke_mm)
        if tracking_time_s is None:
            tracking_time_s = self.kp / self.ki if self.kp > 0 and self.ki > 0 else self.ts_s
        self.tracking_time_s = v.positive(tracking_time_s, "tracking_time_s")
        self.reset()

    def reset(self, *, integral: float = 0.0, position_mm: float | None = None) -> None:
        """Restart: integral term (PWM counts), last error 0, faults cleared.

        `position_mm`, if given, is the current measurement, against which the
        first sample's jump is checked.
        """
        self._integral = v.real(integral, "integral")
        self._e_prev = 0.0
        self._reset_guard(position_mm)

    @property
    def state(self) -> np.ndarray:
        """The integral term I(k), shape (1,), PWM counts."""
        return np.array([self._integral])

    def step(self, y_mm: float, r_mm: float) -> float:
        """One sample: measurement and setpoint in mm → saturated command in PWM counts."""
        y, r = float(y_mm), float(r_mm)
        reason = self._measurement_fault(y, r)
        if reason is not None:
            u = self._fault(reason)
        else:
            r = self._setpoint(r)
            self._accept(y)
            e = r - y
            ki_ts = self.ki * self.ts_s
            if self.discretisation == "backward-euler":
                candidate = self._integral + ki_ts * e
            elif self.discretisation == "forward-euler":
                candidate = self._integral + ki_ts * self._e_prev
            else:
                candidate = self._integral + 0.5 * ki_ts * (e + self._e_prev)
            v = self.kp * e + candidate
            u = self._saturate(v)
            if self.anti_windup == "none":
                self._integral = candidate
            elif self.anti_windup == "conditional":
                # integrate only if that does not drive further into saturation
                if u == v or (v > 0) != (e > 0):
                    self._integral = candidate
                else:
                    u = self._saturate(self.kp * e + self._integral)
            else:  # back-calculation
                self._integral = candidate + (self.ts_s / self.tracking_time_s) * (u - v)
            self._e_prev = e
        self._k += 1
        self.last_u = u
        return u


class _StateFeedback(_Guarded):
    """u = -K x + beta r on the design's realisation (:mod:`pneusid.law`)."""

    def __init__(self, design, *, u_limit: float, max_speed_mm_s: float, stroke_mm):
        self.design = v.instance(design, "design", PfcDesign)
        n = design.A.shape[0]
        # The law runs on Python floats: one IEEE operation per term, in the
        # order pneusid.law writes it (and the C header repeats).
        self._A = [_floats(row, n, "design.A row") for row in design.A]
        self._B = _floats(design.B, n, "design.B")
        self._C = _floats(design.C, n, "design.C")
        self._K = _floats(design.K, n, "design.K")
        self._beta = v.real(design.beta, "design.beta")
        self._start = None  # law.start_gains of the realisation, on the first reset at a reading
        super().__init__(ts_s=design.ts_s, u_limit=u_limit, max_speed_mm_s=max_speed_mm_s, stroke_mm=stroke_mm)

    @property
    def n_states(self) -> int:
        """Number of states n of the design's realisation."""
        return len(self._B)

    @property
    def state(self) -> np.ndarray:
        """The state the next ``step`` uses (a copy), shape (n,)."""
        return np.array(self._x)

    def _linear_input(self, u: float) -> float:
        """What the realisation's input is for the command `u` (the command itself)."""
        return u

    def _start_gains(self) -> list:
        """:func:`pneusid.law.start_gains` of the realisation, as floats (computed once)."""
        if self._start is None:
            self._start = [[float(c) for c in g] for g in law.start_gains(self._A, self._B, self._C)]
        return self._start

    def _reset_state(self, x0, position_mm, u_pwm=None) -> None:
        """Restart at `x0`, or -- given the reading `position_mm` and no `x0` -- at rest
        there with the command `u_pwm` (default 0) held: :func:`pneusid.law.start_state`."""
        if u_pwm is not None and x0 is not None:
            raise ParameterError("reset takes x0 or u_pwm, not both (u_pwm starts the estimate "
                                 "at position_mm; x0 is the estimate itself)")
        if u_pwm is not None and position_mm is None:
            raise ParameterError("reset(u_pwm=...) needs position_mm: the estimate starts at the reading")
        u = 0.0 if u_pwm is None else v.real(u_pwm, "u_pwm", minimum=-self.u_limit, maximum=self.u_limit)
        if x0 is not None:
            self._x = _floats(x0, self.n_states, "x0")
        elif position_mm is not None:
            y = v.real(position_mm, "position_mm")
            self._x = law.start_state(*self._start_gains(), y, self._linear_input(u))
        else:
            self._x = [0.0] * self.n_states
        self._reset_guard(position_mm)
        self.last_u = u


class PFCController(_StateFeedback):
    """PFC law u = -K x + beta r (eq. 12) with the state from a model or a sensor.

    Parameters
    ----------
    design : pneusid.pfc.PfcDesign
    state_source : {"model", "measured"}, keyword-only
        "model" (the independent-model form of PFC): an internal model
        x(k+1) = A x(k) + B u_sat(k) runs in parallel with the plant, and the
        law uses its state. With ``offset_correction`` (default) the
        process-model mismatch d = y - C x is fed back as in classical PFC: the
        prediction becomes y(k+n1) = C A^n1 x + H_n1 u + d and the reference
        trajectory starts from the measured y, which gives
        u = -K x + beta (r - d). On an exact model d = 0 and the law is eq. (12).
        "measured": the state is supplied to every ``step(y, r, x=...)``.
    u_limit : float, keyword-only
        Saturation limit, PWM counts.
    offset_correction : bool, keyword-only
        See above ("model" only).
    max_speed_mm_s : float, keyword-only
        Fastest physically possible rod speed; see the module docstring.
    stroke_mm : (float, float) or None, keyword-only
        End stops (lower, upper) in the reading's coordinates, mm (default the
        paper's 0 and 200 mm): readings beyond them are faults and setpoints are
        clamped inside them (module docstring). None: no stroke (a model in
        deviation coordinates, whose y and r may be anything).

    Examples
    --------
    >>> import control
    >>> from pneusid.pfc import design_pfc
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> c = PFCController(d)
    >>> round(c.step(20.0, 30.0), 9)  # beta * (30 - 20): the offset correction d = y - C x = 20
    4.0
    """

    def __init__(
        self,
        design,
        *,
        state_source: str = "model",
        u_limit: float = PWM_LIMIT,
        offset_correction: bool = True,
        max_speed_mm_s: float = DEFAULT_MAX_SPEED_MM_S,
        stroke_mm=DEFAULT_STROKE_MM,
    ):
        self.state_source = v.choice(state_source, "state_source", STATE_SOURCES)
        self.offset_correction = v.flag(offset_correction, "offset_correction")
        super().__init__(design, u_limit=u_limit, max_speed_mm_s=max_speed_mm_s, stroke_mm=stroke_mm)
        self.reset()

    def reset(self, *, x0=None, position_mm: float | None = None, u_pwm: float | None = None) -> None:
        """Restart: internal model state `x0`, faults cleared.

        Without `x0`, given the reading `position_mm`, the model starts at rest
        there with the command `u_pwm` (default 0) held
        (:func:`pneusid.law.start_state`); with neither, at zeros.
        `position_mm` is also the reading the first sample's jump is checked against.
        """
        self._reset_state(x0, position_mm, u_pwm)

    def step(self, y_mm: float, r_mm: float, *, x=None) -> float:
        """One sample → saturated command (PWM counts).

        Parameters
        ----------
        y_mm, r_mm : float
            Measured position and setpoint, mm.
        x : array_like, shape (n,), keyword-only
            The measured state; required when ``state_source="measured"`` and
            refused otherwise.
        """
        y, r = float(y_mm), float(r_mm)
        if self.state_source == "measured":
            if x is None:
                raise ParameterError("state_source='measured': step() needs the state x=...")
            self._x = [float(c) for c in v.vector(x, "x", size=self.n_states, finite=False)]
        elif x is not None:
            raise ParameterError("state_source='model': step() takes no x (the model supplies it)")
        reason = self._measurement_fault(y, r)
        if reason is None and not all(map(math.isfinite, self._x)):
            reason = f"state x={self._x} is not finite"
        if reason is None:
            r = self._setpoint(r)
            self._accept(y)
            if self.state_source == "model" and self.offset_correction:
                r = r - (y - law.dot(self._C, self._x))
            cmd = law.unsaturated_command(self._K, self._beta, self._x, r)
            u = self._saturate(cmd) if math.isfinite(cmd) else self._fault(f"command {cmd!r} is not finite")
        else:
            u = self._fault(reason)
        if self.state_source == "model":
            self._x = law.advance(self._A, self._B, self._x, u)
        self._k += 1
        self.last_u = u
        return u


class PFCOController(_StateFeedback):
    """PFC with observer (PFC-O): u = -K x̂ + beta r (eq. 12), x̂ from eq. (13).

    Per sample k: the command u(k) = sat(-K x̂(k) + beta r(k)) is computed from
    the current estimate, then the estimate advances,
    x̂(k+1) = A x̂(k) + B u(k) + Kob (y(k) - C x̂(k)), with the saturated u --
    the law of :mod:`pneusid.law`, which the batch kernel and the C header follow.

    With a disturbance observer (:func:`pneusid.observer.design_disturbance_observer`)
    the estimate is [x̂; d̂] and the law u = -K x̂ + beta r - d̂, d̂ held while
    the command saturates (offset-free PFC-O, :mod:`pneusid.law`).

    Parameters
    ----------
    design : pneusid.pfc.PfcDesign
    observer : pneusid.observer.ObserverDesign
        Designed on the same (A, C) as `design` (and B, with a disturbance).
    u_limit : float, keyword-only
        Saturation limit, PWM counts.
    max_speed_mm_s : float, keyword-only
        Fastest physically possible rod speed; see the module docstring.
    stroke_mm : (float, float) or None, keyword-only
        End stops (lower, upper) in the reading's coordinates, mm (default the
        paper's 0 and 200 mm): readings beyond them are faults and setpoints are
        clamped inside them (module docstring). None: no stroke (a model in
        deviation coordinates, whose y and r may be anything).
    hold_band_mm : float, keyword-only
        Within this distance of the setpoint (|r - y| < hold_band_mm) the
        valves are shut, u = 0 (:func:`pneusid.law.hold`); 0 (default): never.
    compensation : InputCompensation or None, keyword-only
        Invert the model's operating point and input map on the command
        (:class:`InputCompensation`); None (default): off.

    Examples
    --------
    >>> import control
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> c = PFCOController(d, design_observer(d.A, d.C, [0.1]))
    >>> round(c.step(0.0, 30.0), 9), c.state.round(9)  # beta * 30; x̂ <- 0.5 * 12
    (12.0, array([6.]))
    """

    def __init__(self, design, observer, *, u_limit: float = PWM_LIMIT,
                 max_speed_mm_s: float = DEFAULT_MAX_SPEED_MM_S, hold_band_mm: float = 0.0,
                 compensation: InputCompensation | None = None, stroke_mm=DEFAULT_STROKE_MM):
        super().__init__(design, u_limit=u_limit, max_speed_mm_s=max_speed_mm_s, stroke_mm=stroke_mm)
        self.observer = v.instance(observer, "observer", ObserverDesign)
        #: The matrices the law runs on (augmented with d̂ for a disturbance observer).
        self.law = law.matrices(design, observer)
        n = self.law.n_states
        if observer.disturbance:
            self._A = [_floats(row, n, "law A row") for row in self.law.A]
            self._B = _floats(self.law.B, n, "law B")
            self._C = _floats(self.law.C, n, "law C")
            self._K = _floats(self.law.K, n, "law K")
        self._Kob = _floats(observer.Kob, n, "observer.Kob")
        self.hold_band_mm = v.real(hold_band_mm, "hold_band_mm", minimum=0.0, maximum=law.MAX_HOLD_BAND_MM)
        if compensation is not None:
            v.instance(compensation, "compensation", InputCompensation)
        self.compensation = compensation
        self._comp = None if compensation is None else compensation.parameters
        # The fault branch predicts with the linear block's input of the safe command 0.
        self._v_safe = 0.0 if compensation is None else float(compensation.linear_input(0.0))
        self.reset()

    @property
    def disturbance(self) -> bool:
        """Whether the last state is the input-disturbance estimate d̂."""
        return self.law.disturbance

    def reset(self, *, x0=None, position_mm: float | None = None, u_pwm: float | None = None) -> None:
        """Restart the controller, faults cleared.

        Parameters
        ----------
        x0 : array_like, shape (N,), keyword-only, optional
            The observer estimate itself (n + 1 values with a disturbance).
        position_mm : float, keyword-only, optional
            The reading now. Without `x0` the estimate starts at rest there
            with `u_pwm` held (:func:`pneusid.law.start_state`): the first
            output error is zero and the first command the law's own for a
            rod held at `position_mm` (0 on an integrating model; `u_pwm` with
            a disturbance observer, whose d̂ starts at the load that holds it).
            Also the reading the first sample's jump is checked against.
        u_pwm : float, keyword-only, optional
            The command the valves hold now (default 0: both shut); needs
            `position_mm`, excludes `x0`.

        With none of them the estimate starts at zeros (a rod at 0 mm at rest).
        The C header's ``<prefix>_reset(s, position_mm, u_pwm)`` is this reset;
        ``<prefix>_reset_state(s, x0, position_mm)`` the one with `x0`.

        Raises
        ------
        ParameterError
            `u_pwm` with `x0` or without `position_mm`; `u_pwm` beyond the
            saturation; a non-finite reading or command.

        Examples
        --------
        >>> import control
        >>> from pneusid.pfc import design_pfc
        >>> from pneusid.observer import design_observer
        >>> d = design_pfc(control.tf([0, 0.5], [1, -1.0], 0.01), lam=0.8, n1=1)
        >>> c = PFCOController(d, design_observer(d.A, d.C, [0.1]))
        >>> c.reset(position_mm=100.0)
        >>> round(c.step(100.0, 100.0), 9)  # at rest at the setpoint: no command
        0.0
        """
        self._reset_state(x0, position_mm, u_pwm)

    def _linear_input(self, u: float) -> float:
        return u if self._comp is None else law.input_map(u, *self._comp)

    def _predict(self, x: list) -> list:
        if self._v_safe == 0.0:
            return law.predict(self._A, x)
        return law.advance(self._A, self._B, x, self._v_safe)

    def step(self, y_mm: float, r_mm: float) -> float:
        """One sample: measured position, setpoint (mm) → saturated command (PWM counts)."""
        y, r = float(y_mm), float(r_mm)
        x = self._x
        reason = self._measurement_fault(y, r)
        if reason is None:
            reason = self._frozen_fault(y)
        if reason is None and not all(map(math.isfinite, x)):
            reason = f"observer state {x} is not finite"
        if reason is None:
            r = self._setpoint(r)
            if self._since_good > 1:
                # the first good reading after a fault: restart at rest there, d̂ kept
                x = self._x = law.start_state(*self._start_gains(), y, law.restart_input(
                    x, self.law.disturbance, self.u_limit, self._v_safe))
            self._accept(y)
            cmd = law.unsaturated_command(self._K, self._beta, x, r)
            if math.isfinite(cmd):
                wanted = cmd if self._comp is None else law.input_inverse(cmd, *self._comp)
                u = self._saturate(wanted)
                saturated = u != wanted
                if self.hold_band_mm > 0.0:
                    u = law.hold(u, y, r, self.hold_band_mm)
                applied = u if self._comp is None else law.input_map(u, *self._comp)
                x_next = law.observe(self._A, self._B, self._C, self._Kob, x, applied, y)
                if saturated and self.law.disturbance:
                    x_next[-1] = x[-1]  # d̂ held while the command saturates (pneusid.law)
                self._x = x_next
                self._track_frozen(y, u)
            else:
                u = self._fault(f"command {cmd!r} is not finite")
                self._x = self._predict(x)
                self._frozen_lost()
        else:
            # no trustworthy measurement: predict with the command applied (0)
            u = self._fault(reason)
            self._x = self._predict(x)
            self._frozen_lost()
        self._k += 1
        self.last_u = u
        return u
