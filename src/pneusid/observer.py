"""Full-order state observer by pole placement (section 4.2, eqs. 13-15).

The observer of eq. (13), x̂(k+1) = A x̂(k) + B u(k) + Kob (y(k) - C x̂(k)), has
error dynamics x̃(k+1) = (A - Kob C) x̃(k) (eq. 14); Kob places eig(A - Kob C)
(eq. 15) by pole placement on the dual pair (Aᵀ, Cᵀ): A - Kob C has the
eigenvalues of (Aᵀ - Cᵀ Kobᵀ)ᵀ.

:func:`design_disturbance_observer` places the observer of the model augmented
with a constant input disturbance (:func:`pneusid.law.augment`, the offset-free
PFC-O): n + 1 poles, the last one the disturbance estimate's.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from pneusid import _validate as v
from pneusid import law
from pneusid.errors import DesignError, ParameterError
from pneusid.poles import by_decreasing_modulus, real_if_real

__all__ = ["ObserverDesign", "design_observer", "design_disturbance_observer", "PAPER_OBSERVER_POLES",
           "DEFAULT_DISTURBANCE_POLE"]

#: The observer poles chosen in section 4.2 of the paper.
PAPER_OBSERVER_POLES = (0.05, 0.04, 0.001)

#: Default pole of the input-disturbance estimate (``pneusid design
#: --disturbance-observer``): at Ts = 0.01 s a time constant of about 0.2 s,
#: a few times slower than the paper's settling (0.79 s) so that the estimate
#: follows a load or a leak, not the transient.
DEFAULT_DISTURBANCE_POLE = 0.95

# Relative tolerance for two requested poles to count as repeated, and for a
# complex pole's partner to count as its conjugate.
_POLE_RTOL = 1e-9
# Relative singular-value tolerance for the observability matrix rank.
_OBSV_RTOL = 1e-10


@dataclass(frozen=True, eq=False)
class ObserverDesign:
    """Observer gain and its error-dynamics poles.

    Attributes
    ----------
    Kob : ndarray, shape (n,)
        Observer gain of eq. (13), state units per mm.
    poles : ndarray, shape (n,)
        Achieved eig(A - Kob C) (eq. 15), sorted by decreasing magnitude.
    requested_poles : ndarray, shape (n,)
        The poles asked for, in the order given.
    method : str
        "place" (python-control, Tits-Yang via scipy) or "acker" (Ackermann,
        used when the requested poles repeat).
    disturbance : bool
        True for the observer of the model augmented with a constant input
        disturbance (:func:`design_disturbance_observer`): Kob, the poles and
        the requested poles then have n + 1 entries, the last pole requested
        for the disturbance estimate.
    """

    Kob: np.ndarray
    poles: np.ndarray
    requested_poles: np.ndarray
    method: str
    disturbance: bool = False

    @property
    def n_states(self) -> int:
        """Length of the estimated state (n, or n + 1 with the disturbance)."""
        return int(np.asarray(self.Kob).size)


def _rank(M: np.ndarray) -> int:
    sv = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(sv > _OBSV_RTOL * sv[0])) if sv[0] > 0 else 0


def _as_system(A, C) -> tuple[np.ndarray, np.ndarray]:
    A = v.matrix(A, "A", square=True)
    n = A.shape[0]
    C = v.vector(C, "C", size=n).reshape(1, n)
    rank = _rank(control.obsv(A, C))
    if rank < n:
        raise DesignError(
            f"the pair (A, C) is not observable: rank of the observability matrix "
            f"control.obsv(A, C) is {rank}, expected {n}; no observer can place all poles"
        )
    return A, C


def _as_poles(poles, n: int) -> np.ndarray:
    p = v.complex_vector(poles, "poles")
    if p.size != n:
        raise ParameterError(f"poles must hold {n} values (one per state); got {p.size}")
    outside = p[np.abs(p) >= 1.0]
    if outside.size:
        raise ParameterError(
            "observer poles must lie strictly inside the unit circle (|p| < 1) for the "
            f"estimation error to vanish (eq. 14); got {_fmt(outside)}"
        )
    # complex poles must come in conjugate pairs (real A, real Kob)
    left = [q for q in p if q.imag != 0]
    while left:
        q = left.pop(0)
        match = [i for i, w in enumerate(left) if abs(w - q.conjugate()) <= _POLE_RTOL * max(1.0, abs(q))]
        if not match:
            raise ParameterError(
                f"complex observer poles must come in conjugate pairs; {q} has no partner"
            )
        left.pop(match[0])
    return p if np.any(p.imag != 0) else p.real


def _fmt(values) -> str:
    return ", ".join(f"{complex(q).real:g}" if complex(q).imag == 0 else f"{complex(q):g}" for q in values)


def _has_repeats(p: np.ndarray) -> bool:
    d = np.abs(p[:, None] - p[None, :])
    scale = np.maximum(1.0, np.abs(p))[:, None]
    np.fill_diagonal(d, np.inf)
    return bool(np.any(d <= _POLE_RTOL * scale))


def design_observer(A, C, poles) -> ObserverDesign:
    """Observer gain Kob placing eig(A - Kob C) at `poles` (eqs. 13-15).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix of the realisation used by the controller.
    C : array_like, shape (n,) or (1, n)
        Output vector.
    poles : sequence of n numbers
        Requested observer poles, inside the unit circle; complex ones in
        conjugate pairs. The paper uses 0.05, 0.04, 0.001
        (:data:`PAPER_OBSERVER_POLES`).

    Returns
    -------
    ObserverDesign

    Raises
    ------
    ParameterError
        A pole with |p| >= 1, the wrong number of poles, a complex pole
        without its conjugate, or A, C of the wrong shape or not finite.
    ParameterTypeError
        Poles that are not numbers (a string, ...).
    DesignError
        (A, C) unobservable: no observer can place every pole.

    Notes
    -----
    ``control.place`` (Tits-Yang, via ``scipy.signal.place_poles``) refuses a
    pole repeated more than rank(Cᵀ) = 1 times, so requested poles that repeat
    are placed by Ackermann's formula (``control.acker``) instead; it handles
    repeated poles for a single output but is less well conditioned, and a
    repeated pole is sensitive (its achieved value may differ from the request
    by ~sqrt(machine epsilon)).

    Examples
    --------
    >>> obs = design_observer([[0.5, 1.0], [0.0, 0.2]], [1.0, 0.0], [0.1, 0.05])
    >>> obs.poles.round(12)
    array([0.1 , 0.05])
    """
    A, C = _as_system(A, C)
    return _place(A, C, _as_poles(poles, A.shape[0]), disturbance=False)


def _place(A: np.ndarray, C: np.ndarray, p: np.ndarray, *, disturbance: bool) -> ObserverDesign:
    if _has_repeats(p):
        method = "acker"
        L = np.asarray(control.acker(A.T, C.T, p), dtype=float)
    else:
        method = "place"
        L = np.asarray(control.place(A.T, C.T, p), dtype=float)
    Kob = L.reshape(-1)
    achieved = np.linalg.eigvals(A - np.outer(Kob, C)).astype(complex)
    achieved = real_if_real(by_decreasing_modulus(achieved))
    Kob.setflags(write=False)
    p = np.array(p)
    p.setflags(write=False)
    return ObserverDesign(Kob=Kob, poles=achieved, requested_poles=p, method=method, disturbance=disturbance)


def design_disturbance_observer(A, B, C, poles, disturbance_pole=DEFAULT_DISTURBANCE_POLE) -> ObserverDesign:
    """Observer of the state and a constant input disturbance (offset-free PFC-O).

    The model augmented with d, x(k+1) = A x + B (u + d), d(k+1) = d
    (:func:`pneusid.law.augment`; Pannocchia & Rawlings 2003), observed as in
    eq. (13) on the augmented pair: Kob (n + 1 gains) places
    eig(A_a - Kob C_a) at `poles` and `disturbance_pole`. The law then
    subtracts the estimate, u = -K x̂ + β r - d̂ (:mod:`pneusid.law`).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B, C : array_like, shape (n,)
        The realisation the PFC law was designed on (``design.A``, ...).
    poles : sequence of n numbers
        Poles of the state estimate, as :func:`design_observer`'s.
    disturbance_pole : float
        Pole of the disturbance estimate, 0 <= p < 1: its time constant
        (-Ts / ln p) is how fast d̂ follows a change of load (default
        :data:`DEFAULT_DISTURBANCE_POLE`).

    Returns
    -------
    ObserverDesign
        ``disturbance=True``; ``requested_poles`` ends with `disturbance_pole`.

    Raises
    ------
    ParameterError
        Bad poles (as :func:`design_observer`), a disturbance pole outside
        [0, 1), or matrices of the wrong shape.
    DesignError
        (A, C) unobservable, or the model has a zero at z = 1
        (rank [[A - I, B], [C, 0]] < n + 1, Maeder, Borrelli & Morari 2009):
        a constant input disturbance is then invisible at the output.

    Examples
    --------
    >>> obs = design_disturbance_observer([[0.5]], [0.5], [1.0], [0.1], 0.9)
    >>> obs.Kob.size, obs.poles.round(12).tolist(), obs.disturbance
    (2, [0.9, 0.1], True)
    """
    A, C = _as_system(A, C)
    n = A.shape[0]
    B = v.vector(B, "B", size=n)
    p = _as_poles(poles, n)
    dp = v.real(disturbance_pole, "disturbance_pole", minimum=0.0, maximum=1.0, include_maximum=False)
    rank = _rank(np.block([[A - np.eye(n), B[:, None]], [C, np.zeros((1, 1))]]))
    if rank < n + 1:
        raise DesignError(
            f"the model has a zero at z = 1: rank [[A - I, B], [C, 0]] is {rank}, expected {n + 1} "
            "(Maeder, Borrelli & Morari 2009), so a constant input disturbance does not show at the "
            "output and cannot be estimated"
        )
    Aa, _, Ca = law.augment(A, B, C.reshape(-1))
    return _place(Aa, Ca.reshape(1, -1), np.append(p, dp).astype(p.dtype), disturbance=True)
