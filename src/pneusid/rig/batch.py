"""The batched twin: many simulated rigs stepped at once, NumPy over the rigs.

:class:`BatchRig` holds N rigs -- each with its own :class:`RigParameters`,
payload, mounting and sensor-noise seed -- as arrays, and advances all of them
by one vectorised sub-step at a time. It has the shape of
:class:`pneusid.rig.Plant` over arrays: ``reset(...)`` returns the first
:class:`BatchMeasurement`, ``step(u_pwm)`` applies one command per rig for one
sample and returns the readings at its end.

Rig i of a batch is, bit for bit, ``Rig(params[i], seed=seeds[i])`` reset
with the same arguments and stepped with the same commands
(``tests/test_rig_batch.py``): every sub-step is the sub-step of
:meth:`pneusid.rig.physics._Model.advance` written as the same IEEE-754
operations in the same order on arrays, branches as masks, and the derived
constants, initial state, sensor constants and noise stream are those of the
scalar twin itself (:class:`~pneusid.rig.physics._Model`,
:func:`~pneusid.rig.simulator.initial_state`,
:func:`~pneusid.rig.simulator.sensor_constants`,
:func:`~pneusid.rig.simulator.noise_stream`). Why two sub-steps exist: the
scalar one runs one rig 1000× real time in the DAQ-shaped loop (a NumPy call
on a five-number state costs more than its arithmetic), this one runs a
thousand rigs of a Monte Carlo study per NumPy call
(``benchmarks/bench_montecarlo.py``). Only the averaged valve model is
batched: the switching model integrates segment by segment between PWM edges
that differ from rig to rig.

Two functions are not computed by NumPy here, because NumPy's results differ
from the scalar twin's in the last bit: the Stribeck term's ``exp`` (NumPy's
SIMD ``exp`` is not glibc's) is evaluated with ``math.exp`` on the rigs that
need it (sliding slower than 6 Stribeck velocities; :func:`_exp`), and the valve lag's
``1 − exp(−dt/τ)`` comes from the scalar model per rig. Square roots are
``numpy.sqrt``, correctly rounded like ``math.sqrt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

from pneusid import _validate as _v
from pneusid.constants import DUTY_MAX, PWM_LIMIT
from pneusid.errors import ParameterError, RigParameterError
from pneusid.rig.parameters import RigParameters
from pneusid.rig.physics import _CLOSED, _SETTLED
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
        _v.choice(valve_mode, "valve_mode (of the batched twin)", ("averaged",))
        if isinstance(params, RigParameters):
            n = 1 if np.ndim(seeds) == 0 else len(seeds)
            params = [params] * n
        params = tuple(params)
        if not params:
            raise ParameterError("params must hold at least one RigParameters; got none")
        for i, p in enumerate(params):
            _v.instance(p, f"params[{i}]", RigParameters)
        self.params = params
        self.n_rigs = len(params)
        self.seeds = tuple(_v.seed(s, f"seeds[{i}]") for i, s in enumerate(_per_rig(seeds, "seeds", self.n_rigs)))
        self.ts_s = params[0].ts_s
        self._n_sub = params[0].substeps
        for i, p in enumerate(params):
            if p.ts_s != self.ts_s or p.substeps != self._n_sub:
                raise RigParameterError(
                    f"params[{i}] has ts_s={p.ts_s!r}, substeps={p.substeps!r}; every rig of a batch "
                    f"must have those of params[0] (ts_s={self.ts_s!r}, substeps={self._n_sub!r})"
                )
        sensors = np.array([sensor_constants(p) for p in params], dtype=float).T
        self._inv_res, self._p_lsb, self._p_max_counts, self._noise_sd = sensors
        self._quantise = self._inv_res != 0.0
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
        self._x = np.array(x0)
        self._v = np.zeros(n)
        self._p = np.array(p0)
        self._a = np.zeros((2, n))  # valve openings a1 (inlet), a2 (outlet)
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
        u = _v.vector(u_pwm, "u_pwm", size=self.n_rigs, finite=False)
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
        self._advance(np.stack([duty_a / DUTY_MAX, duty_b / DUTY_MAX]))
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
            "valve_a_opening": self._a[0].copy(),
            "valve_b_opening": self._a[1].copy(),
        }

    # ------------------------------------------------------------ internals
    def _set_constants(self, models) -> None:
        """The scalar models' constants as arrays (one column per rig)."""
        def col(name):
            return np.array([getattr(m, name) for m in models])

        dt = self.ts_s / self._n_sub  # _Model.advance(duration_s=ts, n=substeps)
        self._dt = dt
        g_open, g_close, dt_m, damp = np.array([m.substep_constants(dt) for m in models]).T
        self._g_open = np.stack([g_open, g_open])
        self._g_close = np.stack([g_close, g_close])
        self._dt_m, self._damp = dt_m, damp
        self._A1, self._V0, self._L = col("A1"), col("V0"), col("L")
        self._f_const = col("f_gravity") - col("f_chamber2")
        self._patm, self._ps, self._RT = col("patm"), col("ps"), col("RT")
        self._a_in, self._a_out, self._a_vol = col("a_in"), col("a_out"), col("a_vol")
        self._Fc, self._Fs, self._vs = col("Fc"), col("Fs"), col("vs")
        self._dF = self._Fs - self._Fc
        self._nk = -self._a_out * col("k_leak")  # the leak's -a_out * k_leak, left to right
        # Row 0 is valve 1 (inlet, supply -> chamber), row 1 valve 2 (outlet,
        # chamber -> atmosphere): their forward flows are one computation on
        # (2, N) arrays, upstream pressure pu = (ps, p), downstream pd = (p, patm).
        self._k2 = np.stack([col("k1"), col("k2")])
        self._b2 = np.stack([col("b1"), col("b2")])
        self._omb2 = 1.0 - self._b2
        self._phi2 = np.stack([col("phi1"), col("phi2")])
        self._r_lam2 = np.stack([col("r_lam")] * 2)
        self._omr2 = 1.0 - self._r_lam2
        self._alpha2 = np.stack([self._a_in, self._a_out])
        self._pu = np.stack([self._ps, np.zeros(len(models))])
        self._pd = np.stack([np.zeros(len(models)), self._patm])

    def _advance(self, c: np.ndarray) -> None:
        """Integrate one sample with the valve commands `c` (2, N) held: _Model.advance on arrays."""
        with np.errstate(invalid="ignore"):  # NaN only in branches a mask leaves unselected
            self._x, self._v, self._p, self._a = self._substeps(c, self._x, self._v, self._p, self._a)
        self._k += 1

    def _substeps(self, c, x, v, p, a):
        """The sub-steps of one sample (_Model.advance's loop, same operations, same order)."""
        count = np.count_nonzero  # "any" for a mask, and cheaper than .any()
        where = np.where
        dt, dt_m, damp = self._dt, self._dt_m, self._damp
        A1, V0, L, f_const = self._A1, self._V0, self._L, self._f_const
        patm, ps, RT, a_vol = self._patm, self._ps, self._RT, self._a_vol
        Fc, Fs, vs, dF, nk = self._Fc, self._Fs, self._vs, self._dF, self._nk
        a_in, a_out = self._a_in, self._a_out
        k2, b2, omb2, phi2, r_lam2, omr2, alpha2 = (self._k2, self._b2, self._omb2, self._phi2,
                                                    self._r_lam2, self._omr2, self._alpha2)
        pu, pd = self._pu, self._pd
        openings = self._valve_openings(c, a)
        a = a.copy()
        a_flat = a.reshape(-1)
        for k in range(self._n_sub):
            # --- valves (precomputed for the sample, see _valve_openings) ---
            if openings is not None:
                a_flat[openings[0]] = openings[1][k]

            # --- mechanics (eq. 17 force, Stribeck friction, stiction) ---
            f = (p - patm) * A1 + f_const
            stuck = v == 0.0
            s = v / vs
            level = Fc
            hump = np.flatnonzero((np.abs(s) < 6.0) & ~stuck)
            if hump.size:
                sh = s[hump]
                level = Fc.copy()
                level[hump] = Fc[hump] + dF[hump] * _exp(-sh * sh)
            vn = (v + dt_m * (f - np.copysign(level, v))) * damp
            v_new = where(vn * v <= 0.0, 0.0, vn)  # crossing zero: stick (Karnopp)
            if count(stuck):
                brk = stuck & (np.abs(f) > Fs)
                if count(brk):
                    # Not into a stop: ((x <= 0 and f < 0) or (x >= L and f > 0)) is
                    # false; with |f| > Fs >= 0, f is not 0, so that is this.
                    brk &= where(f < 0.0, x > 0.0, x < L)
                    v_new = where(brk, dt_m * (f - np.copysign(Fs, f)) * damp, v_new)  # breakaway
            v = v_new
            x = x + dt * v
            # End stops: x clamped, the velocity into the stop set to 0. A rod
            # resting on a stop (v == 0, x == 0 or L) is left as it is, which is
            # what the scalar's clamp does to it.
            edge = ((x <= 0.0) | (x >= L)) & (v != 0.0)
            if count(edge):
                lo = edge & (x <= 0.0)
                hi = edge & ~lo  # the scalar's `elif`
                x = where(lo, 0.0, where(hi, L, x))
                v = where((lo & (v < 0.0)) | (hi & (v > 0.0)), 0.0, v)

            # --- chamber 1 (Richer & Hurmuzlu eq. 12, ISO 6358 valves) ---
            # The terms in the scalar's order: leak, valve 1 (forward, or back
            # flow when P1 is above the supply), valve 2 (forward, or back flow
            # when P1 is below atmosphere). Adding 0.0 where a term is absent
            # leaves mdot's value as the scalar's (only a zero's sign can differ,
            # and p + dt*(±0)/vol is p). Back flows are rare and computed on
            # those rigs only.
            mdot = nk * (p - patm)
            pu[1] = p
            pd[0] = p
            q = _forward_flow(pu, pd, k2, b2, omb2, phi2, r_lam2, omr2)
            t = where((pd < pu) & (a > _CLOSED), alpha2 * a * q, 0.0)
            mdot += t[0]   # inlet: mdot += a_in a1 q
            back = p > ps
            if count(back):
                i = np.flatnonzero(back)
                qi = _forward_flow(p[i], ps[i], k2[0, i], b2[0, i], omb2[0, i], phi2[0, i],
                                   r_lam2[0, i], omr2[0, i])
                mdot[i] += a_out[i] * -qi  # a_out * _flow(ps, p) = a_out * -q(p -> ps)
            mdot -= t[1]   # outlet: mdot -= a_out a2 q
            back = p < patm
            if count(back):
                i = np.flatnonzero(back)
                qi = _forward_flow(patm[i], p[i], k2[1, i], b2[1, i], omb2[1, i], phi2[1, i],
                                   r_lam2[1, i], omr2[1, i])
                mdot[i] += a_in[i] * qi
            vol = V0 + A1 * x
            p = p + dt * (RT * mdot - a_vol * p * A1 * v) / vol
        return x, v, p, a

    def _valve_openings(self, c, a):
        """Every sub-step's opening of the valves that move this sample, or None if none moves.

        A valve's lag ``a += (c − a) g`` (snapped onto c within 1e-12) depends on
        nothing but its own opening and held command, so the sample's openings
        are computed before the sub-steps, on the valves not yet at their
        command (the others' update is ``a + 0·g = a``). Returns (flat indices
        into the (2, N) openings, array (substeps, n_moving)).

        The lag gain is chosen by the sign of c − a at the start of the sample:
        within a sample an opening moves toward its held command and never
        crosses it (a step is a fraction g ≤ 1 of the distance, and an opening
        within 1e-12 of it is snapped onto it and stays), so the scalar's
        per-sub-step choice ``g_open if c > a else g_close`` is this one.
        """
        moving = np.flatnonzero(a.reshape(-1) != c.reshape(-1))
        if not moving.size:
            return None
        am = a.reshape(-1)[moving]
        cm = c.reshape(-1)[moving]
        g = np.where(cm > am, self._g_open.reshape(-1)[moving], self._g_close.reshape(-1)[moving])
        table = np.empty((self._n_sub, moving.size))
        for k in range(self._n_sub):
            am = am + (cm - am) * g
            am = np.where(np.abs(am - cm) < _SETTLED, cm, am)
            table[k] = am
        return moving, table

    def _measure(self, duty_a: np.ndarray, duty_b: np.ndarray) -> BatchMeasurement:
        """Sensor models of Rig._measure on arrays: encoder pitch; pressure noise and DAQ counts."""
        pos = self._x * 1e3
        if self._quantise.any():
            # round() of the scalar is round-half-even, as np.rint.
            q = np.rint(pos * self._inv_res) / np.where(self._quantise, self._inv_res, 1.0)
            pos = np.where(self._quantise, q, pos)
        noisy = (self._p - self._patm) * 1e-6 + self._noise_sd * self._noise.take(self._k)
        counts = np.minimum(np.maximum(np.rint(noisy / self._p_lsb), 0.0), self._p_max_counts)
        return BatchMeasurement(
            position_mm=pos,
            p1_mpa=counts * self._p_lsb,
            valve_a_duty=duty_a,
            valve_b_duty=duty_b,
            time_s=round(self._k * self.ts_s, 9),
        )


