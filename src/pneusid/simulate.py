"""Closed-loop simulation: a controller against the linear model or the rig.

Two paths:

* :func:`closed_loop` runs one runtime controller (``pneusid.controllers``:
  PI, PFC, PFC-O) against a plant with the ``Plant`` shape -- ``reset(...)``,
  ``step(u_pwm) -> Measurement``, ``ts_s`` -- which both :class:`LinearPlant`
  (the identified model, eq. 1/2) and :class:`pneusid.rig.Rig` (the
  simulator) have, the same shape a real DAQ adapter has. It returns a
  :class:`pneusid.logs.RunLog` in the raw-log format (closed-loop kind,
  provenance "simulated"), so reading and plotting code serves simulated and
  measured runs alike.
* :func:`pfco_batch` runs many PFC-O designs at once on the linear model
  (numpy over designs, one loop over samples), for the tuning grid.

Timing convention (both paths): at sample k the plant's output y(k) is
measured, the controller computes the saturated u(k) from y(k) and r(k), and
u(k) is applied over [k Ts, (k+1) Ts) (zero-order hold). Row k of a log holds
time k Ts, u(k), the valve duties of u(k), y(k), p1(k) and r(k).
"""

from __future__ import annotations

import math

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from pneusid import _validate as v
from pneusid import law
from pneusid.constants import ORIENTATIONS, PWM_LIMIT, TS_S
from pneusid.errors import ParameterError
from pneusid.excitation import comparator_duties
from pneusid.logs import ManifestEntry, Provenance, RunLog, make_frame
from pneusid.pfc import realize
from pneusid.rig import SIMULATOR_VERSION, Measurement, parameters_hash

__all__ = [
    "LinearPlant",
    "BatchRun",
    "single_step",
    "multi_step",
    "closed_loop",
    "pfco_batch",
    "MULTI_STEP_LEVELS_MM",
    "NOMINAL_P1_MPA",
]

#: Setpoint levels of :func:`multi_step` (mm). The paper's figs. 13 and 15 show
#: an 18 s multi-step profile but the text gives no levels; these cover the
#: middle of the 200 mm stroke, up and down, in six 3 s segments.
MULTI_STEP_LEVELS_MM = (50.0, 100.0, 150.0, 100.0, 50.0, 100.0)

#: Chamber-1 pressure written in the ``p1_mpa`` column of runs on the linear
#: model, which has no pressure state: the 0.6 MPa at which chamber 2 is held
#: by its regulator, a constant placeholder so the log stays valid. Not a prediction.
NOMINAL_P1_MPA = 0.6


# --------------------------------------------------------------------------- checks
def _n_samples(duration_s, ts_s) -> int:
    d = v.positive(duration_s, "duration_s")
    n = int(round(d / ts_s))
    if n < 2:
        raise ParameterError(f"duration_s = {d} s at ts_s = {ts_s} s gives fewer than 2 samples")
    return n


# --------------------------------------------------------------------------- profiles
def single_step(amplitude_mm: float = 100.0, *, duration_s: float = 5.0, ts_s: float = TS_S,
                initial_mm: float = 0.0) -> np.ndarray:
    """Setpoint of a single step at t = 0 (the paper's 5 s step responses).

    Parameters
    ----------
    amplitude_mm : float
        Step size (mm); the setpoint is ``initial_mm + amplitude_mm`` throughout.
    duration_s : float, keyword-only
        Length of the run (s); ``round(duration_s / ts_s)`` samples.
    ts_s : float, keyword-only
        Sample time (s).
    initial_mm : float, keyword-only
        Position before the step (mm).

    Returns
    -------
    ndarray, shape (n_samples,)
        Setpoint (mm) per sample.

    Examples
    --------
    >>> r = single_step(100.0, duration_s=0.05)
    >>> r
    array([100., 100., 100., 100., 100.])
    """
    ts = v.positive(ts_s, "ts_s")
    level = v.real(initial_mm, "initial_mm") + v.real(amplitude_mm, "amplitude_mm")
    return np.full(_n_samples(duration_s, ts), level)


