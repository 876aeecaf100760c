"""State-space models by subspace identification and prediction-error refinement
(MATLAB ``n4sid`` then ``ssest``).

The structure (MATLAB ``idss`` without feedthrough, ``DisturbanceModel 'none'``)::

    x(t+1) = A x(t) + B u(t),      y(t) = y0 + C x(t) + e(t)

of order n. Two steps, as MATLAB's ``ssest`` takes them:

1. **Subspace** (N4SID family, Van Overschee & De Moor, Automatica 30(1)
   1994; here PO-MOESP, past inputs and outputs as instruments, Verhaegen &
   Verdult 2007 section 9.6, written on numpy: :func:`n4sid` says why not the
   PyPI package): the order is read from the singular values of the projected
   block-Hankel matrix, or chosen on validation data; A from the shift
   invariance of the observability matrix, B by least squares. The data are
   scaled to unit spread first (the subspace weights are not scale-free).
2. **Prediction-error refinement** of the simulation error (K = 0: the output
   error form, as ``ssest(..., 'DisturbanceModel', 'none')``), in the
   transfer-function form ``B(q)/F(q)`` of the same order that design uses
   (``nf = nb = n``, ``nk = 1``): the output-error search of
   :mod:`pneusid.ident.output_error`, started from the N4SID poles as well as
   from its own ARX and IV starts. The kept model is never worse on the
   estimation data than the N4SID model it starts from.

The result is an :class:`SsResult`: an output-error result whose model has
structure "ss", with the singular values, the N4SID realisation and its own
free-run fit kept beside it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.signal
from threadpoolctl import threadpool_limits

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterError, ParameterTypeError
from pneusid.ident.output_error import OeResult, estimate_oe, numerator_for
from pneusid.ident.pem import LinearBlock, check_size
from pneusid.ident.data import (check_figure_options, check_records, estimation_and_validation, is_iddata, is_runlog,
    trend_of)
from pneusid.ident.simulation import simulate_arrays
from pneusid.ident.validation import DEFAULT_MAX_LAG, fit_percent

__all__ = ["SsResult", "N4sidEstimate", "n4sid", "ss"]

#: Orders tried by ``order="auto"``.
DEFAULT_ORDERS = range(1, 9)


@dataclass(frozen=True)
class N4sidEstimate:
    """A subspace estimate (returned by :func:`n4sid`).

    Attributes
    ----------
    A, B, C, D : ndarray
        The realisation (D = 0: no feedthrough), in the data's units.
    singular_values : ndarray
        Of the projected block-Hankel matrix, largest first (the order is where they drop).
    a, b : ndarray
        The same model as MATLAB-layout polynomials in ``q^-1`` (``b[0] = 0``).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    singular_values: np.ndarray
    a: np.ndarray
    b: np.ndarray


def _scale(x: np.ndarray) -> float:
    s = float(np.std(x))
    return s if s > 0 else 1.0


