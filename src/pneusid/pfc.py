"""Predictive functional control (PFC) design on a state-space model.

Follows section 4.1 of Osman et al. (2015): a state-space realisation of the
identified ARX model (eq. 2), the output prediction with the input held over the
horizon (eqs. 4-6), a first-order reference trajectory (eq. 7) and the
coincidence condition y(k+n1) = w(k+n1) (eqs. 8-9), which solved for u(k) gives
a fixed linear law u(k) = -K x(k) + beta r(k) (eq. 12).

A note on the paper's eq. (11)
------------------------------
Eq. (11) is printed as ``u = -H^-1 [P x + (r - (r - y) lambda^i)]`` with
``K = -H^-1 (P - lambda^i y)`` and ``beta = -H^-1 (1 - lambda^i)``. Substituting
eq. (6), y(k+n1) = P x(k) + H u(k), into eq. (9) and solving for u gives instead

    u(k) = [ (1 - lambda^n1) r - (C A^n1 - lambda^n1 C) x(k) ] / H_n1,

so K = (C A^n1 - lambda^n1 C) / H_n1 and beta = (1 - lambda^n1) / H_n1: the
printed signs of the P x and r terms are slipped, and the measured output y(k)
of eq. (7) enters K only through y = C x. This module implements the form
derived here.

A discrepancy with the paper
----------------------------
With the model of eq. (1), lambda = 0.95 and n1 = 2, this law gives the
closed-loop poles eig(A - B K) = -0.0729, 0.4001, 0.9502 in every
realisation (they are a property of the transfer function and the law, see the
tests), whereas section 4.2 reports -0.6200, 0.9721, 0.5175. We found no
reading of the paper that reproduces its values; the paper's numbers are kept
only as :data:`PAPER_EQ1_CLOSED_LOOP_POLES`, for side-by-side reporting, and are
never used in a computation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np

from pneusid import _validate as v
from pneusid.errors import DesignError, ParameterError
from pneusid.model import as_model, check_discrete_siso
from pneusid.poles import closed_loop_poles, real_if_real

__all__ = [
    "FORMS",
    "MAX_HORIZON",
    "PAPER_EQ1_CLOSED_LOOP_POLES",
    "PfcDesign",
    "PfcGains",
    "realize",
    "prediction_matrices",
    "pfc_gains",
    "checked_law",
    "closed_loop_poles",
    "lam_value",
    "check_lam",
    "check_horizon",
    "design_pfc",
    "MAX_STATES",
    "model_states",
    "check_order",
]

#: State-space realisations :func:`realize` can produce (None keeps a given one).
FORMS = ("observable", "reachable", "modal")

#: Longest coincidence horizon accepted, in samples (5 s at Ts = 0.01 s): a
#: coincidence point further out than the whole step response is not a design.
MAX_HORIZON = 500

#: Most states a model may have for a PFC-O design. The paper's model has 3 and
#: the order search (:func:`pneusid.ident.orders.arxstruc`) reaches na = 6 with a
#: delay of 3 (at most 9 states); the observer's pole placement works through
#: the observability matrix, whose condition number grows geometrically with
#: the order, so beyond a few tens of states its gains are round-off, and the
#: generated C would run a matrix the target cannot afford every sample.
MAX_STATES = 20

#: The closed-loop poles eig(A - B K_PFC) printed in section 4.2 of the paper for
#: eq. (1), lambda = 0.95, n1 = 2. For reporting next to ours only -- see the
#: module docstring: our computation does not reproduce them.
PAPER_EQ1_CLOSED_LOOP_POLES = (-0.6200, 0.9721, 0.5175)

# No control authority at a coincidence point n: |H_n| at most this fraction of
# the size of the terms it sums, sum_{j<n} |C A^j| . |B|. H_n = sum_j C A^j B is
# a sum of products; what is left below that fraction of the products' own size
# is cancellation -- an exact zero (a delay, a zero of the held-input response)
# or its rounding residue -- not an input that moves y(k + n). The scale depends
# on the model and on n only, never on how far a caller computed the horizon
# (so a design is accepted or refused the same way alone and in a grid).
_AUTHORITY_RTOL = 1e-8

@dataclass(frozen=True, eq=False)
class PfcDesign:
    """A PFC law u(k) = -K x(k) + beta r(k) on one state-space realisation.

    Attributes
    ----------
    A : ndarray, shape (n, n)
        State matrix of the realisation (eq. 2).
    B : ndarray, shape (n,)
        Input vector, state units per PWM count.
    C : ndarray, shape (n,)
        Output vector, mm per state unit.
    lam : float
        Reference-trajectory factor lambda of eq. (7), 0 < lam < 1.
    n1 : int
        First (or only) coincidence point, in samples.
    n2 : int or None
        Second coincidence point (least squares over both), or None.
    K : ndarray, shape (n,)
        State-feedback gain, PWM counts per state unit.
    beta : float
        Setpoint gain, PWM counts per mm.
    h_n1 : float
        H_n1 = sum_{j<n1} C A^j B, the step response of the model at n1 (mm per
        PWM count).
    closed_loop_poles : ndarray, shape (n,)
        eig(A - B K) (eq. 16), sorted by decreasing magnitude.
    dominant_pole : complex or float
        The closed-loop pole of largest magnitude.
    ts_s : float
        Sample time in seconds.
    form : str or None
        The realisation ("observable", "reachable", "modal" or None = as given).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    lam: float
    n1: int
    n2: int | None
    K: np.ndarray
    beta: float
    h_n1: float
    closed_loop_poles: np.ndarray
    dominant_pole: complex | float
    ts_s: float
    form: str | None = field(default=None)

    @property
    def n_states(self) -> int:
        """Number of states n."""
        return self.A.shape[0]

    @property
    def closed_loop_matrix(self) -> np.ndarray:
        """A - B K, shape (n, n): the state matrix of the loop closed on the model."""
        return self.A - np.outer(self.B, self.K)

    def statespace(self) -> control.StateSpace:
        """The realisation (A, B, C, 0) as a discrete :class:`control.StateSpace`."""
        return control.ss(self.A, self.B[:, None], self.C[None, :], 0.0, self.ts_s)


