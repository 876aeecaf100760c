"""A positioning rod with Coulomb and viscous friction: the friction-aware integrating model.

The rod's speed obeys the force balance ``M dv/dt = K (u - u0) - F_v v - F_c sign(v)``
(the EMPS reference model, Janot, Gautier, Brunot 2019, eq. 1; a pneumatic
cylinder's dominant nonlinearity is the same seal friction), and its position
integrates the speed. In discrete time, per sample::

    s(k)   = a v(k) + sum_j b_j (u(k-j+1) - u0)        the speed the drive and the viscous pole give
    v(k+1) = s(k) - c tanh(s(k) / c),   c = uc B(1)    less the Coulomb friction
    y(k+1) = y(k) + v(k+1)                              the position integrates it

with ``a`` the viscous pole (``exp(-Ts F_v / M)``), ``B(1) = sum b_j`` the gain
from input to speed, ``uc`` the Coulomb level and ``u0`` the input offset
(an asymmetric friction: ``uc + u0`` pushing one way, ``uc - u0`` the other),
both in input units. It is a Lur'e system: the linear integrating block
``y = B q^-1 / ((1 - a q^-1)(1 - q^-1)) w`` (the output-error integrator of
:func:`pneusid.ident.output_error.oe`, orders ``[1 nb 1]``) in feedback with
the friction, which opposes the *simulated velocity*, not the input -- unlike the
input deadband of :func:`pneusid.ident.block_oriented.hammerstein`, which takes
the Coulomb level for an input threshold and fails when the input leaves the
range it was fitted on.

Why ``s - c tanh(s/c)`` and not ``s - c sign(v(k))``: the sign of the present
speed, explicit in time, makes the speed chatter by ``c`` around zero at every
stop and has no useful derivative. Coulomb friction taken implicit in time (the
friction of the *next* speed, the time-stepping of set-valued friction, Moreau
1988; Acary & Brogliato 2008, ch. 10) solves ``v+ = s - c sign(v+)`` exactly:
``v+ = sign(s) max(|s| - c, 0)``, a soft threshold of the predicted speed -- the
rod sticks while the drive cannot overcome the friction. ``s - c tanh(s/c)`` is
that threshold smoothed over one friction step ``c`` (equal to it within
``0.04 c`` for ``|s| > 2c``, and ``s^3 / (3 c^2)`` near rest), with slope
``tanh(s/c)^2`` in ``[0, 1)``: no chatter, and a Jacobian everywhere.

Estimation: a least-squares start as the EMPS reference's IDIM-LS (the
position low-passed by a zero-phase 4th-order Butterworth filter at a fifth of
the Nyquist frequency, the reference's 100 Hz at 1 kHz; the speed its
increments; the regression of each speed on the last, the inputs, the sign of
the speed and a constant), then the simulation error minimised over all the
parameters and the initial state ``(y0, v0)`` by
:func:`scipy.optimize.least_squares` with the exact Jacobian (the forward
sensitivities of the recursion, computed with it). The free run and its
sensitivities are one sample loop compiled by numba (:func:`free_run`); a test
holds it equal to the same function run as plain Python.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import scipy.optimize
import scipy.signal

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterTypeError
from pneusid.ident.data import (check_figure_options, check_records, estimation_and_validation, is_iddata, is_runlog,
    model_units, trend_of)
from pneusid.ident.pem import jacobian_covariance
from pneusid.ident.result import IdentifiedModel
from pneusid.ident.validation import DEFAULT_MAX_LAG, Figures, figures_of
from pneusid.model import Offsets, PolynomialModel

__all__ = ["FrictionResult", "friction_integrator"]

#: The structure's name (as the search and the benchmark tables list it).
STRUCTURE = "friction-integrator"

# The start's low-pass: 4th-order Butterworth at this share of the Nyquist frequency (the EMPS
# reference's IDIM-LS: 100 Hz at fs = 1 kHz).
_FILTER_ORDER, _FILTER_CUTOFF = 4, 0.2
# The Coulomb level is estimated only when the (filtered) speed has each sign on at least this
# share of the samples: with one sign only, uc and u0 add up to one constant.
_SIGN_SHARE = 0.02
# The viscous pole's bounds: a decaying speed (a rod with no viscous loss would have a = 1).
_POLE_BOUNDS = (0.0, 1.0 - 1e-9)


def free_run(theta: np.ndarray, nb: int, u: np.ndarray, y_out: np.ndarray, jac_out: np.ndarray) -> None:
    """The free run of the friction integrator and, optionally, its sensitivities.

    Written as plain Python over scalars so that numba compiles it
    (:func:`_kernel`); a test runs it uncompiled against the compiled kernel.
    A sample loop cannot be vectorised: each speed depends on the last through
    the friction.

    Parameters
    ----------
    theta : ndarray, shape (nb + 5,)
        ``[a, b1..b_nb, uc, u0, y0, v0]``.
    nb : int
    u : ndarray, shape (N,)
        Input; before the record the input is ``u0`` (no drive).
    y_out : ndarray, shape (N,)
        Filled with ``y(0) = y0, y(1), ...``.
    jac_out : ndarray, shape (N, nb + 5) or (0, nb + 5)
        Filled with ``d y(k) / d theta`` (left alone when it has no rows).
    """
    n = u.shape[0]
    p = theta.shape[0]
    want = jac_out.shape[0] > 0
    a = theta[0]
    uc = theta[nb + 1]
    u0 = theta[nb + 2]
    y = theta[nb + 3]
    vel = theta[nb + 4]
    bsum = 0.0
    for j in range(nb):
        bsum += theta[1 + j]
    c = uc * bsum
    dvel = np.zeros(p)  # d v(k) / d theta
    dy = np.zeros(p)  # d y(k) / d theta
    ds = np.zeros(p)
    dvel[nb + 4] = 1.0
    dy[nb + 3] = 1.0
    y_out[0] = y
    if want:
        for q in range(p):
            jac_out[0, q] = dy[q]
    for k in range(n - 1):
        s = a * vel
        for j in range(nb):
            if k - j >= 0:
                s += theta[1 + j] * (u[k - j] - u0)
        if c != 0.0:
            r = s / c
            t = math.tanh(r)
            g = s - c * t
            g_s = t * t
            g_c = r * (1.0 - t * t) - t
        else:
            g = s
            g_s = 1.0
            g_c = -1.0 if s > 0.0 else (1.0 if s < 0.0 else 0.0)
        if want:
            for q in range(p):
                ds[q] = a * dvel[q]
            ds[0] += vel
            for j in range(nb):
                if k - j >= 0:
                    ds[1 + j] += u[k - j] - u0
                    ds[nb + 2] -= theta[1 + j]
            for q in range(p):
                dvel[q] = g_s * ds[q]
            for j in range(nb):
                dvel[1 + j] += g_c * uc
            dvel[nb + 1] += g_c * bsum
            for q in range(p):
                dy[q] += dvel[q]
                jac_out[k + 1, q] = dy[q]
        vel = g
        y += vel
        y_out[k + 1] = y


@functools.cache
def _kernel():
    """:func:`free_run` compiled by numba (once per process, cached on disk)."""
    # numba: its compiler is loaded only when a friction model is first simulated (start-up of the CLI)
    import numba

    return numba.njit(cache=True)(free_run)


def _simulate(theta: np.ndarray, nb: int, u: np.ndarray, jacobian: bool = False):
    """The compiled free run: y, or (y, d y / d theta)."""
    theta = np.ascontiguousarray(theta, dtype=float)
    u = np.ascontiguousarray(u, dtype=float)
    y = np.empty(u.shape[0])
    jac = np.empty((u.shape[0] if jacobian else 0, theta.shape[0]))
    with np.errstate(over="ignore", invalid="ignore"):
        _kernel()(theta, int(nb), u, y, jac)
    return (y, jac) if jacobian else y


@dataclass(frozen=True, eq=False, kw_only=True)
class FrictionResult(IdentifiedModel):
    """An estimated friction integrator and its figures (returned by :func:`friction_integrator`).

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
        The linear block, what design tools use: ``B q^-1 / ((1 - a q^-1)(1 - q^-1))``
        from ``u - u0`` to ``y - y0`` (structure "oe", integrator imposed, the
        offsets the input offset and the output level), with the friction left
        out: the model of the rod while it slides one way.
    nb : int
        Coefficients of B (1: the drive acts at once on the speed).
    parameters : ndarray, shape (nb + 3,)
        ``[a, b1..b_nb, uc, u0, y0]`` (:attr:`parameter_names`; without ``uc``
        when the data cannot determine it, see `notes`).
    viscous_pole : float
        ``a``, the speed's pole (``exp(-Ts F_v / M)`` of a rod of mass M).
    coulomb_level : float
        ``uc``, the Coulomb friction in input units (``F_c / K``).
    input_offset : float
        ``u0`` in the input's measured units: the input at which the drive
        balances the friction's asymmetry.
    speed_gain : float
        ``B(1)``: the speed per sample that one input unit adds each sample.
    initial_speed : float
        ``v0`` of the estimation record (output units per sample).
    notes : tuple of str
        What was not estimated and why.
    """

    nb: int
    initial_speed: float
    n_evaluations: int
    converged: bool
    notes: tuple[str, ...] = ()
    _names: tuple[str, ...] = field(default=(), repr=False)

    whiteness_applies = False

    @property
    def structure(self) -> str:
        """"friction-integrator" (the linear block in ``model`` is labelled "oe")."""
        return STRUCTURE

    #: Orders as an output-error model's ``[nf nb nk]``: one speed pole, the input acting after one sample.
    nf: ClassVar[int] = 1
    nk: ClassVar[int] = 1

    @property
    def parameter_names(self) -> list[str]:
        """``a``, ``b1..``, ``uc`` (when estimated), ``u0``, ``y0``."""
        return list(self._names)

    def _value(self, name: str) -> float:
        names = self.parameter_names
        return float(self.parameters[names.index(name)]) if name in names else 0.0

    @property
    def viscous_pole(self) -> float:
        """``a``, the speed's pole (``exp(-Ts F_v / M)``)."""
        return float(self.parameters[0])

    @property
    def speed_gain(self) -> float:
        """``B(1)``: output units per sample gained each sample per input unit."""
        return float(np.sum(self.parameters[1:self.nb + 1]))  # a, then b1..b_nb

    @property
    def coulomb_level(self) -> float:
        """``uc``, the Coulomb friction in input units (``F_c / K``; 0 when not estimated)."""
        return self._value("uc")

    @property
    def input_offset(self) -> float:
        """``u0`` in the input's measured units (the model's operating-point input)."""
        return float(self.offsets.u0)

    def _theta(self, y0: float, v0: float) -> np.ndarray:
        """The kernel's parameters on deviations (``u0`` already removed by :meth:`deviations`)."""
        return np.concatenate([self.parameters[:self.nb + 1], [self.coulomb_level, 0.0, y0, v0]])

    def _initial_state(self, u: np.ndarray, y: np.ndarray, n: int) -> tuple[float, float]:
        """(y0, v0) of least squared simulation error on the first `n` samples (n >= 2), from
        the first sample and the mean speed over the window."""
        u, y = u[:n], y[:n]

        def residual(x):
            return _simulate(self._theta(*x), self.nb, u) - y

        def jac(x):
            return _simulate(self._theta(*x), self.nb, u, jacobian=True)[1][:, -2:]

        sol = scipy.optimize.least_squares(residual, [y[0], (y[-1] - y[0]) / (n - 1)], jac=jac, method="lm")
        return float(sol.x[0]), float(sol.x[1])

    def free_run_from(self, u: np.ndarray, y: np.ndarray, n_init: int) -> np.ndarray:
        """Free run (deviations) from the state fitted to the first `n_init` outputs only.

        The friction model's counterpart of
        :func:`pneusid.ident.benchmarksets.window_free_run`: the samples after
        the window are a pure simulation.

        Parameters
        ----------
        u, y : ndarray, shape (N,)
            Input and output deviations (:meth:`deviations`).
        n_init : int
            Samples that fit ``(y0, v0)``; with fewer than 2 the run starts at ``y[0]`` at rest.

        Returns
        -------
        ndarray, shape (N,)
        """
        y0, v0 = self._initial_state(u, y, n_init) if n_init >= 2 else (float(y[0]), 0.0)
        return _simulate(self._theta(y0, v0), self.nb, u)

    def simulate_deviations(self, u: np.ndarray, y: np.ndarray, *, initial: str = "estimate") -> np.ndarray:
        """Free-run output (deviations): "estimate" fits ``(y0, v0)`` to the whole
        record, "zero" starts at rest at 0, "data" at rest at ``y[0]``."""
        if initial == "estimate":
            return self.free_run_from(u, y, y.shape[0])
        y0 = 0.0 if initial == "zero" else float(y[0])
        return _simulate(self._theta(y0, 0.0), self.nb, u)

    def predict_deviations(self, u: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
        """k-step prediction: the free run itself (the noise model is 1)."""
        return self.simulate_deviations(u, y, initial=self.figure_options.get("initial", "estimate"))

    def figures_on(self, u: np.ndarray, y: np.ndarray, residuals: np.ndarray | None = None) -> Figures:
        sim = self.simulate_deviations(u, y, initial=self.figure_options["initial"])
        e = y - sim if residuals is None else residuals
        return figures_of(y, simulated=sim, predicted=sim, residuals=e, residual_input=u,
                          n_parameters=self.n_parameters, prediction_horizon=self.figure_options["prediction_horizon"],
                          initial=self.figure_options["initial"], max_lag=self.figure_options["max_lag"])


def _speed(y: np.ndarray) -> np.ndarray:
    """The measured speed per sample: increments of the zero-phase low-passed position (IDIM-LS)."""
    b, a = scipy.signal.butter(_FILTER_ORDER, _FILTER_CUTOFF)
    yf = scipy.signal.filtfilt(b, a, y) if y.shape[0] > 3 * max(a.size, b.size) else y
    vel = np.diff(yf, prepend=yf[0])
    vel[0] = vel[1]  # no sample before the first: its speed is taken as the next one's
    return vel


def _start(u: np.ndarray, y: np.ndarray, nb: int, coulomb: bool) -> np.ndarray:
    """IDIM-LS-like start ``[a, b.., uc, u0, y0, v0]``: the regression of each filtered speed on the
    last, the inputs, the sign of the speed and a constant."""
    vel = _speed(y)
    n = y.shape[0]
    k = np.arange(nb, n - 1)  # rows: v(k+1) = a v(k) + sum b_j u(k-j+1) - c sign(v(k+1)) + d
    cols = [vel[k]] + [u[k - j] for j in range(nb)]
    if coulomb:
        cols.append(-np.sign(vel[k + 1]))
    cols.append(np.ones(k.size))
    theta, *_ = np.linalg.lstsq(np.column_stack(cols), vel[k + 1], rcond=None)
    a = float(np.clip(theta[0], _POLE_BOUNDS[0], 0.999))
    b = theta[1:nb + 1]
    bsum = float(np.sum(b))
    if not bsum > 0.0:
        raise IdentificationError(
            f"friction integrator: the least-squares start gives a speed gain B(1) = {bsum:.3g} <= 0 (the output "
            "does not move the way the input pushes); is the input the drive of this output?")
    c = float(theta[nb + 1]) if coulomb else 0.0
    d = float(theta[-1])
    return np.concatenate([[a], b, [max(c, 0.0) / bsum, -d / bsum, y[0], vel[0]]])



def friction_integrator(u: Any, y: Any = None, nb: Any = 1, ts_s: Any = None, *, detrend: str | None = None,
                        validation: Any = None, split: float | None = None, prediction_horizon: int = 1,
                        initial: str = "estimate", max_lag: int = DEFAULT_MAX_LAG) -> FrictionResult:
    """Estimate a rod with Coulomb and viscous friction: the speed's pole, the drive's gain, the
    Coulomb level and the input offset (module docstring for the model).

    Parameters
    ----------
    u : array_like, shape (N,), RunLog or IdData
        Input (the drive: voltage, PWM), or a log / identification data (then `y` None).
    y : array_like, shape (N,)
        Position.
    nb : int
        Coefficients of B (>= 1): 1 when the drive acts at once on the speed,
        more for a drive with its own lag (a current loop, a valve).
    ts_s : float
        Sample time in s (from the log or IdData when given).
    detrend : {None, "mean", "linear"}, keyword-only
        The estimation data's trend, removed from both data sets. Default None:
        the input offset ``u0`` is then in the input's own units.
    validation, split, prediction_horizon, initial, max_lag : keyword-only
        As :func:`pneusid.ident.regression.arx`; the k-step prediction of this
        output-error model is its free run.

    Returns
    -------
    FrictionResult

    Raises
    ------
    ParameterError, ParameterTypeError
        Bad orders or options (named).
    IdentificationError
        Constant or too short data, or an input that does not drive the output.

    Examples
    --------
    A rod whose drive must overcome 0.5 V of friction:

    >>> rng = np.random.default_rng(0)
    >>> u = np.repeat(rng.uniform(-3, 3, 60), 100)
    >>> y = np.empty(u.size)
    >>> theta = np.array([0.99, 0.01, 0.5, 0.2, 0.0, 0.0])
    >>> free_run(theta, 1, u, y, np.empty((0, 6)))
    >>> m = friction_integrator(u, y + 0.01 * rng.standard_normal(u.size), 1, 0.001)
    >>> round(m.viscous_pole, 3), round(m.speed_gain, 3), round(m.coulomb_level, 2), round(m.input_offset, 2)
    (0.99, 0.01, 0.5, 0.2)
    """
    if (is_runlog(u) or is_iddata(u)) and y is not None and not hasattr(y, "__len__"):
        raise ParameterTypeError("friction_integrator(data, ...): with a RunLog or IdData pass nb by keyword")
    data, val_pair = estimation_and_validation(u, y, ts_s, validation, split)
    nb = v.integer(nb, "nb", minimum=1)
    prediction_horizon, max_lag = check_figure_options(prediction_horizon, initial, max_lag)
    check_records(data, val_pair)
    n_theta = nb + 5
    if data.u.shape[0] < 10 * n_theta:
        raise IdentificationError(f"data: {data.u.shape[0]} samples are too few for a friction integrator with "
                                  f"nb={nb} ({n_theta} parameters; at least {10 * n_theta} samples)")
    trend = trend_of(data.u, data.y, detrend)
    ud, yd = trend.remove(data.u, data.y)
    vel = _speed(yd)
    share = min(np.mean(vel > 0), np.mean(vel < 0))
    coulomb = bool(share >= _SIGN_SHARE)
    notes = () if coulomb else (
        f"Coulomb level not estimated: the speed has one sign on {100 * (1 - share):.0f} % of the samples, so "
        "the friction and the input offset add up to one constant; uc fixed at 0",)
    x0 = _start(ud, yd, nb, coulomb)
    free = np.ones(n_theta, dtype=bool)
    free[nb + 1] = coulomb
    lower = np.full(n_theta, -np.inf)
    upper = np.full(n_theta, np.inf)
    lower[0], upper[0] = _POLE_BOUNDS
    lower[nb + 1] = 0.0

    def full(x):
        theta = x0.copy()
        theta[free] = x
        return theta

    def residual(x):
        return _simulate(full(x), nb, ud) - yd

    def jac(x):
        return _simulate(full(x), nb, ud, jacobian=True)[1][:, free]

    sol = scipy.optimize.least_squares(residual, x0[free], jac=jac, bounds=(lower[free], upper[free]),
                                       method="trf", x_scale="jac")
    theta = full(sol.x)
    if not np.all(np.isfinite(sol.fun)):
        raise IdentificationError("friction integrator: the free run diverged at the estimate")
    covariance, sigma2, cond = jacobian_covariance(sol.jac, sol.fun)
    a, b, uc, u0, y0, v0 = theta[0], theta[1:nb + 1], theta[nb + 1], theta[nb + 2], theta[nb + 3], theta[nb + 4]
    model = PolynomialModel(np.convolve([1.0, -a], [1.0, -1.0]), np.concatenate([[0.0], b]), data.ts_s,
                            structure="oe", output_error=True, integrator=True,
                            offsets=Offsets(trend.u_offset + u0, trend.y_offset + y0), **model_units(data))
    # the parameters reported: the estimated ones of [a, b.., uc, u0, y0] (v0 is the record's state, not the model's)
    names = ["a"] + [f"b{j}" for j in range(1, nb + 1)] + ["uc", "u0", "y0", "v0"]
    keep = [i for i in range(n_theta - 1) if free[i]]
    cov_full = np.zeros((n_theta, n_theta))
    cov_full[np.ix_(free, free)] = covariance
    val_data = None
    if val_pair is not None:
        vu, vy = trend.remove(*val_pair)
        val_data = (vu - u0, vy - y0)
    return FrictionResult(
        model=model, nb=nb, parameters=theta[keep], covariance=cov_full[np.ix_(keep, keep)], noise_variance=sigma2,
        _names=tuple(names[i] for i in keep),
        trend=trend, validation_trend=trend if val_pair is not None else None, condition_number=cond,
        initial_speed=float(v0), n_evaluations=int(sol.nfev), converged=bool(sol.status > 0), notes=notes,
        estimation_deviations=(ud - u0, yd - y0, sol.fun * -1.0), validation_deviations=val_data,
        figure_options=dict(prediction_horizon=prediction_horizon, initial=initial, max_lag=max_lag),
    )