def multi_step(levels_mm=MULTI_STEP_LEVELS_MM, *, duration_s: float = 18.0,
               ts_s: float = TS_S) -> np.ndarray:
    """Setpoint of a multi-step run: `levels_mm` held for equal times.

    Parameters
    ----------
    levels_mm : sequence of float
        Successive setpoints (mm); default :data:`MULTI_STEP_LEVELS_MM`.
    duration_s : float, keyword-only
        Length of the whole run (s), 18 s as the paper's figs. 13 and 15.
    ts_s : float, keyword-only
        Sample time (s).

    Returns
    -------
    ndarray, shape (n_samples,)
        Setpoint (mm) per sample; segment j covers samples
        ``[j n / L, (j + 1) n / L)`` for L levels.

    Raises
    ------
    ParameterError
        No levels, or fewer than 2 samples per level.

    Examples
    --------
    >>> multi_step([10.0, 20.0], duration_s=0.04)
    array([10., 10., 20., 20.])
    """
    ts = v.positive(ts_s, "ts_s")
    levels = v.vector(levels_mm, "levels_mm")
    n = _n_samples(duration_s, ts)
    seg = (np.arange(n) * levels.size) // n
    if n < 2 * levels.size:
        raise ParameterError(f"{levels.size} levels need at least {2 * levels.size} samples; got {n}")
    return levels[seg]


# --------------------------------------------------------------------------- plants
class LinearPlant:
    """The identified linear model as a plant: x(k+1) = A x + B u, y = y0 + C x.

    It has the rig's ``Plant`` shape: :meth:`reset` returns the first
    :class:`pneusid.rig.Measurement`, :meth:`step` applies a command for one
    sample and returns the reading at its end. The model describes motion
    about the operating point it was identified at; :meth:`reset` sets that point (``position_mm``) as an output offset
    with the state at rest (x = 0). A model that carries its operating point
    (``offsets``) is driven by the deviation ``u - u0``, and a
    Hammerstein model by its input map ``f(u - u0)``: the model as identified.
    It has no load and no pressure: load_kg must be 0 (use the rig for load
    cases) and ``p1_mpa`` reads the constant :data:`NOMINAL_P1_MPA`.

    Parameters
    ----------
    model : PolynomialModel, ArxResult, ModelFile, control.TransferFunction or StateSpace
        Discrete SISO model, u in PWM counts, y in mm (e.g. a gains file's
        ``gains.model``; a StateSpace is used as given).
    u_limit : float, keyword-only
        Commands are saturated to ±u_limit before they act (the 8-bit PWM).

    Examples
    --------
    >>> import control
    >>> plant = LinearPlant(control.tf([0, 0.5], [1, -0.5], 0.01))
    >>> plant.reset(position_mm=0.0).position_mm
    0.0
    >>> plant.step(10.0).position_mm, plant.step(0.0).position_mm
    (5.0, 2.5)
    """

    def __init__(self, model, *, u_limit: float = PWM_LIMIT):
        sys = realize(model, form=None)
        offsets = getattr(model, "offsets", None)  # pneusid models carry their operating point
        self.u0 = float(offsets.u0) if offsets is not None else 0.0
        self.nonlinearity = getattr(model, "nonlinearity", None)
        self.A = np.asarray(sys.A, dtype=float)
        self.B = np.asarray(sys.B, dtype=float).reshape(-1)
        self.C = np.asarray(sys.C, dtype=float).reshape(-1)
        self.ts_s = float(sys.dt)
        self.u_limit = v.positive(u_limit, "u_limit")
        self.reset()

    def reset(self, *, position_mm: float = 0.0, load_kg: float = 0.0,
              orientation: str = ORIENTATIONS[0]) -> Measurement:
        """Put the model at rest at `position_mm`; returns the sample at t = 0."""
        if v.real(load_kg, "load_kg") != 0.0:
            raise ParameterError(
                f"load_kg must be 0 for the linear model (it has no load dynamics); got {load_kg!r}; "
                "use pneusid.rig.Rig for load cases"
            )
        v.choice(orientation, "orientation", ORIENTATIONS)
        self._x = np.zeros_like(self.B)
        self._y0 = v.real(position_mm, "position_mm")
        self._k = 0
        return Measurement(self._y0, NOMINAL_P1_MPA, 0, 0, 0.0)

    @property
    def state(self) -> np.ndarray:
        """The model state x(k), shape (n,) (a copy)."""
        return self._x.copy()

    def provenance(self):
        """The provenance of what this plant produces: "simulated" by the linear model.

        Returns
        -------
        pneusid.logs.Provenance
        """
        # importlib.metadata: looked up when a file is written, not on import
        from pneusid import __version__

        return Provenance("simulated", simulator_version=f"pneusid {__version__} linear model", seed=0)

    def step(self, u_pwm: float) -> Measurement:
        """Apply `u_pwm` (saturated) over one sample; return the reading at its end.

        The model is driven by the (saturated) command itself; the returned
        duties are the comparator's 8-bit duties of it, as on the rig.
        """
        u = float(law.saturate(float(u_pwm), self.u_limit))
        a, b = comparator_duties(u)
        v_in = u - self.u0
        if self.nonlinearity is not None:
            v_in = float(self.nonlinearity(v_in))
        self._x = self.A @ self._x + self.B * v_in
        self._k += 1
        return Measurement(self._y0 + float(self.C @ self._x), NOMINAL_P1_MPA, a, b,
                           round(self._k * self.ts_s, 9))