@dataclass(frozen=True, eq=False)
class PfcGains:
    """The PFC law of many designs on one realisation (:func:`pfc_gains`).

    Attributes
    ----------
    lam : ndarray, shape (m,)
    n1 : ndarray of int, shape (m,)
    n2 : ndarray of int, shape (m,), or None
    K : ndarray, shape (m, n)
        Feedback gains; NaN in a refused design's row.
    beta : ndarray, shape (m,)
        Setpoint gains; NaN where refused.
    h_n1 : ndarray, shape (m,)
        H_n1, the model's step response at n1.
    refusal : tuple of (str or None), length m
        Why a design has no law (no control authority at a coincidence point),
        or None where it has one; :func:`design_pfc` raises this very text.
    """

    lam: np.ndarray
    n1: np.ndarray
    n2: np.ndarray | None
    K: np.ndarray
    beta: np.ndarray
    h_n1: np.ndarray
    refusal: tuple

    @property
    def authority(self) -> np.ndarray:
        """True where the design has a law (no refusal), shape (m,)."""
        return np.array([r is None for r in self.refusal], dtype=bool)


# --------------------------------------------------------------------------- checks


def model_states(model) -> int:
    """States of the realisation of ``b(z)/a(z)``: the degree of the larger polynomial."""
    return max(len(model.a), len(model.b)) - 1


def check_order(model, name: str = "model") -> None:
    """Refuse a polynomial model with more than :data:`MAX_STATES` states, before any work.

    Raises
    ------
    DesignError
        The model has more states than a PFC-O design supports; the message
        gives the orders.
    """
    n = model_states(model)
    if n > MAX_STATES:
        raise DesignError(
            f"{name} has {n} states (a of degree {len(model.a) - 1}, b of {len(model.b)} coefficients); a PFC-O "
            f"design supports at most {MAX_STATES} (the observer's pole placement is round-off beyond that); "
            "identify a lower order (pneusid identify --orders auto)")


