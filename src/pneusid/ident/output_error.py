"""Output-error models by prediction-error minimisation (MATLAB ``oe``).

The structure (MATLAB ``oe`` doc page, Ljung 2nd ed. section 4.2)::

    y(t) = y0 + B(q)/F(q) u(t - nk) + e(t)        F(q) = 1 + f1 q^-1 + ... + f_nf q^-nf

has noise model 1: the disturbance is not modelled, so the estimate of B/F is
not biased by a wrong noise model, as the least-squares ARX estimate is when the
disturbance is not ``e/A`` (it then trades the dynamics for the noise it cannot
describe). The parameters minimise the simulation error
``V = (1/N) sum (y(t) - y_hat(t))^2`` with ``y_hat = y0 + B/F u`` plus, with
``initial="estimate"`` (the default, MATLAB's ``InitialCondition 'estimate'``),
the free response of the initial filter state: the very free run the figures
and :func:`pneusid.ident.regression.compare` score, so the fit minimises the
figure it is judged by.

With ``integrator=True`` the denominator is ``F(q) (1 - q^-1)``: a known pole at
z = 1, as :func:`pneusid.ident.regression.arx` imposes it, for a position that
integrates. Its free responses hold the constant, so ``y0`` is then the offset of
the simulation from rest (the position the record starts from).

The search (:func:`_fit_oe`) is separable least squares (variable projection,
Golub & Pereyra 1973): for a fixed F, ``b``, ``y0`` and the initial state enter
linearly and are one regression, so only F's ``nf`` numbers are searched, by
Levenberg-Marquardt (:func:`scipy.optimize.least_squares`, ``method="lm"``).
Several starts, as MATLAB's ``oe`` starts from ARX and IV estimates: the ARX
estimate of the same orders, its refined instrumental-variable iterations, the
ARX estimates one and two orders up reduced to their nf slowest poles, and the
ARX poles pulled inside radius 0.9. Every start's cost is one regression; the
few of least cost get a few iterations over F's reflection coefficients
``k = tanh(w)`` (Schur-Cohn: every w is a stable F, and the integrator stays
exactly at z = 1 outside the search), and the best goes on to convergence,
over the reflection coordinates while they make progress and then over F's
coefficients (a step to an unstable F refused): near a slow pole the
reflection coordinates flatten out and the search would crawl for hundreds of
steps. Levenberg-Marquardt only accepts steps that lower the cost, so the
result is never worse than its best start, and at a stable ARX start the
regression alone already gives a free run at least as good as the ARX
model's own.

The output-error Hammerstein model of :mod:`pneusid.ident.block_oriented`,
which adds the input nonlinearity's parameters, uses the older engine of
:mod:`pneusid.ident.pem` (trust-region reflective with an analytic Jacobian);
the linear block, its orders and its ARX start (:class:`~pneusid.ident.pem.LinearBlock`)
are that module's too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import scipy.signal
from threadpoolctl import threadpool_limits

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterTypeError
from pneusid.ident.data import (check_excitation, check_figure_options, estimation_and_validation, is_iddata,
    is_runlog, model_units, trend_of)
from pneusid.ident.pem import (
    MAX_EVALUATIONS,
    TOLERANCE,
    LinearBlock,
    check_orders,
    check_size,
    jacobian_covariance,
    reflect,
)
from pneusid.ident.regression import arx
from pneusid.ident.result import IdentifiedModel
from pneusid.ident.simulation import impulse_response, simulate
from pneusid.ident.validation import DEFAULT_MAX_LAG, Figures, polynomial_figures
from pneusid.model import Offsets, PolynomialModel

__all__ = ["OeResult", "oe"]

# The starts of least cost that are scouted, and the Levenberg-Marquardt
# iterations each scout gets before the best goes on alone.
_SCOUTED_STARTS = 3
_SCOUT_ITERATIONS = 8
# The relative gain of a step below which the search leaves the reflection
# coordinates for F's coefficients (see _fit_oe).
_HANDOVER_TOLERANCE = 1e-4


@dataclass(frozen=True, eq=False, kw_only=True)
class OeResult(IdentifiedModel):
    """An estimated output-error model and its figures (returned by :func:`oe`).

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
        ``a = F`` (times ``1 - z^-1`` when the integrator is imposed),
        ``b = [0]*nk + [b1..bnb]``, structure "oe", ``output_error=True``,
        the operating point in ``offsets`` (``y0`` includes the estimated offset).
    nf, nb, nk : int
        The orders (nf counts F's free poles).
    parameters : ndarray, shape (nf + nb + 1,)
        ``[f1..fnf, b1..bnb, y0]`` (``y0`` the estimated output offset, in the
        units of the detrended data).
    covariance : ndarray
        ``sigma^2 (J^T J)^-1`` at the optimum, J the Jacobian of the simulation,
        ``sigma^2 = V N / (N - d)``.
    noise_variance : float
    trend : Trend
        The estimation data's trend, also removed from the validation data.
    condition_number : float
        Of the column-scaled Jacobian at the optimum.
    n_evaluations : int
        Cost evaluations of the search (one regression each, the starts' included).
    converged : bool
        Whether least_squares stopped on its tolerances (else on its budget).
    start : str
        The start the kept estimate came from: "arx", "iv" (three refined IV
        iterations from it), "arx4".. (a higher-order ARX reduced), "arx-inside"
        (its poles pulled inside radius 0.9), "n4sid" (a state-space fit's
        subspace start), or "fir" (nf = 0: no search).
    estimation, validation : Figures
        As for every identification result; the residuals are the simulation
        errors (noise model 1), so the whiteness test does not judge an OE model.
    """

    nf: int
    nb: int
    nk: int
    n_evaluations: int
    converged: bool
    start: str = "arx"

    whiteness_applies = False

    @property
    def parameter_names(self) -> list[str]:
        """``f1..``, ``b1..``, ``y0``."""
        return [f"f{i}" for i in range(1, self.nf + 1)] + [f"b{j}" for j in range(1, self.nb + 1)] + ["y0"]

    def figures_on(self, u: np.ndarray, y: np.ndarray, residuals: np.ndarray | None = None) -> Figures:
        return polynomial_figures(self.a, self.b, u, y, output_error=True, n0=0, n_parameters=self.n_parameters,
                                  **self.figure_options)

    def simulate_deviations(self, u: np.ndarray, y: np.ndarray, *, initial: str = "estimate") -> np.ndarray:
        """Free-run output (deviations)."""
        return simulate(self.a, self.b, u, initial=initial, y=y)

    def predict_deviations(self, u: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
        """k-step prediction: the free run itself (the noise model is 1), with the
        figures' initial conditions."""
        return simulate(self.a, self.b, u, initial=self.figure_options.get("initial", "estimate"), y=y)


# ---------------------------------------------------------------------------
# Separable least squares on the simulation error (the OE fit)
# ---------------------------------------------------------------------------


def _to_reflection(a: np.ndarray) -> np.ndarray | None:
    """The reflection coefficients of a monic polynomial (Levinson step-down), or
    None when a root is on or outside the unit circle: the exact stability test
    (Schur-Cohn: every root inside exactly when every ``|k_m| < 1``), which root
    finding cannot make for a pole within 1e-9 of the circle."""
    a = np.asarray(a, dtype=float)
    k = np.empty(a.size - 1)
    for m in range(a.size - 1, 0, -1):
        km = a[m]
        if not abs(km) < 1.0:
            return None
        k[m - 1] = km
        a = (a[:m] - km * a[m:0:-1]) / (1.0 - km * km)
    return k


def _from_reflection(k: np.ndarray) -> np.ndarray:
    """The monic polynomial in q^-1 with reflection coefficients `k` (Levinson step-up)."""
    a = np.ones(1)
    for km in k:
        a = np.concatenate([a, [0.0]]) + km * np.concatenate([[0.0], a[::-1]])
    return a


# The reflection coefficients are k = _K_LIMIT tanh(w), so |k| < 1 and F is
# stable even where tanh rounds to 1. A slow pole has |k| close to 1 (the ARX
# start of a near-integrator at 0.99996 has k1 = -0.9999999), so the limit
# sits far beyond any such start.
_K_LIMIT = 1.0 - 1e-13


def _to_w(f: np.ndarray) -> np.ndarray:
    """Unconstrained coordinates w = arctanh(k) of a stable monic F."""
    return np.arctanh(np.clip(_to_reflection(f) / _K_LIMIT, -1.0 + 1e-16, 1.0 - 1e-16))


def _from_w(w: np.ndarray) -> np.ndarray:
    """The stable monic F of the coordinates w (inverse of :func:`_to_w`)."""
    return _from_reflection(_K_LIMIT * np.tanh(w))


def numerator_for(u: np.ndarray, y: np.ndarray, f: np.ndarray, nb: int, nk: int) -> np.ndarray:
    """The B (MATLAB layout, ``nk`` leading zeros) of least simulation error for the
    denominator `f`, with the output offset and the initial state estimated: the
    regression the OE search solves at every F (public inside ident: the subspace
    step of :mod:`pneusid.ident.state_space` takes its B from it)."""
    f = np.asarray(f, dtype=float)
    theta = _SeparableOe(u, y, f.size - 1, nb, nk, False, True).solve(f)[0]
    return np.concatenate([np.zeros(nk), theta[:nb]])


# Eigenvalues of the column-scaled Gram matrix below this fraction of the
# largest are directions the data do not determine (a slow free response and the
# constant, say): left out, as a truncated SVD would.
_GRAM_CUTOFF = 1e-13


class _Columns:
    """The regression matrix of one F, ``phi = [long, head]``: the columns that live
    on the whole record (b's filtered inputs and the constant) and the free
    responses of the initial state, which are zero after their first ``rows``
    samples (a stable F's impulse response decays) and are kept only there.
    Its products skip those zeros: on a long record (Silverbox, 52 000 samples)
    they are most of the matrix."""

    def __init__(self, long: np.ndarray, head: np.ndarray):
        self.long, self.head = long, head
        self.n_long, self.rows = long.shape[1], head.shape[0]

    def gram(self) -> np.ndarray:
        """``phi^T phi``."""
        lh = self.long[:self.rows].T @ self.head
        return np.block([[self.long.T @ self.long, lh], [lh.T, self.head.T @ self.head]])

    def rmatvec(self, x: np.ndarray) -> np.ndarray:
        """``phi^T x`` (x one signal or a matrix of them)."""
        return np.concatenate([self.long.T @ x, self.head.T @ x[:self.rows]])

    def matvec(self, theta: np.ndarray) -> np.ndarray:
        """``phi theta`` (theta one parameter vector or a matrix of them)."""
        out = self.long @ theta[:self.n_long]
        out[:self.rows] += self.head @ theta[self.n_long:]
        return out

    def dense(self) -> np.ndarray:
        """phi itself (the covariance at the optimum needs it)."""
        head = np.zeros((self.long.shape[0], self.head.shape[1]))
        head[:self.rows] = self.head
        return np.hstack([self.long, head])


class _Projection:
    """The least-squares fit of y on the columns phi, kept for the Jacobian:
    theta, the residual, and the pseudo-inverse of the column-scaled Gram matrix.

    Solved by the column-scaled normal equations with one step of refinement
    (semi-normal equations); the eigenvalues of the scaled Gram matrix below
    ``_GRAM_CUTOFF`` of the largest are directions the data do not determine
    (a slow free response and the constant, say), left out as a truncated SVD
    would. Why not LAPACK's least-squares drivers: on a few columns and many
    rows the Gram matrix is one matrix product, tens of times faster, and the
    search solves this regression at every step."""

    def __init__(self, phi: _Columns, y: np.ndarray, gram: np.ndarray):
        scale = np.sqrt(np.diag(gram))
        self.scale = np.where(scale > 0, scale, 1.0)
        lam, vec = np.linalg.eigh(gram / np.outer(self.scale, self.scale))
        keep = lam > _GRAM_CUTOFF * lam[-1]
        self._vk, self._lam = vec[:, keep], lam[keep]
        self.phi = phi
        theta = self.gram_solve(phi.rmatvec(y))
        r = y - phi.matvec(theta)
        step = self.gram_solve(phi.rmatvec(r))
        self.theta = theta + step
        self.residual = r - phi.matvec(step)

    def gram_solve(self, rhs: np.ndarray) -> np.ndarray:
        """``(phi^T phi)^+ rhs`` for ``rhs = phi^T x`` (one or several columns)."""
        s = self.scale if rhs.ndim == 1 else self.scale[:, None]
        lam = self._lam if rhs.ndim == 1 else self._lam[:, None]
        return (self._vk @ ((self._vk.T @ (rhs / s)) / lam)) / s


def _delays(x: np.ndarray, first: int, count: int) -> np.ndarray:
    """The (N, count) matrix of ``q^-(first + j) x``, j = 0..count-1 (zeros before the record):
    one strided view of the zero-padded signal, copied once."""
    n = x.shape[0]
    padded = np.concatenate([np.zeros(first + count - 1), x])
    return np.ascontiguousarray(np.lib.stride_tricks.sliding_window_view(padded, count)[:n, ::-1])


class _SeparableOe:
    """The OE simulation error as a function of F alone (variable projection,
    Golub & Pereyra 1973; Ljung 2nd ed. section 10.1).

    For a fixed F the simulated output ``y0 + B/(F I) u`` plus the free
    response of the initial filter state is linear in ``(b, y0, z0)``, so those
    are the least-squares solution of one regression whose columns are
    ``q^-(nk+j) u/(F I)``, the constant, and the free responses
    ``q^-i h`` (h the impulse response of ``1/(F I)``, as the figures' initial
    state fit :func:`pneusid.ident.simulation.simulate` uses them). What is left for the
    nonlinear search is F: ``nf`` numbers, its coefficients ``x = f[1:]``
    (:meth:`residuals`, :meth:`jacobian`) or its reflection coordinates ``w``
    (:meth:`residuals_w`, :meth:`jacobian_w`; every w a stable F).

    Levenberg-Marquardt asks for the residuals and then the Jacobian at the
    same point: the regression of the last point is kept for it.
    """

    def __init__(self, u: np.ndarray, y: np.ndarray, nf: int, nb: int, nk: int, integrator: bool,
                 estimate_initial: bool):
        self.u, self.y = u, y
        self.nf, self.nb, self.nk, self.integrator = nf, nb, nk, integrator
        self.estimate_initial = estimate_initial
        n_den = nf + 1 + int(integrator)
        self.n_state = max(n_den, nk + nb) - 1 if estimate_initial else 0
        self.n_evaluations = 0
        self._last: tuple[bytes, _Projection] | None = None

    def denominator(self, f: np.ndarray) -> np.ndarray:
        return np.convolve(f, [1.0, -1.0]) if self.integrator else f

    @property
    def has_offset(self) -> bool:
        """Whether y0 is a column (with an integrator the free responses hold the constant)."""
        return not (self.integrator and self.n_state > 0)

    def columns(self, f: np.ndarray) -> _Columns:
        """The regression matrix [b columns, y0 column, initial-state columns] for F."""
        den = self.denominator(f)
        n = self.u.shape[0]
        nb, off = self.nb, int(self.has_offset)
        long = np.empty((n, nb + off))
        long[:, :nb] = _delays(scipy.signal.lfilter([1.0], den, self.u), self.nk, nb)
        # With an integrator the free responses hold the constant: y0 is the
        # start's own, fitted afterwards (see _fit_oe).
        if off:
            long[:, nb] = 1.0
        if not self.n_state:
            return _Columns(long, np.zeros((0, 0)))
        a_full = np.concatenate([den, np.zeros(self.n_state + 1 - den.size)])
        h = impulse_response(a_full, n)
        rows = min(n, h.size + self.n_state)  # the free responses have decayed after these
        return _Columns(long, _delays(np.concatenate([h, np.zeros(rows - h.size)]), 0, self.n_state))

    def projection(self, f: np.ndarray) -> _Projection | None:
        """The regression for F, or None when its columns are not finite."""
        with np.errstate(over="ignore", invalid="ignore"):  # a diverged F's columns: refused below
            phi = self.columns(f)
            gram = phi.gram()
        if not np.all(np.isfinite(gram)):  # a column that is not finite makes its diagonal entry so
            return None
        return _Projection(phi, self.y, gram)

    def solve(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the linear parameters, the simulation error y - y_hat) for F."""
        proj = self.projection(f)
        if proj is None:
            return np.zeros(self.nb + int(self.has_offset) + self.n_state), np.full(self.y.shape[0], np.inf)
        return proj.theta, proj.residual

    def _at(self, x: np.ndarray) -> _Projection | None:
        key = x.tobytes()
        if self._last is None or self._last[0] != key:
            self.n_evaluations += 1
            f = np.concatenate([[1.0], x])
            self._last = (key, self.projection(f) if _to_reflection(f) is not None else None)
        return self._last[1]

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """The simulation error at ``F = [1, x]``; infinite where F is not stable (or
        its simulation not finite), which Levenberg-Marquardt refuses as a step."""
        proj = self._at(x)
        return np.full(self.y.shape[0], np.inf) if proj is None else proj.residual

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """d e / d f, Kaufman's approximation of the variable-projection Jacobian
        (Kaufman 1975; Golub & Pereyra 2003 section 3): ``P_perp d(phi theta)/d f``.

        Every column of phi but the constant is a signal filtered by 1/(F I), so
        ``d (phi theta) / d f_i = -q^-i y_lin / F`` with ``y_lin`` the fitted
        output less its offset: nf shifts of one filtered signal."""
        proj = self._at(x)
        y_lin = self.y - proj.residual
        if self.has_offset:
            y_lin = y_lin - proj.theta[self.nb]
        d = _delays(scipy.signal.lfilter([1.0], np.concatenate([[1.0], x]), y_lin), 1, self.nf)  # -d y_hat/d f
        return d - proj.phi.matvec(proj.gram_solve(proj.phi.rmatvec(d)))  # d e / d f = P_perp (-d y_hat / d f)

    def residuals_w(self, w: np.ndarray) -> np.ndarray:
        """:meth:`residuals` in the reflection coordinates w (every w a stable F)."""
        return self.residuals(_from_w(w)[1:])

    def jacobian_w(self, w: np.ndarray) -> np.ndarray:
        """:meth:`jacobian` chained to w; d f / d w, a small nf x nf matrix, by
        central differences (polynomial arithmetic only)."""
        h = 1e-7
        dfdw = np.column_stack([(_from_w(w + h * e_j)[1:] - _from_w(w - h * e_j)[1:]) / (2 * h)
                                for e_j in np.eye(w.size)])
        return self.jacobian(_from_w(w)[1:]) @ dfdw


def _iv_start(u: np.ndarray, y: np.ndarray, f: np.ndarray, b: np.ndarray, nf: int, nb: int, nk: int,
              integrator: bool, iterations: int = 3) -> list[np.ndarray]:
    """F of the instrumental-variable estimates (Ljung section 7.6; Young's simplified
    refined IV): the instruments are the lagged noise-free simulation of the
    previous estimate, data and instruments prefiltered by its 1/F. One F per
    iteration; an iteration that would leave the unit circle stops it."""
    out = []
    n0 = max(nf, nk + nb - 1) + 1
    target = np.diff(y, prepend=y[0]) if integrator else y
    for _ in range(iterations):
        if f.size > 1 and not np.all(np.abs(np.roots(f)) < 1.0):
            break
        x = scipy.signal.lfilter(b, f, u)                    # noise-free output of the current estimate
        yf, uf, xf = (scipy.signal.lfilter([1.0], f, s) for s in (target, u, x))
        n = y.shape[0]
        phi = np.column_stack([-yf[n0 - i:n - i] for i in range(1, nf + 1)]
                              + [uf[n0 - nk - j:n - nk - j] for j in range(nb)])
        zeta = np.column_stack([-xf[n0 - i:n - i] for i in range(1, nf + 1)]
                               + [uf[n0 - nk - j:n - nk - j] for j in range(nb)])
        try:
            theta = np.linalg.solve(zeta.T @ phi, zeta.T @ yf[n0:])
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(theta)):
            break
        f = np.concatenate([[1.0], theta[:nf]])
        b = np.concatenate([np.zeros(nk), theta[nf:]])
        out.append(f)
    return out


@dataclass(frozen=True)
class _OeFit:
    theta: np.ndarray            # [f1..fnf, b1..bnb, y0]
    covariance: np.ndarray
    noise_variance: float
    condition_number: float
    n_evaluations: int
    converged: bool
    start: str
    start_costs: dict


def _starts(u: np.ndarray, y: np.ndarray, block: LinearBlock, ts_s: float) -> dict[str, np.ndarray]:
    """The starting F of the search, by name: the ARX estimate of the same orders
    (MATLAB ``oe``'s start), its refined instrumental-variable iterations, and the
    ARX estimates one and two orders up reduced to nf poles (their nf slowest),
    which catch a slow pole that the low-order ARX trades for the noise."""
    nf, nb, nk, integrator = block.nf, block.nb, block.nk, block.integrator
    starts: dict[str, np.ndarray] = {}
    if nf == 0:
        return {"fir": np.ones(1)}
    try:
        start = arx(u, y, nf, nb, nk, ts_s, integrator=integrator)
        f_arx = np.concatenate([[1.0], start.parameters[:nf]])
        starts["arx"] = f_arx
        iv = _iv_start(u, y, reflect(f_arx), np.asarray(start.b, dtype=float), nf, nb, nk, integrator)
        if iv:
            starts["iv"] = iv[-1]
    except IdentificationError:
        starts["rest"] = np.concatenate([[1.0], np.zeros(nf)])
    for extra in (1, 2):
        try:
            high = arx(u, y, nf + extra, nb + extra, nk, ts_s, integrator=integrator)
        except IdentificationError:
            continue
        poles = np.roots(np.concatenate([[1.0], high.parameters[:nf + extra]]))
        poles = np.where(np.abs(poles) >= 1.0, 0.98 / np.conj(poles), poles)
        keep = poles[np.argsort(-np.abs(poles))][:nf]
        if np.iscomplexobj(keep) and np.any(np.abs(np.imag(np.poly(keep))) > 1e-9):
            continue  # the nf slowest split a conjugate pair
        starts[f"arx{nf + extra}"] = np.real(np.poly(keep))
    # The ARX poles pulled in to radius 0.9: near the circle the search's
    # coordinates flatten out, and a start there can stall on a second integrator.
    for name, f in list(starts.items())[:1]:
        poles = np.roots(f)
        radius = np.abs(poles)
        if np.any(radius > 0.9):
            starts[f"{name}-inside"] = np.real(np.poly(np.where(radius > 0.9, 0.9 * poles / radius, poles)))
    return starts


def _stable_start(f: np.ndarray) -> np.ndarray:
    """A starting F made stable: roots outside the unit circle reflected into it
    (:func:`pneusid.ident.pem.reflect`), any left on it pulled in to radius 0.98."""
    if _to_reflection(f) is None:
        f = reflect(f)
    if _to_reflection(f) is None:
        f = np.real(np.poly(0.98 * np.roots(f)))
    return f


def _fit_oe(u: np.ndarray, y: np.ndarray, block: LinearBlock, ts_s: float, *,
            estimate_initial: bool, extra_starts: dict | None = None) -> _OeFit:
    """Minimise the simulation error ``||y - y0 - B/(F I) u - free response||`` from several starts.

    Every start's cost is evaluated first (one regression each); the
    ``_SCOUTED_STARTS`` of least cost get ``_SCOUT_ITERATIONS`` of
    Levenberg-Marquardt (:func:`scipy.optimize.least_squares`, ``method="lm"``)
    over F's reflection coordinates, and the best of them goes on to
    convergence (the module docstring says how); b, y0 and the initial state
    are solved exactly at every F (:class:`_SeparableOe`). Levenberg-Marquardt
    accepts only steps that lower the cost, so the estimate is never worse
    than the best start.
    """
    import scipy.optimize  # heavy; only the fit needs it

    problem = _SeparableOe(u, y, block.nf, block.nb, block.nk, block.integrator, estimate_initial)
    starts = {**(extra_starts or {}), **_starts(u, y, block, ts_s)}
    start_costs: dict = {}
    if block.nf == 0:  # no poles to search: one regression
        f, best_name, converged = np.ones(1), "fir", True
    else:
        scored = []
        for name, f0 in starts.items():
            x0 = _stable_start(np.asarray(f0, dtype=float))[1:]
            e0 = problem.residuals(x0)
            start_costs[name] = float(e0 @ e0)
            if math.isfinite(start_costs[name]):
                scored.append((start_costs[name], name, x0))
        if not scored:
            raise IdentificationError("oe: every start of the search simulates to a non-finite output")
        scored.sort(key=lambda t: t[0])

        def lm(fun, jac, x0, budget, tolerance=TOLERANCE):
            e0 = fun(x0)
            if not np.all(np.isfinite(e0)):
                # a start on the unit circle (reflection coordinates rounded to tanh(w) = 1, then handed to
                # the search in F's coefficients): no step from there; the estimate stays where it was
                return math.inf, x0, False
            sol = scipy.optimize.least_squares(fun, x0, jac=jac, method="lm", x_scale="jac", ftol=tolerance,
                                               xtol=TOLERANCE, gtol=TOLERANCE, max_nfev=budget)
            e = fun(sol.x)
            return float(e @ e), sol.x, sol.status > 0

        def in_w(x):
            return _to_w(np.concatenate([[1.0], x]))

        # The scouts: a few iterations in the reflection coordinates, where every
        # step is stable and a pole can walk along the circle's edge; a scout
        # whose steps gain less than _HANDOVER_TOLERANCE of its cost stops there.
        scouts = []
        for _, name, x0 in scored[:_SCOUTED_STARTS]:
            cost, w, _ = lm(problem.residuals_w, problem.jacobian_w, in_w(x0), _SCOUT_ITERATIONS * (block.nf + 1),
                            _HANDOVER_TOLERANCE)
            scouts.append((cost, name, _from_w(w)[1:]))
        cost, best_name, x = min(scouts, key=lambda t: t[0])
        # The best on in the reflection coordinates until a step gains less than
        # _HANDOVER_TOLERANCE of the cost, then to convergence in F's coefficients:
        # near a slow interior pole (a reflection coefficient near 1) the
        # reflection coordinates flatten out and Levenberg-Marquardt crawls
        # (hundreds of steps, each gaining 1e-6 of the cost), where in the
        # coefficients it converges in tens. Where that stops on its budget, the
        # reflection coordinates carry on.
        cost_w, w, _ = lm(problem.residuals_w, problem.jacobian_w, in_w(x), MAX_EVALUATIONS, _HANDOVER_TOLERANCE)
        if cost_w <= cost:
            cost, x = cost_w, _from_w(w)[1:]
        cost_f, x_f, converged = lm(problem.residuals, problem.jacobian, x, MAX_EVALUATIONS)
        if cost_f <= cost:
            cost, x = cost_f, x_f
        if not converged:
            cost_w, w, converged = lm(problem.residuals_w, problem.jacobian_w, in_w(x), MAX_EVALUATIONS)
            if cost_w <= cost:
                cost, x = cost_w, _from_w(w)[1:]
        f = np.concatenate([[1.0], x])
    if not block.stable(f):  # a pole that root finding puts on the circle (tanh(w) rounded to 1)
        raise IdentificationError(f"oe: the search ended with a pole on the unit circle (nf={block.nf}, "
                                  f"nb={block.nb}, nk={block.nk}); the data do not support that many poles")
    lin, e = problem.solve(f)
    nb = block.nb
    b = lin[:nb]
    has_y0 = problem.has_offset
    theta = np.concatenate([f[1:], b, [lin[nb] if has_y0 else 0.0]])
    if not has_y0:
        # The free responses of an integrating model hold the constant; y0 is
        # then the offset of the simulation from rest (the position it starts from).
        theta[-1] = float(np.mean(y - block.output(theta, u)))
    covariance, sigma2, cond = _oe_covariance(problem, f, lin, e, has_y0, block, theta, u, y)
    return _OeFit(theta=theta, covariance=covariance, noise_variance=sigma2, condition_number=cond,
                  n_evaluations=problem.n_evaluations, converged=converged, start=best_name,
                  start_costs=start_costs)


def _oe_covariance(problem, f, lin, e, has_y0, block, theta, u, y):
    """``sigma^2 (J^T J)^-1`` of ``[f, b, y0]`` with J the Jacobian of the
    simulation in all parameters, the initial state's included (then dropped:
    the marginal covariance of the ones reported). The columns of F by central
    differences at fixed linear parameters; the others are the regression's."""
    nf = block.nf
    phi = problem.columns(f).dense()
    cols = []
    for i in range(1, nf + 1):
        h = 1e-6 * max(1.0, abs(f[i]))
        fp, fm = f.copy(), f.copy()
        fp[i] += h
        fm[i] -= h
        cols.append((problem.columns(fp).matvec(lin) - problem.columns(fm).matvec(lin)) / (2 * h))
    jac = np.column_stack(cols + [phi]) if cols else phi
    covariance, sigma2, cond = jacobian_covariance(jac, e)
    k = nf + block.nb + int(has_y0)
    cov = np.zeros((nf + block.nb + 1,) * 2)
    cov[:k, :k] = covariance[:k, :k]
    if not has_y0:  # y0 of the simulation from rest: its variance from that fit
        rest = jacobian_covariance(block.jacobian(theta, u), y - block.output(theta, u))[0]
        cov[-1, -1] = rest[-1, -1]
    return cov, sigma2, cond


def oe(u: Any, y: Any = None, nf: Any = None, nb: Any = None, nk: Any = None, ts_s: Any = None, *,
       integrator: bool = False, detrend: str | None = None, validation: Any = None,
       split: float | None = None, prediction_horizon: int = 1, initial: str = "estimate",
       max_lag: int = DEFAULT_MAX_LAG, ts: Any = None) -> OeResult:
    """Estimate an output-error model by prediction-error minimisation (MATLAB ``oe(data, [nb nf nk])``).

    Parameters
    ----------
    u : array_like, shape (N,), RunLog or IdData
        Input, or a rig log / identification data (then `y` None and the
        orders by keyword).
    y : array_like, shape (N,)
        Output.
    nf : int
        Poles of F (>= 0; called ``na`` on the command line, for every structure).
    nb : int
        Coefficients of B, >= 1.
    nk : int
        Input delay, >= 0.
    ts_s : float
        Sample time in s (from the log or IdData when given). ``ts=``, its old name, is still
        accepted (keyword-only, with a DeprecationWarning).
    integrator : bool, keyword-only
        Impose a pole at z = 1 (denominator ``F (1 - q^-1)``).
    detrend : {None, "mean", "linear"}, keyword-only
        The estimation data's trend, removed from both data sets (as :func:`pneusid.ident.regression.arx`).
    validation, split, prediction_horizon, initial, max_lag : keyword-only
        As :func:`pneusid.ident.regression.arx`. The k-step prediction of an OE model
        is its free run (noise model 1).

    Returns
    -------
    OeResult

    Raises
    ------
    ParameterError, ParameterTypeError
        As :func:`pneusid.ident.regression.arx`.
    IdentificationError
        Constant input or output, too few samples for the orders.

    Examples
    --------
    Data from an output-error system (white noise on the output, not through 1/F):

    >>> from pneusid.ident import simulate
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(2000)
    >>> y = simulate([1, -0.9], [0, 0.5], u) + 0.2 * rng.standard_normal(2000)
    >>> m = oe(u, y, 1, 1, 1, 0.01)
    >>> np.round(m.a, 2).tolist(), np.round(m.b, 2).tolist(), m.structure
    ([1.0, -0.9], [0.0, 0.5], 'oe')
    """
    if (is_runlog(u) or is_iddata(u)) and y is not None and not hasattr(y, "__len__"):
        raise ParameterTypeError("oe(log, ...): with a RunLog or IdData pass nf, nb, nk by keyword")
    data, val_pair = estimation_and_validation(u, y, v.renamed(ts_s, "ts_s", ts, "ts"), validation, split)
    nf, nb, nk, integrator = check_orders(nf, nb, nk, integrator)
    prediction_horizon, max_lag = check_figure_options(prediction_horizon, initial, max_lag)
    block = LinearBlock(nf, nb, nk, integrator)
    check_size(data.u.shape[0], block.size, "data")
    check_excitation(data.u, data.y, "data")
    if val_pair is not None:
        check_size(val_pair[0].shape[0], block.size, "validation")
        check_excitation(*val_pair, "validation")
    return estimate_oe(data, val_pair, block, detrend=detrend, initial=initial,
                     prediction_horizon=prediction_horizon, max_lag=max_lag)


def estimate_oe(data, val_pair, block: LinearBlock, *, detrend, initial: str, prediction_horizon: int,
              max_lag: int, extra_starts: Callable | None = None, structure: str = "oe",
              result_type: type = None, **fields) -> OeResult:
    """The OE estimate and its result on checked data: what :func:`oe` and the
    prediction-error refinement of :func:`pneusid.ident.state_space.ss` share.
    `extra_starts(u, y)` gives more starting F by name (computed on the detrended data)."""
    trend = trend_of(data.u, data.y, detrend)
    ud, yd = trend.remove(data.u, data.y)
    extra = extra_starts(ud, yd) if extra_starts is not None else None
    # One BLAS thread for the search: its products are tall and at most a few tens
    # of columns wide, memory-bound, where a thread pool gains nothing; on a shared
    # machine OpenBLAS's pool then stalls on every product (Silverbox OE(4,4) took
    # 4x to 10x longer with two threads on the 2-core machine whose other core was busy).
    with threadpool_limits(limits=1, user_api="blas"):
        fit = _fit_oe(ud, yd, block, data.ts_s, estimate_initial=initial == "estimate", extra_starts=extra)
    covariance, sigma2, cond = fit.covariance, fit.noise_variance, fit.condition_number
    f, den, b = block.polynomials(fit.theta)
    dy = float(fit.theta[-1])
    model = PolynomialModel(den, b, data.ts_s, structure=structure, output_error=True, integrator=block.integrator,
                            offsets=Offsets(trend.u_offset, trend.y_offset + dy), **model_units(data))
    val_data = None
    if val_pair is not None:
        vu, vy = trend.remove(*val_pair)
        val_data = (vu, vy - dy)
    return (result_type or OeResult)(
        model=model, nf=block.nf, nb=block.nb, nk=block.nk, parameters=fit.theta, covariance=covariance,
        noise_variance=sigma2, trend=trend, validation_trend=trend if val_pair is not None else None,
        condition_number=cond, n_evaluations=fit.n_evaluations, converged=fit.converged, start=fit.start,
        estimation_deviations=(ud, yd - dy), validation_deviations=val_data,
        figure_options=dict(prediction_horizon=prediction_horizon, initial=initial, max_lag=max_lag), **fields,
    )