# --------------------------------------------------------------------------- one loop
_CONTROLLER_NAMES = {"PIController": "PI", "PFCController": "PFC", "PFCOController": "PFC-O"}


def closed_loop(
    controller,
    plant,
    setpoint_mm,
    *,
    initial_position_mm: float = 0.0,
    load_kg: float = 0.0,
    orientation: str = ORIENTATIONS[0],
    run_id: str = "sim-closed-loop",
    controller_name: str | None = None,
    description: str = "",
    seed: int = 0,
    reset_at_reading: bool = False,
):
    """Run `controller` against `plant` over the setpoint profile.

    Parameters
    ----------
    controller : PIController, PFCController or PFCOController
        A runtime controller: ``reset()`` and ``step(y_mm, r_mm) -> u_pwm``.
    plant : LinearPlant or pneusid.rig.Rig
        ``reset(*, position_mm, load_kg, orientation)`` returning the first
        measurement, ``step(u_pwm)`` returning the next, ``ts_s``.
    setpoint_mm : array_like, shape (n_samples,)
        Setpoint per sample (mm), e.g. :func:`single_step`, :func:`multi_step`.
    initial_position_mm : float, keyword-only
        Rod position at t = 0 (mm).
    load_kg : float, keyword-only
        Load on the rod (kg); 0 for the linear model.
    orientation : {"horizontal", "vertical"}, keyword-only
    run_id : str, keyword-only
        Id of the run in the manifest; the log's file name is ``run_id + ".csv"``.
    controller_name : str, optional
        Manifest controller label; default from the class ("PI", "PFC", "PFC-O").
    description : str, keyword-only
        Free text for the manifest.
    seed : int, keyword-only
        Recorded in the provenance; the rig's own seed when the plant has one.
    reset_at_reading : bool, keyword-only
        Start the controller at the plant's first reading,
        ``controller.reset(position_mm=first.position_mm)`` (a state-feedback
        controller's estimate then starts at rest there, as a target's
        ``pfco_reset`` does); default ``controller.reset()`` (zeros).

    Returns
    -------
    pneusid.logs.RunLog
        Columns ``time_s, u_pwm, valve_a_duty, valve_b_duty, position_mm,
        p1_mpa, setpoint_mm``, then ``xhat_1..xhat_n`` when the controller has
        a state estimate, and ``force_n`` when the plant computes one (rig,
        eq. 17). Its ``entry`` is a closed-loop :class:`ManifestEntry` with
        provenance "simulated"; ``path`` is the bare file name
        (``entry.file``) -- nothing is written; save it with
        ``pneusid.logs.write_log(directory / log.entry.file, log.data, log.entry)``.

    Raises
    ------
    ParameterError
        Bad setpoint, load on the linear model, or a controller whose sample
        time is not the plant's.
    PneusidError
        Bad manifest fields.

    Notes
    -----
    The loop over samples is inherent: each command depends on the
    measurement it produced one sample earlier through a plant that may be
    nonlinear (the rig), so it cannot be vectorised over time. For many
    designs on the linear model use :func:`pfco_batch`.
    """
    # importlib.metadata: looked up when a file is written, not on import
    from pneusid import __version__

    r = v.signal(setpoint_mm, "setpoint_mm")
    n = r.size
    ts = v.positive(plant.ts_s, "plant.ts_s")
    controller_ts = getattr(controller, "ts_s", ts)
    if not math.isclose(controller_ts, ts, rel_tol=1e-9):
        raise ParameterError(f"the controller runs at Ts = {controller_ts:g} s but the plant samples at "
                             f"{ts:g} s; a design runs at the sample time it was designed for")
    name = controller_name or _CONTROLLER_NAMES.get(type(controller).__name__, type(controller).__name__)
    initial_position_mm = v.real(initial_position_mm, "initial_position_mm")
    load_kg = v.real(load_kg, "load_kg", minimum=0.0)
    v.choice(orientation, "orientation", ORIENTATIONS)
    seed = v.seed(seed)

    meas = plant.reset(position_mm=initial_position_mm, load_kg=load_kg, orientation=orientation)
    if v.flag(reset_at_reading, "reset_at_reading"):
        controller.reset(position_mm=meas.position_mm)
    else:
        controller.reset()
    # State-feedback controllers (PFC, PFC-O) expose the state their next
    # step uses: the observer's / internal model's estimate x̂(k).
    has_xhat = hasattr(controller, "design") and hasattr(controller, "state")
    has_force = callable(getattr(plant, "force_n", None))
    cols = {k: np.empty(n) for k in ("u_pwm", "position_mm", "p1_mpa")}
    duty_a = np.empty(n, dtype=int)
    duty_b = np.empty(n, dtype=int)
    xhat = None
    for k in range(n):
        cols["position_mm"][k] = meas.position_mm
        cols["p1_mpa"][k] = meas.p1_mpa
        if has_xhat:
            est = np.asarray(controller.state, dtype=float).reshape(-1)
            if xhat is None:
                xhat = np.empty((n, est.size))
            xhat[k] = est  # the estimate u(k) is computed from
        u = float(controller.step(meas.position_mm, r[k]))
        cols["u_pwm"][k] = u
        meas = plant.step(u)
        duty_a[k], duty_b[k] = meas.valve_a_duty, meas.valve_b_duty
    extra = {}
    if xhat is not None:
        extra.update({f"xhat_{i + 1}": xhat[:, i] for i in range(xhat.shape[1])})
    if has_force:
        extra["force_n"] = np.asarray(plant.force_n(cols["p1_mpa"]), dtype=float)
    frame = make_frame(
        time_s=np.arange(n) * ts, u_pwm=cols["u_pwm"], valve_a_duty=duty_a,
        valve_b_duty=duty_b, position_mm=cols["position_mm"], p1_mpa=cols["p1_mpa"],
        setpoint_mm=r, extra=extra,
    )
    if isinstance(plant, LinearPlant):
        provenance = Provenance("simulated", simulator_version=f"pneusid {__version__} linear model",
                                seed=seed)
    else:
        params = getattr(plant, "params", None)
        provenance = Provenance(
            "simulated", simulator_version=SIMULATOR_VERSION,
            seed=int(getattr(plant, "seed", seed)),
            parameters_hash=None if params is None else parameters_hash(params),
        )
    entry = ManifestEntry(
        id=run_id, file=f"{run_id}.csv", kind="closed-loop", ts_s=ts, load_kg=load_kg,
        orientation=orientation, controller=name, provenance=provenance,
        description=description or f"{name} on {type(plant).__name__}, simulated",
    )
    return RunLog(data=frame, ts_s=ts, path=Path(entry.file), entry=entry)