def _as_statespace(model) -> control.StateSpace:
    """A discrete SISO StateSpace of `model`: a StateSpace as given, anything else
    through its :class:`pneusid.model.PolynomialModel` (the one conversion)."""
    if isinstance(model, control.StateSpace):
        check_discrete_siso(model)
        sys = model
    else:
        m = as_model(model)
        check_order(m)
        if m.b[0] != 0.0:
            raise DesignError(
                "model must be strictly proper (no direct feed-through, D = 0): PFC predicts "
                f"y(k + n) from u(k) held; got b[0] = {float(m.b[0])!r} (nk = 0)"
            )
        sys = control.tf2ss(m.transfer_function())
    if not np.all(np.isfinite(sys.A)) or not np.all(np.isfinite(sys.B)) or not np.all(
        np.isfinite(sys.C)
    ):
        raise ParameterError("model state-space matrices contain non-finite entries")
    if np.any(np.asarray(sys.D) != 0):
        raise DesignError(
            f"model must be strictly proper (D = 0) for PFC; got D = {np.asarray(sys.D).item()!r}"
        )
    if sys.nstates < 1:
        raise DesignError("model has no states (a static gain cannot be predicted)")
    return sys


def lam_value(lam, name: str = "lam") -> float:
    """λ of eq. (7), one number in the open interval (0, 1): the rule every check of λ follows.

    Parameters
    ----------
    lam : float
        The reference-trajectory factor (per sample).
    name : str
        Its name in the message (a keyword, or the option typed: ``"--lam"``).

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        Not finite, or outside (0, 1).
    ParameterTypeError
        Not a real number.

    Examples
    --------
    >>> lam_value(0.95)
    0.95
    >>> lam_value(1.0, "--lam")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: --lam must be a finite number > 0 and < 1; got 1.0
    """
    return v.real(lam, name, minimum=0.0, maximum=1.0, include_minimum=False, include_maximum=False)


def check_lam(lam, name: str = "lam") -> np.ndarray:
    """λ of eq. (7), each in the open interval (0, 1) (:func:`lam_value`), as a
    float array (a scalar gives one entry); the message names the first bad entry.

    >>> check_lam([0.5, 0.95]).tolist()
    [0.5, 0.95]
    >>> check_lam(1.0)
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: lam must be a finite number > 0 and < 1; got 1.0
    """
    arr = v.vector(lam, name, finite=False)
    bad = np.flatnonzero(~((arr > 0) & (arr < 1)))
    if bad.size:
        i = int(bad[0])
        lam_value(float(arr[i]), name if np.ndim(lam) == 0 else f"{name}[{i}]")
    return arr


def check_horizon(value, name: str = "n1") -> np.ndarray:
    """Coincidence points, each an integer in 1..MAX_HORIZON, as an int array
    (a scalar gives one entry); the message names the first bad entry.

    >>> check_horizon([1, 2.0]).tolist()
    [1, 2]
    >>> check_horizon(501)
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: n1 must be an integer >= 1 and <= 500; got 501
    """
    if np.ndim(value) == 0:
        return np.array([v.integer(value, name, minimum=1, maximum=MAX_HORIZON)])
    arr = v.vector(value, name, finite=False)
    bad = np.flatnonzero(~((arr >= 1) & (arr <= MAX_HORIZON) & (arr == np.round(arr))))
    if bad.size:
        i = int(bad[0])
        v.integer(float(arr[i]), f"{name}[{i}]", minimum=1, maximum=MAX_HORIZON)
    return arr.astype(int)


# ------------------------------------------------------------------------ realise


def _modal_form(sys: control.StateSpace) -> control.StateSpace:
    # python-control's modal form needs slycot (mb03rd), which is not a
    # dependency; for the small, diagonalisable SISO models here the real
    # eigenvector basis (Re v, Im v for complex pairs) is the same block-diagonal
    # (modal) form.
    A = np.asarray(sys.A, dtype=float)
    w, V = np.linalg.eig(A)
    order = np.lexsort((np.imag(w), -np.abs(w)))
    w, V = w[order], V[:, order]
    cols, i = [], 0
    while i < len(w):
        if abs(w[i].imag) > 0:
            cols += [V[:, i].real, V[:, i].imag]
            i += 2
        else:
            cols.append(V[:, i].real)
            i += 1
    T = np.column_stack(cols)
    if np.linalg.cond(T) > 1e10:
        raise DesignError("model state matrix is (nearly) defective: no modal realisation exists")
    Ti = np.linalg.inv(T)
    return control.ss(Ti @ A @ T, Ti @ sys.B, sys.C @ T, sys.D, sys.dt)


