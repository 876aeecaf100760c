"""The simulated rig behind the interface a real DAQ adapter has.

A controller talks to a plant only through :class:`Plant`: ``reset(...)`` puts
the rig in its initial state and returns the first reading, ``step(u_pwm)``
applies one command for one sample time and returns the reading at the end of
it. :class:`Rig` implements it with the physics of :mod:`pneusid.rig.physics`;
an adapter for the NI PCI-6221 of the paper would implement the same three
members. :meth:`Rig.run` runs a whole open-loop experiment and returns it in the
project's raw-log format with a manifest entry labelled ``simulated``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from pneusid import _validate as v
from pneusid.constants import DUTY_MAX, ORIENTATIONS, PWM_LIMIT
from pneusid.errors import ParameterError, RigParameterError
from pneusid.excitation import comparator, comparator_duties
from pneusid.rig.parameters import SIMULATOR_VERSION, RigParameters, parameters_hash
from pneusid.rig.physics import _Model
from pneusid.rig.rigfile import read_rig

if TYPE_CHECKING:
    from pneusid.logs import RunLog

__all__ = ["SIMULATOR_VERSION", "VALVE_MODES", "Measurement", "Plant", "Rig", "Trajectory"]

VALVE_MODES = ("averaged", "switching")
_KINDS = ("identification", "validation")
_NOISE_BLOCK = 4096


@dataclass(frozen=True)
class Measurement:
    """One reading of the rig's sensors, as a DAQ sample would give it.

    Attributes
    ----------
    position_mm : float
        Encoder position, quantised to the encoder pitch (0.01 mm).
    p1_mpa : float
        Chamber-1 gauge pressure with sensor noise, quantised by the DAQ.
    valve_a_duty, valve_b_duty : int
        8-bit duties (0..255) of valve 1 (inlet) and valve 2 (outlet) applied
        during the sample that just ended (0, 0 after ``reset``).
    time_s : float
        Time of the reading since ``reset``.
    """

    position_mm: float
    p1_mpa: float
    valve_a_duty: int
    valve_b_duty: int
    time_s: float


@dataclass(frozen=True)
class Trajectory:
    """The rig's true (noise-free, unquantised) state, one row per sample.

    Row k is the state at ``time_s[k] = k Ts``, before the command of sample k
    acts -- the instant a DAQ reads row k of a log -- so it lines up with the
    log that was replayed (:meth:`Rig.replay`).

    Attributes
    ----------
    time_s, position_mm, velocity_mm_s, p1_mpa : numpy.ndarray, shape (N,)
        Read-only. ``p1_mpa`` is the chamber-1 gauge pressure.
    """

    time_s: np.ndarray
    position_mm: np.ndarray
    velocity_mm_s: np.ndarray
    p1_mpa: np.ndarray


@runtime_checkable
class Plant(Protocol):
    """What a controller needs of a rig, simulated or real (one DAQ loop).

    ``reset`` readies the plant and returns the first reading; ``step`` applies
    `u_pwm` (PWM counts, -255..255) for one sample time ``ts_s`` and returns the
    reading at its end.
    """

    ts_s: float

    def reset(
        self, *, position_mm: float = 0.0, load_kg: float = 0.0, orientation: str = "horizontal"
    ) -> Measurement:
        """Ready the plant (a real rig: drive the rod to `position_mm` and record the
        mounted load) and return the first reading."""
        ...

    def step(self, u_pwm: float) -> Measurement:
        """Apply `u_pwm` for one sample time; return the reading at its end."""
        ...


class Rig:
    """Physics-based digital twin of the paper's pneumatic cylinder.

    Parameters
    ----------
    params : RigParameters, optional
        Physical parameters; default ``RigParameters()`` (the calibrated rig).
    valve_mode : {"averaged", "switching"}, keyword-only
        ``"averaged"``: each valve's command over a sample is its duty/255, so
        the flow is scaled by the duty (fast). ``"switching"``: each valve
        really opens and closes against the sawtooth carrier of the 8-bit PWM
        (``params.carrier_hz``); the sample is integrated segment by segment
        between the switching instants.
    seed : int, keyword-only
        Seed of the pressure-sensor noise (``np.random.default_rng``). Every
        ``reset`` restarts the noise from it, so an episode is reproducible.

    Attributes
    ----------
    ts_s : float
        Sample time (paper: 0.01 s).
    rejected_commands : int
        Commands ``step`` refused (kept for a DAQ-style fault count).

    Notes
    -----
    Bad commands are refused, not clipped: ``step`` raises ``TypeError`` for a
    non-number and :class:`~pneusid.errors.RigParameterError` for NaN, ±inf or
    a value outside -255..255, and the rig state does not change. The
    controllers of this project saturate at ±255 themselves, so an
    out-of-range command is a bug upstream that should surface, not be hidden.

    Examples
    --------
    >>> rig = Rig()
    >>> first = rig.reset(position_mm=0.0)
    >>> first.position_mm, round(rig.force_n(first.p1_mpa))
    (0.0, -633)
    >>> for _ in range(100):
    ...     m = rig.step(255)
    >>> round(m.time_s, 2), m.valve_a_duty, 100 < m.position_mm < 200
    (1.0, 255, True)
    """

    def __init__(
        self,
        params: RigParameters | None = None,
        *,
        valve_mode: str = "averaged",
        seed: int = 0,
    ) -> None:
        if params is None:
            params = RigParameters()
        if not isinstance(params, RigParameters):
            raise TypeError(f"params must be a RigParameters; got {type(params).__name__}")
        self.params = params
        self.valve_mode = v.choice(valve_mode, "valve_mode", VALVE_MODES)
        self.seed = v.seed(seed)
        self.ts_s = params.ts_s
        self.rejected_commands = 0
        self._n_sub = params.substeps
        self._carrier_period_s = 1.0 / params.carrier_hz
        self._inv_res, self._p_lsb, self._p_max_counts, self._noise_mpa = sensor_constants(params)
        self._model: _Model | None = None
        self._state = (0.0, 0.0, 0.0, 0.0, 0.0)
        self._k = 0
        self.load_kg = 0.0
        self.orientation = "horizontal"

    @classmethod
    def from_file(cls, path: str | os.PathLike, *, valve_mode: str = "averaged",
                  seed: int = 0) -> "Rig":
        """The rig whose parameters a rig JSON file holds (:mod:`pneusid.rig.rigfile`).

        Parameters
        ----------
        path : path-like
            A ``rig.json`` written by :func:`pneusid.rig.write_rig` (e.g. by
            ``pneusid rig calibrate``), such as :data:`pneusid.rig.PAPER_TWIN_FILE`.
        valve_mode, seed : keyword-only
            As for :class:`Rig`.

        Raises
        ------
        pneusid.errors.RigFileError
            The file is not a valid rig file (the message names file and field).

        Examples
        --------
        >>> from pneusid.rig import PAPER_TWIN_FILE
        >>> Rig.from_file(PAPER_TWIN_FILE).params.payload_friction_n_per_n > 0
        True
        """
        return cls(read_rig(path).parameters, valve_mode=valve_mode, seed=seed)

    # ------------------------------------------------------------------ API
    def reset(
        self,
        *,
        position_mm: float = 0.0,
        load_kg: float = 0.0,
        orientation: str = "horizontal",
        p1_mpa: float | None = None,
    ) -> Measurement:
        """Put the rod at rest at `position_mm` and return the first reading.

        Parameters
        ----------
        position_mm : float, keyword-only
            Initial position, 0 ≤ position ≤ stroke.
        load_kg : float, keyword-only
            Payload on the rod (≥ 0; the paper uses 0, 1, 5, 10 kg).
        orientation : {"horizontal", "vertical"}, keyword-only
            Mounting. Vertical: the rod lifts the load when it extends.
        p1_mpa : float, optional, keyword-only
            Initial chamber-1 gauge pressure (0..supply). Default: empty
            (0 MPa) at position 0 -- the rod held against its stop, as in the
            paper's experiments (figs. 16-17 start at −600 N) -- and elsewhere
            the pressure that balances chamber 2 and gravity, so the rod rests.

        Returns
        -------
        Measurement
            The reading at time 0 (duties 0).

        Raises
        ------
        pneusid.errors.ParameterError
            Position outside the stroke (mm), negative or non-finite load
            (kg), unknown orientation, pressure outside 0..supply (MPa).
        pneusid.errors.ParameterTypeError
            A non-number where a number is expected.
        """
        model, x_m, p_pa = self._initial(position_mm, load_kg, orientation, p1_mpa)
        self._model = model
        self._state = (x_m, 0.0, p_pa, 0.0, 0.0)
        self._k = 0
        self.load_kg = float(load_kg)
        self.orientation = orientation
        self._noise_blocks = noise_stream(self.seed)
        self._noise = next(self._noise_blocks).tolist()
        self._i_noise = 0
        return self._measure(0, 0)

    def step(self, u_pwm: float) -> Measurement:
        """Apply `u_pwm` for one sample time and return the reading at its end.

        Parameters
        ----------
        u_pwm : float
            Command in PWM counts, -255..255. The appendix comparator makes it
            the valve duties: u > 0 opens valve 1 (inlet, the rod extends) with
            duty u, u < 0 valve 2 (outlet, the rod retracts) with duty −u.

        Returns
        -------
        Measurement

        Raises
        ------
        pneusid.errors.ParameterTypeError
            `u_pwm` is not a real number.
        pneusid.errors.ParameterError
            `u_pwm` is NaN, infinite or outside -255..255 (refused, counted in
            ``rejected_commands``; the state does not change).
        RigParameterError
            ``reset`` was never called.
        """
        if self._model is None:
            raise RigParameterError("Rig.step called before Rig.reset")
        try:
            u = v.real(u_pwm, "u_pwm", minimum=-PWM_LIMIT, maximum=PWM_LIMIT)
        except ParameterError:
            self.rejected_commands += 1
            raise
        duty_a, duty_b = comparator_duties(u)
        self._advance(duty_a, duty_b)
        return self._measure(duty_a, duty_b)

    def run(
        self,
        u_pwm_signal,
        *,
        kind: str,
        run_id: str,
        position_mm: float = 0.0,
        load_kg: float = 0.0,
        orientation: str = "horizontal",
        p1_mpa: float | None = None,
        description: str = "",
    ) -> "RunLog":
        """Run a whole open-loop experiment and return it as a raw log.

        The rig is reset (so the run is reproducible from the seed), then for
        each sample k the reading y_k is logged with the command u_k applied
        from t_k to t_k+1 -- the order of a DAQ loop (read, then write).

        Parameters
        ----------
        u_pwm_signal : array_like, shape (N,)
            Commands in PWM counts (-255..255), one per sample, N >= 2.
        kind : {"identification", "validation"}, keyword-only
            What the run is for (manifest ``kind``).
        run_id : str, keyword-only
            Manifest id; the log's file name is ``f"{run_id}.csv"``.
        position_mm, load_kg, orientation, p1_mpa : keyword-only
            Initial state and load case, as in :meth:`reset`.
        description : str, keyword-only
            Free text for the manifest; the valve mode is appended.

        Returns
        -------
        pneusid.logs.RunLog
            ``data`` in the raw-log format (``pneusid.logs.REQUIRED_COLUMNS``),
            ``entry`` with provenance ``simulated`` (simulator version, seed,
            SHA-256 of the parameters), ``path`` the bare file name the log
            gets when written with :func:`pneusid.logs.write_log` (not yet on
            disk).

        Raises
        ------
        pneusid.errors.ParameterError
            A command NaN or outside -255..255 (naming its index), fewer than
            two samples, an unknown kind, or bad initial state.

        Examples
        --------
        >>> log = Rig(seed=3).run([255] * 50 + [-255] * 50, kind="identification",
        ...                       run_id="demo")
        >>> log.entry.provenance.source, len(log), log.path.name
        ('simulated', 100, 'demo.csv')
        """
        from pneusid.logs import ManifestEntry, RunLog, make_frame  # pandas: loaded when a log is made, not with the rig

        u = _check_signal(u_pwm_signal)
        v.choice(kind, "kind (of an open-loop run)", _KINDS)
        duty_a, duty_b = (np.asarray(d, dtype=np.int64) for d in comparator(u))
        n = len(u)
        position = np.empty(n)
        pressure = np.empty(n)
        first = self.reset(position_mm=position_mm, load_kg=load_kg,
                           orientation=orientation, p1_mpa=p1_mpa)
        position[0], pressure[0] = first.position_mm, first.p1_mpa
        advance, measure = self._advance, self._measure
        for k in range(n - 1):
            da, db = int(duty_a[k]), int(duty_b[k])
            advance(da, db)
            m = measure(da, db)
            position[k + 1], pressure[k + 1] = m.position_mm, m.p1_mpa
        time_s = np.round(np.arange(n) * self.ts_s, 9)
        data = make_frame(time_s=time_s, u_pwm=u, valve_a_duty=duty_a, valve_b_duty=duty_b,
                          position_mm=position, p1_mpa=pressure)
        text = f"valve_mode={self.valve_mode}"
        entry = ManifestEntry(
            id=run_id,
            file=f"{run_id}.csv",
            kind=kind,
            ts_s=self.ts_s,
            load_kg=self.load_kg,
            orientation=self.orientation,
            controller="open-loop",
            provenance=self.provenance(),
            description=f"{description}; {text}" if description else text,
        )
        return RunLog(data=data, ts_s=self.ts_s, path=Path(entry.file), entry=entry)

    def provenance(self):
        """The provenance of what this twin produces: "simulated", with its version, seed and
        parameters' hash (a DAQ adapter's would be "measured").

        Returns
        -------
        pneusid.logs.Provenance

        Examples
        --------
        >>> p = Rig(seed=4).provenance()
        >>> p.source, p.seed, p.simulator_version == SIMULATOR_VERSION
        ('simulated', 4, True)
        """
        from pneusid.logs import Provenance  # pandas: loaded when a log is made, not with the rig

        return Provenance(source="simulated", simulator_version=SIMULATOR_VERSION, seed=self.seed,
                          parameters_hash=parameters_hash(self.params))

    def replay(
        self,
        valve_a_duty,
        valve_b_duty,
        *,
        position_mm: float,
        load_kg: float = 0.0,
        orientation: str = "horizontal",
        p1_mpa: float | None = None,
    ) -> Trajectory:
        """Replay recorded valve duties and return the true state at every sample.

        What a calibration compares with a log (:mod:`pneusid.calibration`):
        the physics of :meth:`step`, sample for sample, without the sensor
        models -- no encoder quantisation, no pressure noise, no DAQ
        resolution -- and without touching the noise generator, so the same
        duties give the same trajectory every time. Row k of a log holds the
        duties applied from k Ts to (k+1) Ts; the last row's duties act after
        the last reading and are not used.

        Parameters
        ----------
        valve_a_duty, valve_b_duty : array_like of int, shape (N,)
            8-bit duties (0..255) of valve 1 (inlet) and valve 2 (outlet), as
            the columns of a raw log; never both non-zero in one sample.
        position_mm, load_kg, orientation, p1_mpa : keyword-only
            Initial state (at rest) and load case, as in :meth:`reset`.

        Returns
        -------
        Trajectory
            N rows; row 0 is the initial state.

        Raises
        ------
        pneusid.errors.ParameterError
            Duties outside 0..255 or not integers, both valves open in one
            sample (naming the sample), fewer than 2 samples, lengths that
            differ, or a bad initial state.

        Examples
        --------
        >>> traj = Rig().replay([255] * 50 + [0] * 50, [0] * 100, position_mm=20.0)
        >>> traj.position_mm.shape, round(float(traj.position_mm[0]), 6), bool(traj.position_mm[-1] > 60)
        ((100,), 20.0, True)
        """
        duty_a = _check_duties(valve_a_duty, "valve_a_duty")
        duty_b = _check_duties(valve_b_duty, "valve_b_duty")
        if duty_a.size != duty_b.size:
            raise ParameterError(
                f"valve_a_duty and valve_b_duty must have the same length; got {duty_a.size} "
                f"and {duty_b.size}"
            )
        both = (duty_a > 0) & (duty_b > 0)
        if both.any():
            k = int(np.argmax(both))
            raise ParameterError(
                f"valve_a_duty and valve_b_duty are both open at sample {k} "
                f"({int(duty_a[k])}, {int(duty_b[k])}); the comparator never opens both"
            )
        model, x_m, p_pa = self._initial(position_mm, load_kg, orientation, p1_mpa)
        n = duty_a.size
        state = (x_m, 0.0, p_pa, 0.0, 0.0)
        rows = [state]
        # The loop of Rig.run (one _advance per sample), on a private model and
        # state so the rig's own episode and noise stream are left alone.
        saved = self._model, self._state, self._k
        try:
            self._model, self._state, self._k = model, state, 0
            advance = self._advance
            for da, db in zip(duty_a[:-1].tolist(), duty_b[:-1].tolist()):
                advance(da, db)
                rows.append(self._state)
        finally:
            self._model, self._state, self._k = saved
        x, v, p = np.array(rows)[:, :3].T
        arrays = (np.round(np.arange(n) * self.ts_s, 9), x * 1e3, v * 1e3, (p - model.patm) * 1e-6)
        for a in arrays:
            a.setflags(write=False)
        return Trajectory(*arrays)

    def force_n(self, p1_mpa):
        """Force from the chamber-1 pressure, eq. (17): F = P1·A1 − P2·A2.

        Parameters
        ----------
        p1_mpa : float or array_like
            Chamber-1 gauge pressure, MPa (as in :class:`Measurement`).

        Returns
        -------
        float or numpy.ndarray
            Net pneumatic force on the piston, N (positive extends the rod).
            With gauge pressures this includes the atmosphere on the rod area.

        Examples
        --------
        >>> rig = Rig()
        >>> round(rig.force_n(0.0), 1), round(rig.force_n(0.6), 1)
        (-633.3, 120.6)
        """
        p = self.params
        f = 1e6 * (np.asarray(p1_mpa, dtype=float) * p.area1_m2
                   - p.chamber2_pressure_mpa * p.area2_m2)
        return float(f) if f.ndim == 0 else f

    @property
    def state(self) -> dict[str, float]:
        """True (noise-free) state: position_mm, velocity_mm_s, p1_mpa (gauge), openings."""
        if self._model is None:
            raise RigParameterError("Rig.state read before Rig.reset")
        x, v, p, a1, a2 = self._state
        return {
            "position_mm": x * 1e3,
            "velocity_mm_s": v * 1e3,
            "p1_mpa": (p - self._model.patm) * 1e-6,
            "p1_abs_pa": p,
            "valve_a_opening": a1,
            "valve_b_opening": a2,
            "chamber1_volume_m3": self._model.V0 + self._model.A1 * x,
        }

    # ------------------------------------------------------------ internals
    def _initial(self, position_mm, load_kg, orientation, p1_mpa) -> tuple[_Model, float, float]:
        """Checked initial state: the load case's model, x (m) and p1 (absolute Pa)."""
        return initial_state(self.params, position_mm=position_mm, load_kg=load_kg,
                             orientation=orientation, p1_mpa=p1_mpa)

    def _advance(self, duty_a: int, duty_b: int) -> None:
        """Integrate one sample with the valve duties held."""
        model = self._model
        ts = self.ts_s
        n = self._n_sub
        if self.valve_mode == "averaged" or (duty_a in (0, DUTY_MAX) and duty_b in (0, DUTY_MAX)):
            # A duty of 0 or 255 is a constant command in both modes.
            state = model.advance(self._state, duty_a / DUTY_MAX, duty_b / DUTY_MAX, ts, n)
        else:
            state = self._state
            t0 = self._k * ts
            for start, end, on in _pwm_segments(t0, ts, self._carrier_period_s,
                                                max(duty_a, duty_b) / DUTY_MAX):
                dur = end - start
                n_seg = max(1, math.ceil(dur / ts * n - 1e-9))
                c1 = 1.0 if (on and duty_a) else 0.0
                c2 = 1.0 if (on and duty_b) else 0.0
                state = model.advance(state, c1, c2, dur, n_seg)
        self._state = state
        self._k += 1

    def _measure(self, duty_a: int, duty_b: int) -> Measurement:
        """Sensor models: encoder pitch; pressure noise and DAQ quantisation."""
        x, _, p, _, _ = self._state
        if self._inv_res:
            pos = round(x * 1e3 * self._inv_res) / self._inv_res
        else:
            pos = x * 1e3
        if self._i_noise == _NOISE_BLOCK:
            self._noise = next(self._noise_blocks).tolist()
            self._i_noise = 0
        noisy = (p - self._model.patm) * 1e-6 + self._noise_mpa * self._noise[self._i_noise]
        self._i_noise += 1
        counts = min(max(round(noisy / self._p_lsb), 0), self._p_max_counts)
        return Measurement(
            position_mm=pos,
            p1_mpa=counts * self._p_lsb,
            valve_a_duty=duty_a,
            valve_b_duty=duty_b,
            time_s=round(self._k * self.ts_s, 9),
        )