# --------------------------------------------------------------------------- batch
@dataclass(frozen=True)
class BatchRun:
    """Many closed-loop runs on the linear model (one row per design).

    Attributes
    ----------
    time_s : ndarray, shape (n_samples,)
    setpoint_mm : ndarray, shape (n_samples,)
    position_mm : ndarray, shape (n_designs, n_samples)
        Model output y(k) (mm).
    u_pwm : ndarray, shape (n_designs, n_samples)
        Saturated command u(k) (PWM counts).
    """

    time_s: np.ndarray
    setpoint_mm: np.ndarray
    position_mm: np.ndarray
    u_pwm: np.ndarray


def _per_design(name, value, m, n) -> np.ndarray:
    """A vector (n,) shared by all designs, or one row per design (m, n)."""
    arr = v.matrix(np.atleast_2d(v.array(value, name)), name, cols=n)
    if arr.shape[0] == 1:
        return np.broadcast_to(arr, (m, n))
    return v.matrix(arr, name, rows=m, cols=n)


@lru_cache(maxsize=1)
def _saturated_loop():
    """:func:`pneusid.law.saturated_loop` compiled by numba (once per process, cached on disk).

    The law's functions it calls are registered as compilable where they are (numba's
    ``register_jitable``), so the compiled loop runs their source as written; they and
    the loop are all in ``law.py``, which keys the disk cache, so an edit of any
    invalidates it (numba does not follow calls into other files). numba is imported
    here, not with the module, so that a CLI command that never simulates a batch
    loads no compiler.
    """
    # numba: its compiler loaded when the kernel is first built (docstring)
    import numba
    from numba.extending import register_jitable

    for fn in (law.dot, law.unsaturated_command, law.saturate_value):
        register_jitable(fn)
    return numba.njit(cache=True)(law.saturated_loop)