def realize(model, *, form: str | None = "observable") -> control.StateSpace:
    """State-space realisation (eq. 2) of a discrete SISO model.

    Parameters
    ----------
    model : PolynomialModel, ArxResult, ModelFile, control.TransferFunction or StateSpace
        Discrete-time, strictly proper SISO model (u in PWM counts, y in mm);
        anything but a StateSpace goes through its
        :class:`pneusid.model.PolynomialModel` (:func:`pneusid.model.as_model`).
    form : {"observable", "reachable", "modal"} or None, keyword-only
        Canonical form (``control.canonical_form``); None keeps a StateSpace as
        given (a TransferFunction then goes through ``control.tf2ss`` only).

    Returns
    -------
    control.StateSpace
        Matrices A (n, n), B (n, 1), C (1, n), D = 0, same sample time.

    Raises
    ------
    ParameterTypeError
        `model` is of none of the accepted types.
    ParameterError
        Continuous-time or MIMO model, or `form` unknown.
    DesignError
        Not strictly proper, or no such canonical form.

    Examples
    --------
    >>> import control
    >>> G = control.tf([0, 0.5], [1, -0.5], 0.01)
    >>> sys = realize(G)
    >>> sys.A, sys.B.ravel(), sys.C
    (array([[0.5]]), array([0.5]), array([[1.]]))
    """
    form = v.choice(form, "form", (*FORMS, None))
    sys = _as_statespace(model)
    if form is None:
        return sys
    if form == "modal":
        return _modal_form(sys)
    try:
        realised, _ = control.canonical_form(sys, form)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise DesignError(f"model has no {form} canonical form: {exc}") from exc
    return realised


def _horizon(A: np.ndarray, B: np.ndarray, C: np.ndarray, horizon: int):
    """P (horizon, n), H (horizon,) of eqs. (4)-(6) and the size of the terms
    each H_i sums, sum_{j<i} |C A^j| . |B| (the authority scale)."""
    n = A.shape[0]
    # Powers by repeated multiplication: horizon is small (<= MAX_HORIZON) and
    # each row is needed anyway.
    P = np.empty((horizon, n))
    markov = np.empty(horizon)  # C A^j B, j = 0..horizon-1
    size = np.empty(horizon)  # |C A^j| . |B|
    absB = np.abs(B)
    row = C.copy()
    for i in range(horizon):
        markov[i] = row @ B
        size[i] = np.abs(row) @ absB
        row = row @ A
        P[i] = row
    return P, np.cumsum(markov), np.cumsum(size)


def _as_matrices(A, B, C) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A = v.matrix(A, "A", square=True)
    n = A.shape[0]
    return A, v.vector(B, "B", size=n), v.vector(C, "C", size=n)