def _block_hankel(x: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """rows x cols Hankel matrix, row r = x[r : r + cols] (a strided view, no loop over samples)."""
    return np.lib.stride_tricks.sliding_window_view(x, cols)[:rows]


def n4sid(u: np.ndarray, y: np.ndarray, order: int, *, block_rows: int | None = None) -> N4sidEstimate:
    """Subspace estimate of order `order` (PO-MOESP; MATLAB ``n4sid(data, n, 'Feedthrough', false)``).

    The block-Hankel matrices of future inputs, past inputs and outputs (the
    instruments) and future outputs are LQ-factored together; the singular
    values of the future outputs' part orthogonal to the future inputs and
    explained by the instruments (``L32``) give the order and their left
    vectors the extended observability matrix Gamma, whose shift invariance
    gives A (Verhaegen & Verdult 2007, section 9.6). C is Gamma's first row;
    B (with the initial state) is then a least-squares regression on the data
    given A, the regression the output-error refinement also uses.

    Why not a package: ``nfoursid`` (the maintained PyPI implementation) forms
    the full N x N right factor of an SVD of a (block rows x N) matrix, which is
    gigabytes on the EMPS record and more on Silverbox; here only the
    4 i x 4 i triangular factor is formed.

    Parameters
    ----------
    u, y : ndarray, shape (N,)
        Input and output (deviations).
    order : int
        The state dimension n >= 1.
    block_rows : int, optional
        Block rows i of the Hankel matrices (> n; default ``max(2 n, 10)``).

    Returns
    -------
    N4sidEstimate

    Raises
    ------
    IdentificationError
        Too few samples for the Hankel matrices, or a realisation that is not finite.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(3000)
    >>> y = scipy.signal.lfilter([0, 0.5], [1, -0.9], u)
    >>> est = n4sid(u, y, 1)
    >>> np.round(est.a, 4).tolist(), np.round(est.b, 4).tolist()
    ([1.0, -0.9], [0.0, 0.5])
    """
    order = v.integer(order, "order", minimum=1)
    i = max(2 * order, 10) if block_rows is None else v.integer(block_rows, "block_rows", minimum=order + 1)
    n = u.shape[0]
    j = n - 2 * i + 1
    if j <= 4 * i:
        raise IdentificationError(f"n4sid: {n} samples are too few for {i} block rows and order {order}")
    su, sy = _scale(u), _scale(y)
    hu, hy = _block_hankel(u / su, 2 * i, j), _block_hankel(y / sy, 2 * i, j)
    stacked = np.vstack([hu[i:], hu[:i], hy[:i], hy[i:]])  # [U_f; U_p; Y_p; Y_f]
    with threadpool_limits(limits=1, user_api="blas"):  # a tall, thin factorisation (see estimate_oe)
        lower = np.linalg.qr(stacked.T, mode="r").T / np.sqrt(j)  # the L of the LQ factorisation
    l32 = lower[3 * i:, i:3 * i]
    left, singular, _ = np.linalg.svd(l32)
    gamma = left[:, :order] * np.sqrt(singular[:order])
    A = np.linalg.lstsq(gamma[:-1], gamma[1:], rcond=None)[0]
    C = gamma[:1] * sy
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(C))):
        raise IdentificationError(f"n4sid: the order-{order} realisation is not finite")
    a = np.real(np.poly(np.linalg.eigvals(A)))
    with threadpool_limits(limits=1, user_api="blas"):  # the regression over the record (see estimate_oe)
        b = numerator_for(u, y, a, order, 1)
    # B of the realisation (A, C) with this transfer function: the observable canonical
    # form's B, mapped by the similarity that takes its (A, C) to ours
    with warnings.catch_warnings():
        # a numerator whose leading terms are near zero (an order above what the data
        # carry) is only reported on: B is the realisation's, the model is (a, b)
        warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
        A_obs, B_obs, C_obs, _ = scipy.signal.tf2ss(b[1:], a)
    # least squares, not solve: where (a, b) has a near pole-zero cancellation the
    # observable form is not minimal and the similarity is determined only in part
    T = np.linalg.lstsq(_observability(A_obs, C_obs), _observability(A, C), rcond=None)[0]
    B = np.linalg.lstsq(T, B_obs, rcond=None)[0]
    return N4sidEstimate(A=A, B=B, C=C, D=np.zeros((1, 1)), singular_values=singular, a=a, b=b)


