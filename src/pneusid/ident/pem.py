"""Prediction-error minimisation of a linear block: the engine the output-error
and Hammerstein models share.

The linear block is ``y_hat = y0 + B/(F I) v`` (``I = 1 - q^-1`` when the
integrator is imposed, else 1) with the parameters
``theta = [f1..fnf, b1..bnb, y0]`` (:class:`LinearBlock`), started from the ARX
estimate of the same orders as MATLAB's ``oe`` starts (unstable starting poles
reflected into the unit circle). :func:`pem_fit` minimises the simulation error
by :func:`scipy.optimize.least_squares` (trust-region reflective, with bounds)
with the analytic Jacobian, each column one scipy ``lfilter`` of the data (no
loop over samples)::

    d y_hat / d b_j = q^-(nk+j) v / (F I),     d y_hat / d f_i = -q^-i y_lin / F,     d y_hat / d y0 = 1

A step that would make F unstable is refused (its simulation is not finite;
the trust region shrinks). :func:`jacobian_covariance` gives the estimate's
covariance ``sigma^2 (J^T J)^-1`` at the optimum.

:func:`pneusid.ident.block_oriented.hammerstein` fits its input nonlinearity and
this block with :func:`pem_fit`; :func:`pneusid.ident.output_error.oe` searches F
alone by variable projection and uses :class:`LinearBlock` for the orders, the
start and the polynomials. Nothing here is in ``__all__``: it is the stage's
shared core, public inside :mod:`pneusid.ident`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import scipy.signal

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterTypeError
from pneusid.ident.regression import arx

__all__: list[str] = []

# Stop when the relative reduction of the cost (and the step) falls below this.
TOLERANCE = 1e-10
MAX_EVALUATIONS = 400


def reflect(poly: np.ndarray) -> np.ndarray:
    """A monic polynomial in q^-1 with its roots outside the unit circle moved to 1/conj(p)."""
    if poly.size <= 1:
        return poly
    roots = np.roots(poly)
    big = np.abs(roots) >= 1.0
    if not big.any():
        return poly
    roots[big] = 0.98 / np.conj(roots[big])  # strictly inside, away from the circle
    return np.real(np.poly(roots))


def shift(x: np.ndarray, k: int) -> np.ndarray:
    """q^-k x: x delayed by k samples (zeros before the record)."""
    if k == 0:
        return x
    out = np.zeros_like(x)
    out[k:] = x[:-k]
    return out


@dataclass(frozen=True)
class PemFit:
    theta: np.ndarray
    jacobian: np.ndarray
    residuals: np.ndarray
    n_evaluations: int
    converged: bool


def pem_fit(theta0: np.ndarray, simulate_fn: Callable, jacobian_fn: Callable, y: np.ndarray,
             lower: np.ndarray, upper: np.ndarray) -> PemFit:
    """least_squares on the simulation error ``y_hat(theta) - y`` with an analytic Jacobian.

    `simulate_fn(theta)` returns y_hat, or None when theta makes the model
    unstable (then the residuals are not finite and least_squares shrinks its
    trust region, :func:`scipy.optimize.least_squares` with ``method="trf"``).
    """
    import scipy.optimize  # heavy (start-up of the CLI); only the fit needs it

    n = y.shape[0]
    bad = np.full(n, np.inf)

    def fun(theta):
        yh = simulate_fn(theta)
        return bad if yh is None else yh - y

    def jac(theta):
        return jacobian_fn(theta)

    sol = scipy.optimize.least_squares(fun, theta0, jac=jac, bounds=(lower, upper), method="trf",
                                       x_scale="jac", ftol=TOLERANCE, xtol=TOLERANCE, gtol=TOLERANCE,
                                       max_nfev=MAX_EVALUATIONS)
    return PemFit(theta=sol.x, jacobian=jacobian_fn(sol.x), residuals=-fun(sol.x), n_evaluations=int(sol.nfev),
                converged=bool(sol.status > 0))


def jacobian_covariance(jacobian: np.ndarray, residuals: np.ndarray) -> tuple[np.ndarray, float, float]:
    """``sigma^2 (J^T J)^-1`` from the SVD of the column-scaled J; sigma^2; the
    condition number of the column-scaled J."""
    n, d = jacobian.shape
    scale = np.linalg.norm(jacobian, axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    _, sv, vt = np.linalg.svd(jacobian / scale, full_matrices=False)
    sigma2 = float(residuals @ residuals) / max(n - d, 1)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    with np.errstate(divide="ignore"):
        inv = (vt.T / sv**2) @ vt
    return sigma2 * inv / np.outer(scale, scale), sigma2, cond


class LinearBlock:
    """y_hat = y0 + B/(F I) v, the parameters theta_lin = [f1..fnf, b1..bnb, y0]."""

    def __init__(self, nf: int, nb: int, nk: int, integrator: bool):
        self.nf, self.nb, self.nk, self.integrator = nf, nb, nk, integrator

    @property
    def size(self) -> int:
        return self.nf + self.nb + 1

    def polynomials(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, the full denominator F I, b) of theta."""
        f = np.concatenate([[1.0], theta[:self.nf]])
        den = np.convolve(f, [1.0, -1.0]) if self.integrator else f
        b = np.concatenate([np.zeros(self.nk), theta[self.nf:self.nf + self.nb]])
        return f, den, b

    def stable(self, f: np.ndarray) -> bool:
        return f.size == 1 or bool(np.all(np.abs(np.roots(f)) < 1.0))

    def output(self, theta: np.ndarray, v_in: np.ndarray) -> np.ndarray | None:
        f, den, b = self.polynomials(theta)
        if not self.stable(f):
            return None
        with np.errstate(over="ignore", invalid="ignore"):
            yh = scipy.signal.lfilter(b, den, v_in)
        if not np.all(np.isfinite(yh)):
            return None
        return theta[-1] + yh

    def jacobian(self, theta: np.ndarray, v_in: np.ndarray) -> np.ndarray:
        f, den, b = self.polynomials(theta)
        n = v_in.shape[0]
        jac = np.empty((n, self.size))
        w = scipy.signal.lfilter([1.0], den, v_in)           # v / (F I)
        y_lin = scipy.signal.lfilter(b, den, v_in)           # B v / (F I)
        s = scipy.signal.lfilter([1.0], f, y_lin)            # y_lin / F
        for i in range(1, self.nf + 1):
            jac[:, i - 1] = -shift(s, i)
        for j in range(self.nb):
            jac[:, self.nf + j] = shift(w, self.nk + j)
        jac[:, -1] = 1.0
        return jac

    def start(self, u: np.ndarray, y: np.ndarray, ts_s: float, v_in: np.ndarray) -> np.ndarray:
        """theta_lin from the ARX estimate of the same orders on (v, y) (MATLAB ``oe``'s start)."""
        na = self.nf if self.nf > 0 or self.integrator else 1
        try:
            start = arx(v_in, y, na, self.nb, self.nk, ts_s, integrator=self.integrator)
            f = start.a if not self.integrator else np.concatenate([[1.0], start.parameters[:self.nf]])
            f = reflect(np.asarray(f, dtype=float))[: self.nf + 1]
            b = np.asarray(start.b[self.nk:], dtype=float)
        except IdentificationError:
            f = np.concatenate([[1.0], np.zeros(self.nf)])
            b = np.zeros(self.nb)
        f = np.concatenate([f, np.zeros(self.nf + 1 - f.size)])
        theta = np.concatenate([f[1:], b, [0.0]])
        yh = self.output(theta, v_in)
        if yh is None:
            theta[: self.nf] = 0.0
            yh = self.output(theta, v_in)
        theta[-1] = float(np.mean(y - yh))  # the best offset for this start
        return theta


def check_orders(nf: Any, nb: Any, nk: Any, integrator: Any) -> tuple[int, int, int, bool]:
    if nf is None or nb is None or nk is None:
        raise ParameterTypeError(f"needs nf (na), nb and nk; got nf={nf!r}, nb={nb!r}, nk={nk!r}")
    integrator = v.flag(integrator, "integrator")
    return (v.integer(nf, "na", minimum=0), v.integer(nb, "nb", minimum=1), v.integer(nk, "nk", minimum=0),
            integrator)


def check_size(n: int, d: int, name: str) -> None:
    if n <= 2 * d:
        raise IdentificationError(f"{name}: {n} samples are too few for {d} parameters (need more than {2 * d})")
