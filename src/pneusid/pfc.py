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
derived here (SPEC section 3).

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

import numbers
from dataclasses import dataclass, field

import control
import numpy as np

from pneusid.errors import DesignError

__all__ = [
    "FORMS",
    "MAX_HORIZON",
    "PAPER_EQ1_CLOSED_LOOP_POLES",
    "PfcDesign",
    "realize",
    "prediction_matrices",
    "design_pfc",
]

#: State-space realisations :func:`realize` can produce (None keeps a given one).
FORMS = ("observable", "reachable", "modal")

#: Longest coincidence horizon accepted, in samples (5 s at Ts = 0.01 s): a
#: coincidence point further out than the whole step response is not a design.
MAX_HORIZON = 500

#: The closed-loop poles eig(A - B K_PFC) printed in section 4.2 of the paper for
#: eq. (1), lambda = 0.95, n1 = 2. For reporting next to ours only -- see the
#: module docstring: our computation does not reproduce them.
PAPER_EQ1_CLOSED_LOOP_POLES = (-0.6200, 0.9721, 0.5175)

# |H_n1| below this fraction of the largest |H_i| over the first n1 + n samples
# means the input has (numerically) no effect on y(k + n1).
_AUTHORITY_RTOL = 1e-8


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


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


# --------------------------------------------------------------------------- checks


def _as_statespace(model) -> control.StateSpace:
    """Convert `model` (TransferFunction, StateSpace or ModelFile-like) and check it."""
    if isinstance(model, control.StateSpace):
        sys = model
    elif isinstance(model, control.TransferFunction):
        sys = model
    elif callable(getattr(model, "transfer_function", None)):
        # pneusid.modelfile.ModelFile (duck-typed so this module does not import it)
        sys = model.transfer_function()
        if not isinstance(sys, control.TransferFunction):
            raise TypeError(
                f"model.transfer_function() returned {type(sys).__name__}; "
                "expected a control.TransferFunction"
            )
    else:
        raise TypeError(
            "model must be a control.TransferFunction, control.StateSpace or a "
            f"pneusid.modelfile.ModelFile; got {type(model).__name__}"
        )
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise DesignError(
            f"model must be SISO (one input, one output); got {sys.ninputs} inputs "
            f"and {sys.noutputs} outputs"
        )
    dt = sys.dt
    if dt is None or dt is False or dt == 0:
        raise DesignError("model must be discrete-time (dt > 0); got a continuous-time model")
    if dt is True:
        raise DesignError("model must have a numeric sample time; got dt=True (unspecified)")
    if isinstance(sys, control.TransferFunction):
        num = np.atleast_1d(np.squeeze(sys.num[0][0]))
        den = np.atleast_1d(np.squeeze(sys.den[0][0]))
        if not np.all(np.isfinite(num)) or not np.all(np.isfinite(den)):
            raise DesignError("model transfer function has non-finite coefficients")
        if len(np.trim_zeros(num, "f")) >= len(np.trim_zeros(den, "f")):
            raise DesignError(
                "model must be strictly proper (no direct feed-through, D = 0); "
                f"got numerator degree >= denominator degree: num={num.tolist()}, "
                f"den={den.tolist()}"
            )
        sys = control.tf2ss(sys)
    if not np.all(np.isfinite(sys.A)) or not np.all(np.isfinite(sys.B)) or not np.all(
        np.isfinite(sys.C)
    ):
        raise DesignError("model state-space matrices contain non-finite entries")
    if np.any(np.asarray(sys.D) != 0):
        raise DesignError(
            f"model must be strictly proper (D = 0) for PFC; got D = {np.asarray(sys.D).item()!r}"
        )
    if sys.nstates < 1:
        raise DesignError("model has no states (a static gain cannot be predicted)")
    return sys


def _check_form(form) -> str | None:
    if form is not None and form not in FORMS:
        raise DesignError(f"form must be one of {FORMS} or None; got {form!r}")
    return form


def _check_lam(lam) -> float:
    if isinstance(lam, bool) or not isinstance(lam, numbers.Real):
        raise TypeError(f"lam must be a real number; got {type(lam).__name__}")
    lam = float(lam)
    if not np.isfinite(lam) or not 0.0 < lam < 1.0:
        raise DesignError(f"lam must lie in the open interval (0, 1) (eq. 7); got {lam!r}")
    return lam