def _observability(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    rows = [C]
    for _ in range(A.shape[0] - 1):
        rows.append(rows[-1] @ A)
    return np.vstack(rows)


def _gap_order(singular: np.ndarray, orders: np.ndarray) -> int:
    """The order where the singular values drop most (the largest ratio s_n / s_{n+1})."""
    s = np.maximum(singular, np.finfo(float).tiny)
    ratios = [s[n - 1] / s[n] if n < s.size else 0.0 for n in orders]
    return int(orders[int(np.argmax(ratios))])


@dataclass(frozen=True, eq=False, kw_only=True)
class SsResult(OeResult):
    """A state-space model, subspace start and prediction-error refinement (returned by :func:`ss`).

    The model is stored in the transfer-function form design uses (structure
    "ss", ``output_error=True``): ``a = F`` of degree n, ``b = [0, b1..bn]``.

    Attributes
    ----------
    order : int
        The state dimension n (= nf = nb; nk = 1).
    order_rule : str
        How it was chosen: "given", "singular values", or "validation fit".
    singular_values : ndarray
        Of the N4SID projection (largest first).
    n4sid_estimate : N4sidEstimate
        The subspace model the refinement started from.
    n4sid_fit_percent : float
        Its free-run fit on the estimation data (the refined model's is >= it).
    order_fits : dict
        Validation free-run fit by order, when the order was chosen on validation data.
    """

    order: int
    order_rule: str
    singular_values: np.ndarray = field(repr=False)
    n4sid_estimate: N4sidEstimate = field(repr=False)
    n4sid_fit_percent: float
    order_fits: dict = field(default_factory=dict)


def ss(u: Any, y: Any = None, order: Any = "auto", ts_s: Any = None, *, orders: Any = DEFAULT_ORDERS,
       block_rows: int | None = None, detrend: str | None = None, validation: Any = None,
       split: float | None = None, prediction_horizon: int = 1, initial: str = "estimate",
       max_lag: int = DEFAULT_MAX_LAG, ts: Any = None) -> SsResult:
    """Estimate a state-space model: N4SID, then prediction-error refinement (MATLAB ``ssest``).

    Parameters
    ----------
    u : array_like, shape (N,), RunLog or IdData
        Input, or a rig log / identification data (then `y` None).
    y : array_like, shape (N,)
        Output.
    order : int or "auto"
        The state dimension, or "auto": with validation data, every order in
        `orders` is refined and the best validation free-run fit wins; without,
        the order where the N4SID singular values drop most.
    ts_s : float
        Sample time in s (from the log or IdData when given). ``ts=``, its old name, is still
        accepted (keyword-only, with a DeprecationWarning).
    orders : iterable of int, keyword-only
        The candidates of ``order="auto"`` (default 1..8).
    block_rows : int, keyword-only, optional
        Hankel block rows of N4SID (default ``max(2 max(orders), 10)``).
    detrend, validation, split, prediction_horizon, initial, max_lag : keyword-only
        As :func:`pneusid.ident.output_error.oe`.

    Returns
    -------
    SsResult

    Raises
    ------
    ParameterError, ParameterTypeError
        Bad orders or options (named).
    IdentificationError
        Constant data, too few samples.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(3000)
    >>> y = scipy.signal.lfilter([0, 1.0, 0.5], [1, -1.2, 0.5], u) + 0.1 * rng.standard_normal(3000)
    >>> m = ss(u, y, 2, 0.01)
    >>> m.structure, m.order, np.round(m.a, 2).tolist()
    ('ss', 2, [1.0, -1.2, 0.5])
    """
    if (is_runlog(u) or is_iddata(u)) and y is not None and not hasattr(y, "__len__"):
        raise ParameterTypeError("ss(log, ...): with a RunLog or IdData pass the order by keyword")
    data, val_pair = estimation_and_validation(u, y, v.renamed(ts_s, "ts_s", ts, "ts"), validation, split)
    prediction_horizon, max_lag = check_figure_options(prediction_horizon, initial, max_lag)
    if isinstance(order, str):
        if order != "auto":
            raise ParameterError(f"order must be an integer >= 1 or 'auto'; got {order!r}")
        candidates = np.array(sorted({v.integer(n, "orders", minimum=1) for n in orders}))
        if candidates.size == 0:
            raise ParameterError("orders must name at least one order >= 1; got none")
    else:
        candidates = np.array([v.integer(order, "order", minimum=1)])
    check_records(data, val_pair)
    check_size(data.u.shape[0], 2 * int(candidates.max()) + 1, "data")
    trend = trend_of(data.u, data.y, detrend)
    ud, yd = trend.remove(data.u, data.y)
    rows = max(2 * int(candidates.max()), 10) if block_rows is None else block_rows
    estimates = {int(n): n4sid(ud, yd, int(n), block_rows=rows) for n in candidates}
    singular = next(iter(estimates.values())).singular_values
    options = dict(detrend=detrend, initial=initial, prediction_horizon=prediction_horizon, max_lag=max_lag)

    def refine(n: int) -> SsResult:
        est = estimates[n]
        # an unstable subspace model's free run diverges: its fit is -inf (the refinement starts elsewhere too)
        n4sid_fit = fit_percent(yd, simulate_arrays(est.a, est.b, ud, initial, yd))
        return estimate_oe(data, val_pair, LinearBlock(n, n, 1, False), **options,
                         extra_starts=lambda uu, yy: {"n4sid": est.a}, structure="ss", result_type=SsResult,
                         order=n, order_rule=rule, singular_values=singular, n4sid_estimate=est,
                         n4sid_fit_percent=n4sid_fit, order_fits=fits)

    fits: dict = {}
    if candidates.size == 1:
        rule = "given"
        return refine(int(candidates[0]))
    if val_pair is None:
        rule = "singular values"
        return refine(_gap_order(singular, candidates))
    rule = "validation fit"
    results = {}
    for n in candidates:
        results[int(n)] = refine(int(n))
        fits[int(n)] = results[int(n)].validation.fit_percent
    best = max(fits, key=lambda n: fits[n])
    return results[best]
