"""The batched twin: many simulated rigs stepped at once, in compiled code.

:class:`BatchRig` holds N rigs -- each with its own :class:`RigParameters`,
payload, mounting and sensor-noise seed -- as arrays, and advances all of them
one sample at a time. It has the shape of :class:`pneusid.rig.Plant` over
arrays: ``reset(...)`` returns the first :class:`BatchMeasurement`,
``step(u_pwm)`` applies one command per rig for one sample and returns the
readings at its end.

Rig i of a batch is, bit for bit, ``Rig(params[i], seed=seeds[i])`` reset
with the same arguments and stepped with the same commands
(``tests/test_rig_batch.py``). There is one sub-step, the scalar twin's
:func:`pneusid.rig.physics._substeps`: a sample of the batch is
:func:`pneusid.rig.physics._advance_rigs` (that function called for every
rig) compiled by numba from the same source, with the derived constants of
the scalar model itself (:meth:`~pneusid.rig.physics._Model.substep_args`);
the initial state, sensor constants and noise stream are those of the scalar
twin too (:func:`~pneusid.rig.simulator.initial_state`,
:func:`~pneusid.rig.simulator.sensor_constants`,
:func:`~pneusid.rig.simulator.noise_stream`). Why compiled and not NumPy: the
sub-step is a few dozen scalar operations and branches, which as NumPy calls
over the rigs cost about a hundred array passes per sub-step and missed the
speed target (20× a loop over ``Rig.step`` for Monte Carlo robust tuning,
``benchmarks/bench_montecarlo.py``); why the compiled code gives the scalar's
bits is said in :mod:`pneusid.rig.physics`. Only the averaged valve model is
batched: the switching model integrates segment by segment between PWM edges
that differ from rig to rig.

The kernel is compiled on first use and cached on disk (numba
``cache=True``, beside :mod:`pneusid.rig.physics`, whose edits invalidate
it); the rigs are stepped on one thread, so the results do not depend on the
machine's thread count.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pneusid import _validate as v
from pneusid.constants import DUTY_MAX, PWM_LIMIT
from pneusid.errors import ParameterError, RigParameterError
from pneusid.rig import physics
from pneusid.rig.parameters import RigParameters
from pneusid.rig.simulator import initial_state, noise_stream, sensor_constants

__all__ = ["BatchMeasurement", "BatchRig"]


@dataclass(frozen=True)
class BatchMeasurement:
    """One reading of every rig of a batch (the arrays of N :class:`Measurement`).

    Attributes
    ----------
    position_mm, p1_mpa : numpy.ndarray, shape (N,)
        Encoder position (quantised) and chamber-1 gauge pressure (noise,
        DAQ quantisation), as :class:`pneusid.rig.Measurement`.
    valve_a_duty, valve_b_duty : numpy.ndarray of int64, shape (N,)
        Duties applied during the sample that just ended.
    time_s : float
        Time of the reading since ``reset`` (the same for every rig).
    """

    position_mm: np.ndarray
    p1_mpa: np.ndarray
    valve_a_duty: np.ndarray
    valve_b_duty: np.ndarray
    time_s: float


def _per_rig(value, name: str, n: int) -> list:
    """A scalar for every rig, or a sequence of exactly `n` values (one per rig)."""
    if isinstance(value, str) or np.ndim(value) == 0:
        return [value] * n
    items = list(value)
    if len(items) != n:
        raise ParameterError(f"{name} must be one value or {n} values (one per rig); got {len(items)}")
    return items


class BatchRig:
    """N digital twins of the paper's cylinder, stepped together (averaged valves).

    Parameters
    ----------
    params : RigParameters or sequence of RigParameters
        One parameter set per rig (a single one for every rig needs `n_rigs`
        from `seeds`). Sample time and sub-steps must be the same for all.
    seeds : int or sequence of int, keyword-only
        Sensor-noise seed of each rig, as :class:`pneusid.rig.Rig`'s `seed`;
        one int seeds every rig alike.
    valve_mode : {"averaged"}, keyword-only
        Only the averaged valves are batched (see the module docstring).

    Attributes
    ----------
    n_rigs : int
    ts_s : float
        Sample time (s), common to all rigs.
    params : tuple of RigParameters

    Raises
    ------
    pneusid.errors.ParameterError
        No rigs, seeds of the wrong count or negative, a valve mode other than
        "averaged".
    pneusid.errors.ParameterTypeError
        A parameter set that is not a :class:`RigParameters`.
    pneusid.errors.RigParameterError
        Rigs with different sample times or sub-steps.

    Examples
    --------
    Two rigs, the second carrying 10 kg vertically, both pushed with +255:

    >>> import numpy as np
    >>> from pneusid.rig import Rig
    >>> batch = BatchRig(RigParameters(), seeds=[0, 0])
    >>> first = batch.reset(load_kg=[0.0, 10.0], orientation=["horizontal", "vertical"])
    >>> for _ in range(100):
    ...     m = batch.step(np.full(2, 255.0))
    >>> bool(m.position_mm[0] > m.position_mm[1])
    True
    >>> rig = Rig()
    >>> _ = rig.reset()
    >>> for _ in range(100):
    ...     one = rig.step(255.0)
    >>> bool(one.position_mm == m.position_mm[0])  # the same rig, bit for bit
    True
    """

    def __init__(self, params, *, seeds=0, valve_mode: str = "averaged") -> None:
        v.choice(valve_mode, "valve_mode (of the batched twin)", ("averaged",))
        if isinstance(params, RigParameters):
            n = 1 if np.ndim(seeds) == 0 else len(seeds)
            params = [params] * n
        params = tuple(params)
        if not params:
            raise ParameterError("params must hold at least one RigParameters; got none")
        for i, p in enumerate(params):
            v.instance(p, f"params[{i}]", RigParameters)
        self.params = params
        self.n_rigs = len(params)
        self.seeds = tuple(v.seed(s, f"seeds[{i}]") for i, s in enumerate(_per_rig(seeds, "seeds", self.n_rigs)))
        self.ts_s = params[0].ts_s
        self._n_sub = params[0].substeps
        for i, p in enumerate(params):
            if p.ts_s != self.ts_s or p.substeps != self._n_sub:
                raise RigParameterError(
                    f"params[{i}] has ts_s={p.ts_s!r}, substeps={p.substeps!r}; every rig of a batch "
                    f"must have those of params[0] (ts_s={self.ts_s!r}, substeps={self._n_sub!r})"
                )
        sensors = np.array([sensor_constants(p) for p in params], dtype=float).T.copy()
        self._inv_res, self._p_lsb, self._p_max_counts, self._noise_sd = sensors
        self._reset_done = False

    # ------------------------------------------------------------------ API
    def reset(self, *, position_mm=0.0, load_kg=0.0, orientation="horizontal",
              p1_mpa=None) -> BatchMeasurement:
        """Put every rod at rest and return the first readings (as :meth:`Rig.reset`).

        Parameters
        ----------
        position_mm, load_kg, orientation, p1_mpa : keyword-only
            As for :meth:`pneusid.rig.Rig.reset`; each one value for every
            rig or a sequence of one value per rig.

        Returns
        -------
        BatchMeasurement
            The readings at time 0 (duties 0).

        Raises
        ------
        pneusid.errors.ParameterError
            A bad value (the message names it, as :meth:`Rig.reset` does, and
            the rig's index), or a sequence of the wrong length.
        """
        n = self.n_rigs
        pos = _per_rig(position_mm, "position_mm", n)
        load = _per_rig(load_kg, "load_kg", n)
        orient = _per_rig(orientation, "orientation", n)
        p1 = _per_rig(p1_mpa, "p1_mpa", n)
        models, x0, p0 = [], [], []
        for i in range(n):
            try:
                model, x_m, p_pa = initial_state(self.params[i], position_mm=pos[i], load_kg=load[i],
                                                 orientation=orient[i], p1_mpa=p1[i])
            except ParameterError as exc:
                raise type(exc)(f"rig {i}: {exc}") from None
            models.append(model)
            x0.append(x_m)
            p0.append(p_pa)
        self.load_kg = np.array([float(x) for x in load])
        self.orientation = tuple(orient)
        self._set_constants(models)
        self._x = np.array(x0, dtype=float)
        self._v = np.zeros(n)
        self._p = np.array(p0, dtype=float)
        self._a1 = np.zeros(n)  # valve openings: inlet (supply -> chamber 1)
        self._a2 = np.zeros(n)  # and outlet (chamber 1 -> atmosphere)
        self._k = 0
        self._noise = _NoiseTable(self.seeds)
        self._reset_done = True
        zero = np.zeros(n, dtype=np.int64)
        return self._measure(zero, zero)

    def step(self, u_pwm) -> BatchMeasurement:
        """Apply one command per rig for one sample; return the readings at its end.

        Parameters
        ----------
        u_pwm : array_like, shape (N,)
            Commands in PWM counts, -255..255 (the appendix comparator makes
            them duties, as :meth:`pneusid.rig.Rig.step`).

        Returns
        -------
        BatchMeasurement

        Raises
        ------
        pneusid.errors.ParameterError
            A command NaN, infinite or outside -255..255 (naming the rig), or
            the wrong number of commands; the state does not change.
        RigParameterError
            ``reset`` was never called.
        """
        if not self._reset_done:
            raise RigParameterError("BatchRig.step called before BatchRig.reset")
        u = v.vector(u_pwm, "u_pwm", size=self.n_rigs, finite=False)
        bad = ~(np.abs(u) <= PWM_LIMIT)
        if bad.any():
            i = int(np.argmax(bad))
            raise ParameterError(f"u_pwm[{i}] (rig {i}) must be a PWM command in -255..255; got {float(u[i])!r}")
        return self.step_checked(u)

    def step_checked(self, u: np.ndarray) -> BatchMeasurement:
        """:meth:`step` for commands already known finite and within ±255 (a saturated law's).

        The batched closed loop (:mod:`pneusid.montecarlo`) calls this: its
        law saturates every command, so the per-sample check would only cost.
        """
        # The appendix comparator (pneusid.excitation.comparator_duties):
        # duty = floor(|u| + 0.5), half away from zero, to valve A if u > 0, B if u < 0.
        d = np.floor(np.abs(u) + 0.5)
        zero = np.zeros_like(d)
        duty_a = np.where(u > 0, d, zero)
        duty_b = np.where(u < 0, d, zero)
        # Rig._advance: the command of each valve is duty / 255 (averaged mode).
        _kernel().advance_rigs(self._x, self._v, self._p, self._a1, self._a2, duty_a / DUTY_MAX,
                               duty_b / DUTY_MAX, self._K, self._n_sub, self._dt)
        self._k += 1
        return self._measure(duty_a.astype(np.int64), duty_b.astype(np.int64))

    @property
    def state(self) -> dict[str, np.ndarray]:
        """True (noise-free) state of every rig, as :attr:`Rig.state` (arrays of shape (N,))."""
        if not self._reset_done:
            raise RigParameterError("BatchRig.state read before BatchRig.reset")
        return {
            "position_mm": self._x * 1e3,
            "velocity_mm_s": self._v * 1e3,
            "p1_mpa": (self._p - self._patm) * 1e-6,
            "p1_abs_pa": self._p.copy(),
            "valve_a_opening": self._a1.copy(),
            "valve_b_opening": self._a2.copy(),
        }

    # ------------------------------------------------------------ internals
    def _set_constants(self, models) -> None:
        """The scalar models' sub-step constants as one array (26, N), one column per rig."""
        dt = self.ts_s / self._n_sub  # _Model.advance(duration_s=ts, n=substeps)
        self._dt = dt
        self._K = np.array([m.substep_args(dt) for m in models], dtype=float).T.copy()
        self._patm = np.array([m.patm for m in models])
        self._ps = np.array([m.ps for m in models])

    def _measure(self, duty_a: np.ndarray, duty_b: np.ndarray) -> BatchMeasurement:
        """The sensor models of Rig._measure for every rig (:func:`_read_sensors`)."""
        position_mm = np.empty(self.n_rigs)
        p1_mpa = np.empty(self.n_rigs)
        _kernel().read_sensors(self._x, self._p, self._patm, self._noise.take(self._k), self._noise_sd,
                               self._inv_res, self._p_lsb, self._p_max_counts, position_mm, p1_mpa)
        return BatchMeasurement(
            position_mm=position_mm,
            p1_mpa=p1_mpa,
            valve_a_duty=duty_a,
            valve_b_duty=duty_b,
            time_s=round(self._k * self.ts_s, 9),
        )


def _read_sensors(x, p, patm, noise, noise_sd, inv_res, p_lsb, p_max_counts, position_mm, p1_mpa):
    """:meth:`pneusid.rig.Rig._measure`'s sensor models for every rig, into `position_mm`, `p1_mpa`.

    Encoder: the position rounded (half to even, as Python's ``round``) to
    the pitch ``1/inv_res`` (none when ``inv_res`` is 0). Pressure: gauge
    pressure plus SD × this sample's noise, rounded to DAQ counts and held
    within ``0..p_max_counts``. Written as the scalar's operations in its
    order; a count rounded to ``-0.0`` is held at ``+0.0``, the scalar's
    integer 0. Run compiled by numba (:func:`_kernel`).
    """
    for i in range(x.shape[0]):
        pos = x[i] * 1e3
        if inv_res[i] != 0.0:
            pos = np.rint(pos * inv_res[i]) / inv_res[i]
        position_mm[i] = pos
        counts = np.rint(((p[i] - patm[i]) * 1e-6 + noise_sd[i] * noise[i]) / p_lsb[i])
        if not counts > 0.0:
            counts = 0.0
        elif counts > p_max_counts[i]:
            counts = p_max_counts[i]
        p1_mpa[i] = counts * p_lsb[i]


class _Kernels:
    """The compiled functions of the batched twin (see :func:`_kernel`)."""

    def __init__(self, advance_rigs, read_sensors) -> None:
        self.advance_rigs = advance_rigs
        self.read_sensors = read_sensors


@lru_cache(maxsize=1)
def _kernel() -> _Kernels:
    """The batched twin compiled by numba (once per process, cached on disk).

    ``advance_rigs`` is :func:`pneusid.rig.physics._advance_rigs`; the plain
    functions it calls are registered as compilable where they are (numba's
    ``register_jitable``), so the compiled twin runs their source as written.
    Its disk cache is keyed by ``physics.py``, which holds all of them, so an
    edit of any invalidates it (numba does not follow calls into other files).
    ``read_sensors`` is :func:`_read_sensors`, self-contained. numba is
    imported here, not with the module, so that reading scenarios costs no
    compiler. ``error_model="numpy"``: a float division is IEEE's (the
    sub-step never divides by zero; Python's check would cost a branch per
    division).
    """
    # numba: its compiler loaded when the batch kernel is first built (docstring)
    import numba
    from numba.extending import register_jitable

    options = {"error_model": "numpy"}
    for fn in (physics._forward_flow, physics._flow):
        register_jitable(**options)(fn)
    # Inlined into the loop over the rigs (numba IR): half the time of a call per rig and sub-step.
    register_jitable(inline="always", **options)(physics._substeps)
    return _Kernels(numba.njit(cache=True, **options)(physics._advance_rigs),
                    numba.njit(cache=True, **options)(_read_sensors))


class _NoiseTable:
    """The noise values of every rig, from each rig's own :func:`noise_stream`.

    Drawn :data:`_BLOCK` samples at a time per rig (not Rig's 4096: a thousand
    rigs would hold 32 MB): a generator's normals come out the same however
    they are split into calls (``tests/test_rig_batch.py`` checks it).
    """

    def __init__(self, seeds) -> None:
        self._streams = [noise_stream(s, block=_BLOCK) for s in seeds]
        self._first = -_BLOCK
        self._table = np.empty((0, len(seeds)))

    def take(self, k: int) -> np.ndarray:
        """The noise of measurement k of every rig, shape (N,); k counts up from 0."""
        if k >= self._first + _BLOCK:
            self._table = np.array([next(s) for s in self._streams]).T  # (_BLOCK, N)
            self._first += _BLOCK
        return self._table[k - self._first]


#: Noise samples drawn per rig at a time by the batched twin.
_BLOCK = 256