def prediction_matrices(A, B, C, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Output prediction with the input held (eqs. 4-6).

    y(k+i) = P[i-1] @ x(k) + H[i-1] * u(k) for i = 1..horizon when
    u(k) = u(k+1) = ... = u(k+i-1).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    C : array_like, shape (n,) or (1, n)
    horizon : int
        Number of samples predicted, 1..MAX_HORIZON.

    Returns
    -------
    P : ndarray, shape (horizon, n)
        Rows C A^i, i = 1..horizon (free response).
    H : ndarray, shape (horizon,)
        H_i = sum_{j=0}^{i-1} C A^j B (the model's step response, forced response).

    Examples
    --------
    >>> P, H = prediction_matrices([[0.5]], [1.0], [1.0], 3)
    >>> P.ravel(), H
    (array([0.5  , 0.25 , 0.125]), array([1.  , 1.5 , 1.75]))
    """
    A, B, C = _as_matrices(A, B, C)
    horizon = v.integer(horizon, "horizon", minimum=1, maximum=MAX_HORIZON)
    P, H, _ = _horizon(A, B, C, horizon)
    return P, H


def pfc_gains(A, B, C, lam, n1, n2=None) -> PfcGains:
    """The PFC law (eq. 12) of many designs on one realisation, vectorised.

    This is the one implementation of the law: :func:`design_pfc` and
    :func:`pneusid.tuning.tune_grid` both call it. For designs i with
    coincidence point n = n1_i, from eqs. (6)-(9) with the signs derived in the module's docstring:

        K_i = (C A^n - lam_i^n C) / H_n,    beta_i = (1 - lam_i^n) / H_n;

    with a second point n2_i, the least-squares solution over both,
    K_i = sum_n H_n (C A^n - lam^n C) / sum_n H_n^2 and
    beta_i = sum_n H_n (1 - lam^n) / sum_n H_n^2.

    A design whose H_n is ~0 at one of its points has no law: the input held
    from k has (numerically) no effect on y(k + n). It is "refused" -- K and
    beta NaN, and the reason in ``refusal`` -- when |H_n| is at most
    1e-8 of sum_{j<n} |C A^j| . |B|, the size of the terms H_n sums: a scale
    of the model and n alone.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B, C : array_like, shape (n,)
    lam : float or array_like, shape (m,)
        λ of each design, in (0, 1).
    n1 : int or array_like of int, shape (m,)
        Coincidence point of each design, 1..MAX_HORIZON.
    n2 : int, array_like of int, shape (m,), or None
        Second coincidence points (each > n1), or None for one point.

    Returns
    -------
    PfcGains
        lam, n1 (and n2) broadcast to one length m.

    Raises
    ------
    ParameterError
        λ outside (0, 1), a horizon outside 1..MAX_HORIZON or not an integer,
        n2 <= n1, shapes that do not broadcast.

    Examples
    --------
    >>> g = pfc_gains([[0.5]], [0.5], [1.0], [0.8, 0.5], 1)
    >>> g.K.round(9).tolist(), g.beta.round(9).tolist(), g.refusal
    ([[-0.6], [0.0]], [0.4, 1.0], (None, None))
    >>> pfc_gains([[0.0]], [0.0], [1.0], 0.8, 1).refusal[0][:32]
    'no control authority at n1=1: th'
    """
    A, B, C = _as_matrices(A, B, C)
    lam = check_lam(lam)
    n1 = check_horizon(n1, "n1")
    points = [n1] if n2 is None else [n1, check_horizon(n2, "n2")]
    try:
        lam, *points = np.broadcast_arrays(lam, *points)
    except ValueError:
        raise ParameterError(
            f"lam, n1 and n2 must broadcast to one number of designs; got sizes "
            f"{[np.size(x) for x in (lam, *points)]}"
        ) from None
    if n2 is not None:
        bad = np.flatnonzero(points[1] <= points[0])
        if bad.size:
            i = int(bad[0])
            raise ParameterError(
                f"n2 must be greater than n1 = {int(points[0][i])}; got n2 = {int(points[1][i])}"
            )
    return checked_law(A, B, C, lam, points)


def checked_law(A, B, C, lam: np.ndarray, points: list) -> PfcGains:
    """The law of :func:`pfc_gains` on inputs already checked at a public edge (:func:`pfc_gains`,
    :func:`design_pfc`, :func:`pneusid.tuning.tune_grid`; each checks its own once): float
    matrices, λ in (0, 1) and one array of coincidence points per point, all of one length."""
    P, H, size = _horizon(A, B, C, int(max(p.max() for p in points)))
    m = lam.size
    h = np.stack([H[p - 1] for p in points])  # (n_points, m)
    reasons = [None] * m
    for k, p in enumerate(points):
        weak = ~(np.abs(h[k]) > _AUTHORITY_RTOL * size[p - 1])
        for i in np.flatnonzero(weak):
            if reasons[i] is None:
                j = int(p[i])
                reasons[i] = (
                    f"no control authority at n{k + 1}={j}: the model's step response "
                    f"H_{j} = {H[j - 1]:.3g} is ~0 (at most {_AUTHORITY_RTOL:g} of "
                    f"{size[j - 1]:.3g}, the size of the terms C A^i B, i < {j}, it sums); "
                    "choose another coincidence point"
                )
    ok = np.array([r is None for r in reasons], dtype=bool)
    h_ok = np.where(ok, h, 1.0)
    # lam^n by the scalar pow of each pair: numpy's vectorised power may take
    # another (SIMD) code path for long arrays, and a design must come out the
    # same bits alone and in a grid
    lam_pow = np.array([[float(x) ** int(k) for x, k in zip(lam, p)] for p in points])
    # eq. (9) with eq. (6): H_n u = (1 - lam^n) r - (C A^n - lam^n C) x
    rows = np.stack([P[p - 1] for p in points]) - lam_pow[:, :, None] * C[None, None, :]
    if len(points) == 1:
        K = rows[0] / h_ok[0][:, None]
        beta = (1.0 - lam_pow[0]) / h_ok[0]
    else:  # least squares over both coincidence points
        hh = h_ok[0] * h_ok[0] + h_ok[1] * h_ok[1]
        K = (h_ok[0][:, None] * rows[0] + h_ok[1][:, None] * rows[1]) / hh[:, None]
        beta = (h_ok[0] * (1.0 - lam_pow[0]) + h_ok[1] * (1.0 - lam_pow[1])) / hh
    K[~ok] = np.nan
    beta[~ok] = np.nan
    return PfcGains(
        lam=v.readonly(lam), n1=v.readonly(points[0], int),
        n2=None if len(points) == 1 else v.readonly(points[1], int),
        K=v.readonly(K), beta=v.readonly(beta), h_n1=v.readonly(h[0]), refusal=tuple(reasons),
    )


def design_pfc(
    model,
    *,
    lam: float,
    n1: int,
    n2: int | None = None,
    form: str | None = "observable",
) -> PfcDesign:
    """PFC law for one (or two) coincidence points (eqs. 7-12, signs as derived in the module's docstring).

    One coincidence point n1:

        u(k) = [(1 - lam^n1) r - (C A^n1 - lam^n1 C) x(k)] / H_n1 = -K x(k) + beta r.

    Two coincidence points n1 < n2: u(k) minimises the sum of the squared
    coincidence errors (y(k+n) - w(k+n))^2 over n in {n1, n2}. The law is
    :func:`pfc_gains` (the one implementation), on the realisation of `model`.

    Parameters
    ----------
    model : PolynomialModel, ArxResult, ModelFile, control.TransferFunction or StateSpace
        See :func:`realize`.
    lam : float, keyword-only
        Reference-trajectory factor of eq. (7), 0 < lam < 1 (per sample).
    n1 : int, keyword-only
        Coincidence point in samples, 1 <= n1 <= MAX_HORIZON.
    n2 : int or None, keyword-only
        Optional second coincidence point, n1 < n2 <= MAX_HORIZON.
    form : str or None, keyword-only
        Realisation, see :func:`realize`.

    Returns
    -------
    PfcDesign

    Raises
    ------
    ParameterError
        lam outside (0, 1), n1 < 1 or not an integer, n2 <= n1, a horizon
        beyond MAX_HORIZON (:mod:`pneusid._validate`).
    ParameterTypeError
        An argument of the wrong type (``lam="0.9"``).
    DesignError
        No control authority (H_n1 ~ 0, see :func:`pfc_gains`; the message
        is the grid's ``refusal``), or a model PFC cannot use.

    Examples
    --------
    >>> import control
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> round(float(d.K[0]), 9), round(d.beta, 9), d.closed_loop_poles.round(9)
    (-0.6, 0.4, array([0.8]))
    """
    # the one check of each input on the way to the law, here at the public edge: design_gains,
    # build_gains, write_gains and the C header take the design as built (pfc_gains checks its own)
    lam = lam_value(lam)
    n1 = int(check_horizon(n1, "n1")[0])
    n2 = None if n2 is None else int(check_horizon(n2, "n2")[0])
    if n2 is not None and n2 <= n1:
        raise ParameterError(f"n2 must be greater than n1 = {n1}; got n2 = {n2}")
    sys = realize(model, form=form)
    A = np.asarray(sys.A, dtype=float)
    B = np.asarray(sys.B, dtype=float).reshape(-1)
    C = np.asarray(sys.C, dtype=float).reshape(-1)
    g = checked_law(A, B, C, np.array([lam]), [np.array([n1])] + ([] if n2 is None else [np.array([n2])]))
    if g.refusal[0] is not None:
        raise DesignError(g.refusal[0])
    poles = real_if_real(closed_loop_poles(A, B, g.K)[0])
    return PfcDesign(
        A=v.readonly(A),
        B=v.readonly(B),
        C=v.readonly(C),
        lam=lam,
        n1=n1,
        n2=n2,
        K=v.readonly(g.K[0]),
        beta=float(g.beta[0]),
        h_n1=float(g.h_n1[0]),
        closed_loop_poles=poles,
        dominant_pole=poles[0].item(),
        ts_s=float(sys.dt),
        form=form,
    )