def _check_horizon(value, name: str, *, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and float(value).is_integer():
            value = int(value)
        else:
            raise DesignError(f"{name} must be an integer number of samples; got {value!r}")
    value = int(value)
    if value < minimum:
        raise DesignError(f"{name} must be >= {minimum}; got {value}")
    if value > MAX_HORIZON:
        raise DesignError(
            f"{name} must be <= MAX_HORIZON = {MAX_HORIZON} samples; got {value}"
        )
    return value


def _as_square(A) -> np.ndarray:
    """The state matrix A as a square float array (also used by :mod:`pneusid.observer`)."""
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise DesignError(f"A must be a square matrix; got shape {A.shape}")
    return A


def _as_vector(v, n: int, name: str, role: str) -> np.ndarray:
    """B or C of a single-input single-output realisation: n entries, shape (n,)."""
    v = np.asarray(v, dtype=float)
    if v.size != n:
        raise DesignError(f"{name} must hold {n} entries ({role}); got shape {v.shape}")
    return v.reshape(-1)


def _as_matrices(A, B, C) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A = _as_square(A)
    n = A.shape[0]
    return A, _as_vector(B, n, "B", "one input"), _as_vector(C, n, "C", "one output")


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
    model : control.TransferFunction, control.StateSpace or ModelFile
        Discrete-time, strictly proper SISO model (u in PWM counts, y in mm).
        A :class:`pneusid.modelfile.ModelFile` (anything with a
        ``transfer_function()`` method) is converted through it.
    form : {"observable", "reachable", "modal"} or None, keyword-only
        Canonical form (``control.canonical_form``); None keeps a StateSpace as
        given (a TransferFunction then goes through ``control.tf2ss`` only).

    Returns
    -------
    control.StateSpace
        Matrices A (n, n), B (n, 1), C (1, n), D = 0, same sample time.

    Raises
    ------
    TypeError
        `model` is of none of the accepted types.
    DesignError
        Continuous-time, MIMO, not strictly proper, or `form` unknown.

    Examples
    --------
    >>> import control
    >>> G = control.tf([0, 0.5], [1, -0.5], 0.01)
    >>> sys = realize(G)
    >>> sys.A, sys.B.ravel(), sys.C
    (array([[0.5]]), array([0.5]), array([[1.]]))
    """
    form = _check_form(form)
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
        Number of samples predicted, >= 1.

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
    horizon = _check_horizon(horizon, "horizon")
    n = A.shape[0]
    # Powers by repeated multiplication: horizon is small (<= MAX_HORIZON) and
    # each row is needed anyway.
    P = np.empty((horizon, n))
    markov = np.empty(horizon)  # C A^j B, j = 0..horizon-1
    row = C.copy()
    for i in range(horizon):
        markov[i] = row @ B
        row = row @ A
        P[i] = row
    return P, np.cumsum(markov)


def design_pfc(
    model,
    *,
    lam: float,
    n1: int,
    n2: int | None = None,
    form: str | None = "observable",
) -> PfcDesign:
    """PFC law for one (or two) coincidence points (eqs. 7-12, SPEC section 3).

    One coincidence point n1:

        u(k) = [(1 - lam^n1) r - (C A^n1 - lam^n1 C) x(k)] / H_n1 = -K x(k) + beta r.

    Two coincidence points n1 < n2: u(k) minimises the sum of the squared
    coincidence errors (y(k+n) - w(k+n))^2 over n in {n1, n2}, i.e.
    K = sum_n H_n (C A^n - lam^n C) / sum_n H_n^2 and
    beta = sum_n H_n (1 - lam^n) / sum_n H_n^2.

    Parameters
    ----------
    model : control.TransferFunction, control.StateSpace or ModelFile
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
    DesignError
        lam outside (0, 1), n1 < 1 or not an integer, n2 <= n1, a horizon beyond
        MAX_HORIZON, or no control authority (H_n1 ~ 0 relative to the model's
        step response).

    Examples
    --------
    >>> import control
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> round(float(d.K[0]), 9), round(d.beta, 9), d.closed_loop_poles.round(9)
    (-0.6, 0.4, array([0.8]))
    """
    lam = _check_lam(lam)
    n1 = _check_horizon(n1, "n1")
    if n2 is not None:
        n2 = _check_horizon(n2, "n2")
        if n2 <= n1:
            raise DesignError(f"n2 must be greater than n1 = {n1}; got n2 = {n2}")
    sys = realize(model, form=form)
    A = np.asarray(sys.A, dtype=float)
    B = np.asarray(sys.B, dtype=float).reshape(-1)
    C = np.asarray(sys.C, dtype=float).reshape(-1)
    n = A.shape[0]
    points = [n1] if n2 is None else [n1, n2]
    P, H = prediction_matrices(A, B, C, min(max(points) + n, MAX_HORIZON))
    scale = np.max(np.abs(H))
    for point in points:
        if not abs(H[point - 1]) > _AUTHORITY_RTOL * scale:
            raise DesignError(
                f"no control authority at n{points.index(point) + 1}={point}: the model's "
                f"step response H_{point} = {H[point - 1]:.3g} is ~0 (largest |H_i| over "
                f"the first {len(H)} samples is {scale:.3g}); choose another coincidence point"
            )
    idx = np.array(points) - 1
    h = H[idx]
    lam_pow = lam ** np.array(points, dtype=float)
    # eq. (9) with eq. (6): H_n u = (1 - lam^n) r - (C A^n - lam^n C) x, stacked
    # over the coincidence points and solved in the least-squares sense.
    rows = P[idx] - lam_pow[:, None] * C[None, :]
    K = h @ rows / (h @ h)
    beta = float(h @ (1.0 - lam_pow) / (h @ h))
    poles = np.linalg.eigvals(A - np.outer(B, K))
    poles = poles[np.lexsort((np.imag(poles), -np.abs(poles)))]
    if np.all(np.imag(poles) == 0):
        poles = poles.real
    dominant = poles[0].item()
    return PfcDesign(
        A=_readonly(A),
        B=_readonly(B),
        C=_readonly(C),
        lam=lam,
        n1=n1,
        n2=n2,
        K=_readonly(K),
        beta=beta,
        h_n1=float(H[n1 - 1]),
        closed_loop_poles=_readonly(poles) if np.isrealobj(poles) else _ro_complex(poles),
        dominant_pole=dominant,
        ts_s=float(sys.dt),
        form=form,
    )


def _ro_complex(a) -> np.ndarray:
    a = np.array(a, dtype=complex)
    a.setflags(write=False)
    return a
