"""Free-run simulation and k-step prediction of a polynomial model (MATLAB
``sim``, ``compare``'s initial conditions, ``predict``).

:func:`simulate` and :func:`predict` check their arguments; the figures and
the estimators, whose arrays are already checked, call :func:`simulate_arrays`,
:func:`simulate_from_data` and :func:`one_step_errors` (the stage's shared core:
public inside :mod:`pneusid.ident`, not in ``__all__``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pneusid import _validate as v
from pneusid._lfilter import lfilter
from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.ident.data import INITIAL_CONDITIONS, as_pair, as_signal
from pneusid.ident.least_squares import TSQR_BLOCK_ROWS, r_factor_blocked
from pneusid.model import polynomials

__all__ = ["simulate", "predict"]

# An impulse response that has decayed below this (relative to its peak) is
# taken as zero from there on: the rest would only be subnormal numbers, whose
# arithmetic is a hundred times slower on x86 and changes nothing.
_DECAYED = 1e-18
_IMPULSE_CHUNK = 4096


def impulse_response(a: np.ndarray, n: int) -> np.ndarray:
    """h(k), k = 0..L-1, of 1/A(q) (L <= n): cut where a stable A's response has
    decayed below ``_DECAYED`` of its peak (the rest is zero to double precision)."""
    impulse = np.zeros(min(n, _IMPULSE_CHUNK))
    impulse[0] = 1.0
    state = np.zeros(a.size - 1)
    parts, peak, done = [], 0.0, 0
    while done < n:
        m = min(_IMPULSE_CHUNK, n - done)
        chunk, state = lfilter([1.0], a, impulse[:m] if done == 0 else np.zeros(m), zi=state)
        parts.append(chunk)
        done += m
        peak = max(peak, float(np.max(np.abs(chunk))))
        if not math.isfinite(peak):  # diverged: the free run is meaningless from here
            return np.full(n, np.nan)
        tail = max(float(np.max(np.abs(chunk[-a.size:]))), float(np.max(np.abs(state), initial=0.0)))
        if tail <= _DECAYED * peak:
            break
    return np.concatenate(parts)


def _initial_state_fit(a: np.ndarray, b: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Free run with the initial filter state fitted to y (MATLAB ``compare``'s ``'e'``).

    The zero-input response from the transposed-direct-form-II state ``e_i`` is
    the impulse response h of 1/A delayed by i samples, so the least-squares
    state solves ``min || y - forced - [h, q^-1 h, ...] z0 ||``: one IIR filter
    for h (cut where it has decayed), and for a stable model only the rows where
    h lives take part (the others are zero in every column).
    """
    n = u.shape[0]
    n_state = max(a.size, b.size) - 1
    forced = lfilter(b, a, u)
    if n_state == 0:
        return forced
    a_full = np.concatenate([a, np.zeros(n_state + 1 - a.size)])
    h = impulse_response(a_full, n)
    rows = min(n, h.size + n_state)
    target = (y - forced)[:rows]
    # An unstable model's free run overflows (impulse_response then returns NaN): no initial
    # state makes it fit, and LAPACK must not see the non-finite columns (it prints to the
    # terminal and raises). The free run is returned as diverged, which fit_percent scores -inf.
    if not (np.all(np.isfinite(h)) and np.all(np.isfinite(target))):
        return np.full(n, np.nan)
    cols = []
    for i in range(n_state):  # h delayed by i samples, zero where it has decayed
        col = np.zeros(rows)
        m = min(h.size, rows - i)
        col[i:i + m] = h[:m]
        cols.append(col)
    if rows <= TSQR_BLOCK_ROWS:
        z0, *_ = np.linalg.lstsq(np.column_stack(cols), target, rcond=None)
    else:  # a long response (an integrator, a slow or unstable pole): blocked QR
        r = r_factor_blocked(cols, np.ones(n_state), target)
        z0, *_ = np.linalg.lstsq(r[:n_state, :n_state], r[:n_state, n_state], rcond=None)
    out = forced.copy()
    out[:rows] += sum(z0[i] * cols[i] for i in range(n_state))
    return out


def simulate(a: Any, b: Any, u: Any, *, initial: str = "zero", y: Any = None) -> np.ndarray:
    """Free-run simulation ``y_hat = B(q)/A(q) u`` (MATLAB ``sim``/``compare`` with k = inf).

    Parameters
    ----------
    a, b : array_like
        MATLAB-layout polynomials in ``q^-1``.
    u : array_like, shape (N,)
        Input.
    initial : {"zero", "data", "estimate"}, keyword-only
        Initial conditions. ``"zero"``: zero past (MATLAB ``'z'``).
        ``"data"``: the first ``n0 = max(na, len(b) - 1)`` outputs are the measured
        ones and the recursion starts from them (sysidentpy's free-run convention).
        ``"estimate"``: the initial filter state is the least-squares fit of the
        simulated to the measured output over the whole record (MATLAB's default
        ``'e'``; the filter state spans all initial conditions of the order
        ``max(na, nk + nb - 1)`` realisation MATLAB uses). ``"data"`` and
        ``"estimate"`` need `y`.
    y : array_like, shape (N,), optional, keyword-only
        Measured output.

    Returns
    -------
    ndarray, shape (N,)
        With ``initial="estimate"``, NaN throughout when the model's free run
        diverges (an unstable model: no initial state fits it).

    Examples
    --------
    >>> simulate([1.0, -0.5], [0.0, 1.0], np.ones(4))
    array([0.  , 1.  , 1.5 , 1.75])
    """
    a, b = polynomials(a, b, name="")
    u = as_signal(u, "u")
    v.choice(initial, "initial", INITIAL_CONDITIONS)
    if initial != "zero":
        if y is None:
            raise ParameterTypeError(f"simulate(initial={initial!r}) needs the measured output y")
        y = as_signal(y, "y")
        if y.shape[0] != u.shape[0]:
            raise ParameterError(
                f"u and y must have the same length; got len(u)={u.shape[0]}, len(y)={y.shape[0]}"
            )
    return simulate_arrays(a, b, u, initial, y)