def _forward_flow(pu, pd, k, b, omb, phi, r_lam, omr):
    """ISO 6358 flow from `pu` to `pd` (pd <= pu where used), as physics._flow writes it.

    The three regimes of ``_flow``, each with its operations in its order:
    choked ``k pu``, subsonic ``k pu sqrt(1 − s²)``, laminar
    ``k pu φ(r_lam) (1 − r) / (1 − r_lam)``; `omb` is 1 − b, `omr` 1 − r_lam.
    """
    r = pd / pu
    kpu = k * pu
    sq = (r - b) / omb
    q = kpu * np.sqrt(1.0 - sq * sq)  # NaN outside the subsonic range, never selected there
    lam = r > r_lam
    if np.count_nonzero(lam):
        q = np.where(lam, kpu * phi * (1.0 - r) / omr, q)
    return np.where(r <= b, kpu, q)


def _exp(z: np.ndarray) -> np.ndarray:
    """``math.exp`` of every entry, bit for bit (the scalar twin's exp).

    NumPy's real ``exp`` is its own SIMD code and differs from the C
    library's in the last bit; its complex ``exp`` calls the C library's
    ``cexp``, whose real part at a zero imaginary part is ``exp`` itself -- a
    compiled loop 4× faster than mapping ``math.exp``. That is checked once
    per process against ``math.exp`` (:func:`_complex_exp_is_libm`); where it
    does not hold, ``math.exp`` is mapped.
    """
    if _complex_exp_is_libm():
        return np.exp(z.astype(complex)).real
    return np.fromiter(map(math.exp, z.tolist()), float, z.size)


@lru_cache(maxsize=1)
def _complex_exp_is_libm() -> bool:
    """Whether NumPy's complex exp gives ``math.exp`` on the real axis (the Stribeck range, edges)."""
    z = np.concatenate([-np.linspace(0.0, 36.0, 4001), -np.random.default_rng(0).uniform(0.0, 36.0, 4000),
                        [-0.0, -1e-300, -1e-17, -745.0, -746.0]])
    return bool(np.array_equal(np.exp(z.astype(complex)).real, [math.exp(t) for t in z.tolist()]))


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