def pfco_batch(A, B, C, K, beta, Kob, setpoint_mm, *, ts_s: float = TS_S,
               u_limit: float = PWM_LIMIT, x0=None, xhat0=None) -> BatchRun:
    """Saturated PFC-O closed loops of many designs on one linear model at once.

    Per design i and sample k (eqs. 2, 12, 13 with the input saturated and the
    saturated value fed to the observer)::

        y(k)    = C x(k)
        u(k)    = sat(-K_i x̂(k) + beta_i r(k))
        x̂(k+1) = A x̂(k) + B u(k) + Kob_i (y(k) - C x̂(k))
        x(k+1)  = A x(k) + B u(k)

    The loop is :func:`pneusid.law.saturated_loop`, compiled by numba (once per
    process, cached on disk): the law's own ``unsaturated_command`` and
    ``saturate_value``, the functions the runtime controller calls, with the
    observer update of eq. (13) carried through the estimation error. The
    saturation makes the loop nonlinear, so it cannot be a filter; compiled, the
    loop over designs and samples costs about what one numpy operation per sample
    would.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B, C : array_like, shape (n,)
    K : array_like, shape (n_designs, n)
        Feedback gains.
    beta : array_like, shape (n_designs,)
        Setpoint gains.
    Kob : array_like, shape (n,) or (n_designs, n)
        Observer gain(s).
    setpoint_mm : array_like, shape (n_samples,)
    ts_s : float, keyword-only
        Sample time (s), for ``time_s``.
    u_limit : float, keyword-only
        Saturation ±u_limit (PWM counts).
    x0, xhat0 : array_like, shape (n,) or (n_designs, n), optional
        Initial plant state and observer state (default 0, at rest).

    Returns
    -------
    BatchRun

    Raises
    ------
    ParameterError
        Shapes that do not match, non-finite gains (:mod:`pneusid._validate`).
    ParameterTypeError
        A non-numeric argument (``u_limit="x"``).

    Examples
    --------
    >>> import numpy as np
    >>> run = pfco_batch([[0.5]], [0.5], [1.0], [[0.6], [0.3]], [0.4, 0.2], [0.5],
    ...                  np.ones(3), u_limit=10.0)
    >>> run.position_mm
    array([[0.   , 0.2  , 0.24 ],
           [0.   , 0.1  , 0.135]])
    """
    A = v.matrix(A, "A", square=True)
    n = A.shape[0]
    B = v.vector(B, "B", size=n)
    C = v.vector(C, "C", size=n)
    K = v.matrix(np.atleast_2d(v.array(K, "K")), "K", cols=n)
    m = K.shape[0]
    beta = v.vector(beta, "beta", size=m)
    Kob = _per_design("Kob", Kob, m, n)
    x0 = np.zeros((m, n)) if x0 is None else _per_design("x0", x0, m, n)
    xhat0 = np.zeros((m, n)) if xhat0 is None else _per_design("xhat0", xhat0, m, n)
    r = v.signal(setpoint_mm, "setpoint_mm")
    ul = v.positive(u_limit, "u_limit")
    ts = v.positive(ts_s, "ts_s")
    N = r.size

    # The observer's estimation error e = x - x̂ (law.saturated_loop) is computed ahead,
    # only for a start away from rest: it decays at the observer poles, whatever u is.
    e = x0 - xhat0  # (m, n)
    E = np.zeros((0, n, m))
    if np.any(e != 0):
        F = A[None] - Kob[:, :, None] * C[None, None, :]  # per design A - Kob_i C
        E = np.empty((N, n, m))
        for k in range(N):
            E[k] = e.T
            e = np.einsum("ijl,il->ij", F, e)
    Y, U = np.empty((m, N)), np.empty((m, N))
    _saturated_loop()(A, B, C, np.ascontiguousarray(K), np.ascontiguousarray(beta), r, ul,
                      np.ascontiguousarray(x0), E, Y, U)
    return BatchRun(time_s=np.arange(N) * ts, setpoint_mm=r, position_mm=Y, u_pwm=U)