def simulate_arrays(a: np.ndarray, b: np.ndarray, u: np.ndarray, initial: str, y: np.ndarray | None) -> np.ndarray:
    """:func:`simulate` on checked arrays (the figures call it on their own data)."""
    if initial == "zero":
        return lfilter(b, a, u)
    if initial == "data":
        return simulate_from_data(a, b, u, y)
    with np.errstate(over="ignore", invalid="ignore"):
        return _initial_state_fit(a, b, u, y)


def predict(a: Any, b: Any, u: Any, y: Any, k: int = 1) -> np.ndarray:
    """k-step-ahead prediction ``y_hat(t | t - k)`` of an ARX model (MATLAB
    ``predict(sys, data, k)``; Ljung eq. (3.31)).

    With ``y_hat_h(t) = y_hat(t | t - h)`` and ``y_hat_m = y`` for ``m <= 0``, the
    ARX predictor obeys ``y_hat_h(t) = -sum_i a_i y_hat_{h-i}(t-i) + B(q) u(t)``:
    k vectorised passes, one per horizon. The first ``n0 = max(na, len(b) - 1)``
    samples, which have no full past in the record, are the measured ones (as in
    :func:`simulate` with ``initial="data"``, which ``k >= N`` reproduces).

    Parameters
    ----------
    a, b : array_like
        MATLAB-layout polynomials in ``q^-1``.
    u, y : array_like, shape (N,)
        Input and measured output.
    k : int
        Prediction horizon >= 1.

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> predict([1.0, -0.5], [0.0, 1.0], np.ones(4), np.array([0.0, 1.0, 2.0, 3.0]))
    array([0. , 1. , 1.5, 2. ])
    """
    a, b = polynomials(a, b, name="")
    u, y, _ = as_pair(u, y, "data")
    k = v.integer(k, "k", minimum=1)
    n = y.shape[0]
    na = a.size - 1
    n0 = min(max(na, b.size - 1), n)
    forced = np.convolve(u, b)[:n]  # B(q) u(t), exact for t >= n0
    k = min(k, max(n - n0, 1))
    history: dict[int, np.ndarray] = {}  # history[h] = y_hat_h; h <= 0 is the data
    yh = y
    for h in range(1, k + 1):
        yh = y.copy()
        acc = forced[n0:].copy()
        for i in range(1, na + 1):
            past = history[h - i] if h - i > 0 else y
            acc -= a[i] * past[n0 - i : n - i]
        yh[n0:] = acc
        history[h] = yh
        history.pop(h - na, None)  # only the last na horizons are read again
    return yh


def one_step_errors(a: np.ndarray, b: np.ndarray, u: np.ndarray, y: np.ndarray, n0: int) -> np.ndarray:
    """One-step errors e(t) = A(q) y(t) - B(q) u(t), t = n0..N-1 (= y - Phi theta).

    Two FIR filters; np.convolve's direct loop is the fastest of them (scipy's
    lfilter with a = [1] goes through apply_along_axis)."""
    n = y.shape[0]
    e = np.convolve(y, a)[n0:n]
    e -= np.convolve(u, b)[n0:n]
    return e


def _lfiltic(b: np.ndarray, a: np.ndarray, y_past: np.ndarray, u_past: np.ndarray) -> np.ndarray:
    """scipy.signal.lfiltic without its per-call overhead (the order grid calls it
    500 times): the transposed-direct-form-II state from past outputs/inputs,
    newest first. Loops over the (few) state entries only."""
    m, n = b.size - 1, a.size - 1
    zi = np.zeros(max(m, n))
    for k in range(m):
        zi[k] += b[k + 1 :] @ u_past[: m - k]
    for k in range(n):
        zi[k] -= a[k + 1 :] @ y_past[: n - k]
    return zi


def simulate_from_data(a: np.ndarray, b: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """:func:`simulate` with ``initial="data"`` on checked arrays: the first n0
    outputs are the measured ones and the recursion starts from them."""
    n0 = min(max(a.size - 1, b.size - 1), y.shape[0])
    out = y.copy()
    if 0 < n0 < y.shape[0]:
        zi = _lfiltic(b, a, y[n0 - 1 :: -1], u[n0 - 1 :: -1])
        out[n0:] = lfilter(b, a, u[n0:], zi=zi)[0]
    elif n0 == 0:
        out = lfilter(b, a, u)
    return out