def initial_state(params: RigParameters, *, position_mm, load_kg, orientation,
                  p1_mpa) -> tuple[_Model, float, float]:
    """Checked initial state of a rig at rest: the load case's model, x (m) and p1 (absolute Pa).

    The one definition of :meth:`Rig.reset`'s initial state, which the batched
    twin (:mod:`pneusid.rig.batch`) uses per scenario.
    """
    x_mm = v.real(position_mm, "position_mm (mm)", minimum=0.0, maximum=params.stroke_mm)
    load = v.real(load_kg, "load_kg (kg)", minimum=0.0)
    v.choice(orientation, "orientation", ORIENTATIONS)
    model = _Model(params, load_kg=load, vertical=orientation == "vertical")
    if p1_mpa is None:
        if x_mm == 0.0:
            return model, 0.0, model.patm
        return model, x_mm * 1e-3, min(max(model.balance_pressure_pa(), model.patm), model.ps)
    g = v.real(p1_mpa, "p1_mpa (MPa, gauge)", minimum=0.0, maximum=params.supply_pressure_mpa)
    return model, x_mm * 1e-3, model.patm + g * 1e6


def sensor_constants(params: RigParameters) -> tuple[float, float, int, float]:
    """The sensor models' constants: (1/encoder pitch or 0, pressure LSB MPa, top count, noise SD MPa).

    Shared by :meth:`Rig._measure` and the batched twin's measurement.
    """
    inv_res = 1.0 / params.position_resolution_mm if params.position_resolution_mm else 0.0
    return (inv_res, params.pressure_full_scale_mpa / 2**params.daq_bits, 2**params.daq_bits - 1,
            params.pressure_noise_kpa * 1e-3)


def noise_stream(seed: int, *, block: int = _NOISE_BLOCK):
    """The pressure-sensor noise of a rig seeded `seed`: standard normals, `block` at a time.

    ``Rig.reset`` restarts it; measurement i (i = 0 at ``reset``) adds SD × the
    i-th value. A generator of arrays of `block` standard normals from
    ``np.random.default_rng(seed)`` -- one definition for ``Rig`` and the
    batched twin, so both read the same numbers.
    """
    rng = np.random.default_rng(seed)
    while True:
        yield rng.standard_normal(block)


def _check_signal(signal) -> np.ndarray:
    """A 1-D float array of at least two finite commands within -255..255."""
    u = v.signal(signal, "u_pwm_signal")
    bad = ~(np.abs(u) <= PWM_LIMIT)
    if bad.any():
        i = int(np.argmax(bad))
        raise ParameterError(
            f"u_pwm_signal[{i}] must be a PWM command in -255..255; got {float(u[i])!r}"
        )
    return u


def _check_duties(duties, name: str) -> np.ndarray:
    """A 1-D int array of at least two 8-bit duties (0..255)."""
    d = v.signal(duties, name)
    bad = (d < 0) | (d > DUTY_MAX) | (d != np.round(d))
    if bad.any():
        i = int(np.argmax(bad))
        raise ParameterError(f"{name}[{i}] must be an integer duty in 0..{DUTY_MAX}; got {float(d[i])!r}")
    return d.astype(np.int64)


def _pwm_segments(t0: float, ts: float, period: float, on_fraction: float):
    """Constant-command segments of [t0, t0+ts) under a sawtooth PWM.

    The carrier ramps 0 → 255 over each period starting at multiples of
    `period`; the valve is on while the carrier is below the duty, i.e. during
    the first `on_fraction` of each period. Yields (start, end, on).
    """
    t_end = t0 + ts
    k = math.floor(t0 / period + 1e-9)
    t = t0
    while t < t_end - 1e-12:
        c0 = k * period
        t_off = c0 + on_fraction * period
        t_next = c0 + period
        if t < t_off:
            end = min(t_off, t_end)
            if end > t + 1e-12:
                yield t, end, True
            t = end
        if t < t_end - 1e-12 and t >= t_off - 1e-12:
            end = min(t_next, t_end)
            if end > t + 1e-12:
                yield t, end, False
            t = end
        k += 1
