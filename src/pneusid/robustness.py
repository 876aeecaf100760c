"""Robustness of a PFC-O design: gain, phase and delay margins, and the sensitivity peak Ms.

The loop is broken at the plant input, where the valves receive the command.
With the observer of eq. (13) the controller is a dynamic compensator from the
measurement y to the command u. Setting r = 0 in the law of
:mod:`pneusid.law` (u(k) = -K x̂(k), x̂(k+1) = A x̂ + B u + Kob (y - C x̂))
gives

    x̂(k+1) = (A - B K - Kob C) x̂(k) + Kob y(k),     u(k) = -K x̂(k),

so u = -F(z) y with the compensator

    F(z) = K (zI - A + B K + Kob C)^-1 Kob

(the "prediction estimator" compensator of Franklin, Powell & Workman,
*Digital Control of Dynamic Systems*, 3rd ed., sec. 8.3-8.5: the estimate at
k uses the measurements up to k - 1, as :class:`pneusid.controllers.PFCOController`
does), and the loop transfer function at the plant input

    L(z) = F(z) G(z),    G(z) = C (zI - A)^-1 B        (negative feedback).

Its closed loop has the poles eig(A - B K) and eig(A - Kob C) (separation).
With a disturbance observer (offset-free PFC-O, :mod:`pneusid.law`) the
compensator runs on the augmented matrices A_a, B_a, C_a, K_a = [K, 1]
(:func:`pneusid.law.matrices`), F(z) = K_a (zI - A_a + B_a K_a + Kob C_a)^-1 Kob,
with an integrator (the disturbance estimate) at z = 1; the plant G keeps its
n states. For the PFC with the state measured (no observer) the loop at the plant input
is the state-feedback loop L(z) = K (zI - A)^-1 B.

Margins are those of ``control.stability_margins`` on L (exact crossings on
the unit circle, plus a crossing exactly at z = -1 or z = 1, which it misses):
the gain margin of the -180° crossing nearest to unit gain
(python-control's choice; below 1 it is a *reduction* margin), the phase
margin at the gain crossover, and the delay margin -- the smallest extra
delay, in samples, that brings a gain crossover to -180°: min_i PM_i / (ω_i Ts).
The sensitivity peak Ms = max_ω |S(e^{jωTs})|, S = 1 / (1 + L), is computed
from the frequency response (:func:`sensitivity_peak`, vectorised over
designs, also used by the tuning grid); 1/Ms is the distance of L from -1.
A common guideline is Ms <= 2 (:data:`MS_GUIDELINE`; then GM >= 2 and
PM >= 29°). All of this is the *linear* loop: saturation (±255 PWM) is not in it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from pneusid import _validate as v
from pneusid import law
from pneusid.errors import ParameterError
from pneusid.poles import closed_loop_poles

__all__ = [
    "LOOPS",
    "MS_GUIDELINE",
    "Margins",
    "loop_transfer",
    "margins",
    "sensitivity_peak",
    "delay_margin",
    "loop_robustness",
    "design_margins",
]

#: The loops :func:`loop_transfer` can break: the PFC-O compensator, or the
#: state-feedback loop of the PFC with a measured state.
LOOPS = ("pfc-o", "state-feedback")

#: A usual upper bound of the sensitivity peak (Åström & Murray, *Feedback
#: Systems*, sec. 12.2: Ms in 1.2-2; Ms <= 2 guarantees GM >= 2, PM >= 29°).
MS_GUIDELINE = 2.0

# The frequency grid of the sweeps (sensitivity_peak, delay_margin, loop_robustness): cells
# of π/_N_THETA over [0, π] in θ = ω Ts that bracket every gain crossover and every local
# maximum of |S|, each then refined by a few safeguarded Newton steps (to _NEWTON_TOL rad,
# at most _NEWTON_MAX_STEPS, the fallback bisection included). Two crossovers, or a peak
# of |S|, closer together than one cell are taken for none (or one).
_N_THETA = 256
_NEWTON_TOL = 1e-12
_NEWTON_MAX_STEPS = 60


@dataclass(frozen=True)
class Margins:
    """Stability margins of one loop broken at the plant input.

    Attributes
    ----------
    loop : {"pfc-o", "state-feedback"}
    gain_margin : float
        The factor k > 1 by which the loop gain may grow before the closed loop
        first loses stability (inf: it never does). Found at the -180°
        crossings of L and confirmed by the eigenvalues of the closed loop with
        k in the loop (module docstring), so a crossing at which the closed
        loop stays stable (a loop that only touches -1/k) is passed over.
    gain_margin_db : float
        ``20 log10(gain_margin)``.
    phase_crossover_rad_s : float
        Frequency of that crossing (NaN: none).
    phase_margin_deg : float
        The smallest angular distance, in degrees, from L to -1 over every gain
        crossover: 180° - |arg L| with arg L in (-180°, 180°], so 0 to 180°
        (inf: |L| never 1).
    gain_crossover_rad_s : float
        Its frequency (NaN: none).
    delay_margin_samples : float
        Smallest extra input delay (samples of Ts, may be fractional) that
        destabilises the loop, over the same gain crossovers (inf: none).
    ms : float
        Sensitivity peak max |1 / (1 + L)| (inf if L passes through -1).
    ms_frequency_rad_s : float
        Where it occurs.
    stable : bool
        Whether the loop closed on the model is stable (margins of an unstable
        loop do not describe robustness).
    crossing_method : {"sweep", "poly", "frd"} or None
        How the crossings were found: "sweep", this module's frequency sweep
        refined by Newton's method with the gain margins confirmed by closed-loop
        eigenvalues; "poly" and "frd", python-control's polynomial roots or its
        frequency grid (files written before the sweep); None: not recorded.
    gain_margin_lower : float or None
        For a conditionally stable loop, the factor k < 1 below which the closed
        loop loses stability (a reduction margin); 0.0 when the loop stays
        stable down to zero gain; None: not recorded (an older file).
    lower_phase_crossover_rad_s : float
        Frequency of that crossing (NaN: none or not recorded).
    gain_crossovers : tuple of (float, float), or None
        Every gain crossover (|L| = 1) as (rad/s, phase margin there, degrees),
        by frequency; None: not recorded.
    phase_crossovers : tuple of (float, float), or None
        Every -180° crossing of L as (rad/s, the gain factor -1/L there at which
        the closed loop has a pole on the unit circle), by frequency,
        ω = 0 and the Nyquist frequency π/Ts included when L is finite and
        negative there; None: not recorded.
    """

    loop: str
    gain_margin: float
    gain_margin_db: float
    phase_crossover_rad_s: float
    phase_margin_deg: float
    gain_crossover_rad_s: float
    delay_margin_samples: float
    ms: float
    ms_frequency_rad_s: float
    stable: bool
    crossing_method: str | None = None
    gain_margin_lower: float | None = None
    lower_phase_crossover_rad_s: float = math.nan
    gain_crossovers: tuple | None = None
    phase_crossovers: tuple | None = None

    def as_dict(self) -> dict:
        """Plain dict; non-finite figures as None (JSON has no inf), crossings as lists."""
        out = {}
        for key, value in self.__dict__.items():
            if isinstance(value, float) and not math.isfinite(value):
                value = None
            elif isinstance(value, tuple):
                value = [list(pair) for pair in value]
            out[key] = value
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "Margins":
        """The inverse of :meth:`as_dict` (a gains file's ``robustness`` entry).

        None stands for inf (an infinite margin) or NaN (no frequency), and
        stays None where "not recorded" is what it means (older files).
        """
        out = {}
        for key, value in d.items():
            if key in _CROSSING_LISTS:
                value = None if value is None else tuple((float(w), float(x)) for w, x in value)
            elif value is None and key not in _NULL_IS_NONE:
                value = math.nan if key in _NULL_IS_NAN else math.inf
            out[key] = value
        return cls(**out)

    def text(self) -> str:
        """One line for a terminal or a report, each figure rounded to what it means."""
        gm = "inf (no -180° crossing)" if not math.isfinite(self.gain_margin) else (
            f"{self.gain_margin:.3g} ({self.gain_margin_db:+.1f} dB){_at(self.phase_crossover_rad_s)}")
        if self.gain_margin_lower:  # a conditionally stable loop
            gm += (f", lower gain margin {self.gain_margin_lower:.3g} "
                   f"({20 * math.log10(self.gain_margin_lower):+.1f} dB){_at(self.lower_phase_crossover_rad_s)}")
        pm = ("inf (|L| never 1)" if not math.isfinite(self.phase_margin_deg)
              else f"{self.phase_margin_deg:.1f}°{_at(self.gain_crossover_rad_s)}")
        if self.gain_crossovers is not None and len(self.gain_crossovers) > 1:
            pm += (f" (the least of {len(self.gain_crossovers)} gain crossovers: "
                   + ", ".join(f"{p:.1f}° at {w:.3g}" for w, p in self.gain_crossovers) + " rad/s)")
        dm = ("inf" if not math.isfinite(self.delay_margin_samples)
              else f"{self.delay_margin_samples:.2f} samples")
        ms = "inf" if not math.isfinite(self.ms) else f"{self.ms:.3f}"
        grid = " (gain and phase crossings on python-control's frequency grid)" if self.crossing_method == "frd" else ""
        return f"gain margin {gm}, phase margin {pm}{grid}, delay margin {dm}, Ms {ms}"


def _at(w_rad_s: float) -> str:
    return f" at {w_rad_s:.3g} rad/s" if math.isfinite(w_rad_s) else ""


# How a gains file's null reads back (JSON has no inf or NaN): inf (an infinite margin),
# NaN (no frequency), or None (a figure the file's writer did not record).
_NULL_IS_NAN = {"phase_crossover_rad_s", "gain_crossover_rad_s", "ms_frequency_rad_s",
                "lower_phase_crossover_rad_s"}
_NULL_IS_NONE = {"crossing_method", "gain_margin_lower"}
_CROSSING_LISTS = {"gain_crossovers", "phase_crossovers"}


def _matrices(design, observer=None):
    A = np.asarray(design.A, dtype=float)
    B = np.asarray(design.B, dtype=float).reshape(-1)
    C = np.asarray(design.C, dtype=float).reshape(-1)
    K = np.asarray(design.K, dtype=float).reshape(-1)
    L = None if observer is None else np.asarray(observer.Kob, dtype=float).reshape(-1)
    return A, B, C, K, L, bool(getattr(observer, "disturbance", False))


def loop_transfer(design, observer=None) -> control.StateSpace:
    """L(z) broken at the plant input (module docstring), as a python-control system.

    Parameters
    ----------
    design : pneusid.pfc.PfcDesign
    observer : pneusid.observer.ObserverDesign or None
        With it, L = F G with the PFC-O compensator F (on the augmented
        matrices for a disturbance observer); without, the state-feedback
        loop K (zI - A)^-1 B.

    Returns
    -------
    control.StateSpace
        Discrete, sample time ``design.ts_s``, SISO.

    Examples
    --------
    >>> import control
    >>> from pneusid.pfc import design_pfc
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> L = loop_transfer(d)   # K (z - 0.5)^-1 B with K = -0.6, B = 0.5
    >>> round(complex(L(1.0)).real, 12)   # -0.3 / 0.5
    -0.6
    """
    A_L, b_L, c_L = _loop_matrices(design, observer)
    return control.ss(A_L, b_L[:, None], c_L[None, :], 0.0, float(design.ts_s))


@dataclass(frozen=True)
class _Loops:
    """The return difference T(z) = 1 + L(z) of every design, as its roots.

    By the matrix determinant lemma, 1 + c_L (zI - A_L)^-1 b_L = det(zI - A_L + b_L c_L)
    / det(zI - A_L) for the loop's state space (:func:`_loop_state_space`), so

        T(z) = prod_i (z - zeros_i) / prod_i (z - poles_i),    S = 1 / T,   L = T - 1,

    the zeros the closed-loop poles (eig(A - B K) and, with an observer, eig(A_c - Kob C_c):
    separation) and the poles those of the open loop (eig(A) and, with an observer, the
    compensator's eig(A_c - B_c K_c - Kob C_c)); both monic of one degree, as L is strictly
    proper. Written with roots so that every design, frequency and derivative is one
    array operation (d/dθ log|z - r| = Re(j z / (z - r)) on z = e^{jθ}). Each group of
    roots is one array (m, k) per design or (k,) shared by all designs.
    """

    zeros: tuple
    poles: tuple
    m: int

    def rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The zeros (R, nz) and poles (R, np) of the designs `rows` (R,), one row each."""
        def gather(groups):
            return np.concatenate([g[rows] if g.ndim == 2 else np.broadcast_to(g, (rows.size, g.size))
                                   for g in groups], axis=1)
        return gather(self.zeros), gather(self.poles)


def _eig(X: np.ndarray) -> np.ndarray:
    return np.linalg.eigvals(X).astype(complex)


def _loop_roots(A, B, C, K, L, disturbance=False, pfc_poles=None) -> _Loops:
    """:class:`_Loops` of every design (rows of K, and of Kob = L when 2-D).

    With `disturbance` the compensator's A, B, C, K are the augmented ones of
    :func:`pneusid.law.augment` (K_a = [K, 1], Kob of n + 1 entries); the plant keeps its
    n states. `pfc_poles`: eig(A - B K) of the designs (m, n) when known already.
    """
    m = K.shape[0]
    zeros = (_eig(A[None] - B[None, :, None] * K[:, None, :]) if pfc_poles is None else pfc_poles,)
    if L is None:
        return _Loops(zeros=zeros, poles=(_eig(A),), m=m)
    Ac, Bc, Cc = law.augment(A, B, C) if disturbance else (A, B, C)
    Kc = np.hstack([K, np.ones((m, 1))]) if disturbance else K
    observer = _eig(Ac - np.outer(L, Cc)) if L.ndim == 1 else _eig(Ac[None] - L[:, :, None] * Cc[None, None, :])
    Lm = np.broadcast_to(L, (m, L.shape[-1]))
    M = Ac[None] - Bc[None, :, None] * Kc[:, None, :] - Lm[:, :, None] * Cc[None, None, :]
    return _Loops(zeros=zeros + (observer,), poles=(_eig(A), _eig(M)), m=m)


def _monic_poly(roots: np.ndarray) -> np.ndarray:
    """Coefficients (highest power first) of prod (z - r), batched over the leading axes."""
    c = np.ones(roots.shape[:-1] + (1,), dtype=complex)
    for k in range(roots.shape[-1]):
        c = np.concatenate([c, np.zeros_like(c[..., :1])], axis=-1) - np.concatenate(
            [np.zeros_like(c[..., :1]), c * roots[..., k:k + 1]], axis=-1)
    return c


def _on_circle(c: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Polynomials with coefficient rows c (m, d+1) at z = e^{jθ} of a grid θ (W,): (m, W).

    The coefficients are those of characteristic polynomials of real matrices, so real
    (their imaginary parts are eigenvalue round-off): p(e^{jθ}) = Σ c_k cos kθ + j Σ c_k
    sin kθ is one real product with a table of cos and sin, where Horner's rule or the
    product over the roots makes complex temporaries of the size (m, W). ``einsum``, not
    ``@``: a threaded BLAS product of this size spends more time starting its threads on a
    busy machine than multiplying.
    """
    k_theta = np.arange(c.shape[-1] - 1, -1, -1)[:, None] * theta[None, :]
    re_im = np.einsum("mk,kw->mw", np.ascontiguousarray(c.real), np.hstack([np.cos(k_theta), np.sin(k_theta)]))
    out = np.empty((c.shape[0], theta.size), dtype=complex)
    out.real, out.imag = re_im[:, :theta.size], re_im[:, theta.size:]
    return out


def _return_difference_on_grid(loops: _Loops, theta: np.ndarray) -> np.ndarray:
    """T(e^{jθ}) = 1 + L of every design on the grid θ (W,): shape (m, W), for bracketing
    (the refinements evaluate T from the roots, :func:`_factors`)."""
    z = np.exp(1j * theta)
    own = {}
    shared = np.ones(theta.size, dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        for key, group, power in (("zeros", loops.zeros, 1), ("poles", loops.poles, -1)):
            mine = [g for g in group if g.ndim == 2]
            for g in group:
                if g.ndim == 1:
                    shared *= np.prod(z[:, None] - g[None, :], axis=1) ** power
            own[key] = (_on_circle(_monic_poly(np.concatenate(mine, axis=1)), theta) if mine
                        else np.ones((loops.m, theta.size), dtype=complex))
        return shared * own["zeros"] / own["poles"]


def _factors(zeros: np.ndarray, poles: np.ndarray, theta: np.ndarray):
    """z = e^{jθ} at one point θ (R,) per row of the roots (:meth:`_Loops.rows`), and the
    factors z - zeros (R, nz), z - poles (R, np) of T there."""
    z = np.exp(1j * theta)
    return z, z[:, None] - zeros, z[:, None] - poles


def _return_difference_at(zeros: np.ndarray, poles: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """T at z = e^{jθ}, one point θ (R,) per row of the roots, from the roots."""
    _, dz, dp = _factors(zeros, poles, theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.prod(dz, axis=1) / np.prod(dp, axis=1)


def _loop_at(loops: _Loops, rows: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """L(e^{jθ}) = T - 1 at one point θ (R,) per design of `rows` (R,)."""
    return _return_difference_at(*loops.rows(rows), theta) - 1.0


def _as_loop_arguments(A, B, C, K, Kob, ts_s, disturbance=False):
    A = v.matrix(A, "A", square=True)
    n = A.shape[0]
    B = v.vector(B, "B", size=n)
    C = v.vector(C, "C", size=n)
    K = v.matrix(np.atleast_2d(v.array(K, "K")), "K", cols=n)
    L = None if Kob is None else v.array(Kob, "Kob")
    if v.flag(disturbance, "disturbance") and (L is None or L.shape[-1] != n + 1):
        raise ParameterError(f"disturbance=True needs Kob with n + 1 = {n + 1} gains (the augmented "
                               f"observer); got {None if L is None else L.shape[-1]}")
    return A, B, C, K, L, v.positive(ts_s, "ts_s")


_THETA = np.linspace(0.0, np.pi, _N_THETA + 1)
# The finer grid of one design's margins (:func:`margins`), where the cost of 32 times the
# points is nothing: two crossings closer than one of its steps would be taken for none.
_THETA_FINE = np.linspace(0.0, np.pi, 32 * _N_THETA + 1)


def sensitivity_peak(A, B, C, K, Kob=None, *, ts_s: float, disturbance: bool = False
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Ms = max_ω |S(e^{jωTs})| of many designs at once, from the frequency response.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B, C : array_like, shape (n,)
    K : array_like, shape (m, n) or (n,)
        Feedback gains of the designs.
    Kob : array_like, shape (n,) or (m, n), or None
        Observer gain(s): the PFC-O loop; None: the state-feedback loop.
    ts_s : float, keyword-only
        Sample time, s.
    disturbance : bool, keyword-only
        The observer estimates a constant input disturbance too (Kob of
        n + 1 gains, shape (n + 1,) or (m, n + 1); the law K_a = [K, 1]).

    Returns
    -------
    ms : ndarray, shape (m,)
        The peak (a scalar design gives shape (1,)).
    omega_rad_s : ndarray, shape (m,)
        Where it occurs.

    Notes
    -----
    |S| = |1 / T| with T = 1 + L the return difference, the ratio of the closed-loop
    and open-loop characteristic polynomials (matrix determinant lemma), evaluated from
    their roots. It is sampled on 257 points of θ = ωTs over [0, π]; every local maximum
    of the samples (θ = 0 and π included) is refined by safeguarded Newton steps on
    d/dθ log|S| within its neighbouring cells, and the largest is Ms (never below the
    largest sample). A design whose closed loop is unstable still gets a number (its Ms
    says nothing of robustness: check stability first).

    Examples
    --------
    First-order plant b/(z - a) under state feedback K: S = (z - a)/(z - a + K b),
    whose peak on the unit circle is at ω = 0 or at the Nyquist frequency:

    >>> a, b, k = 0.9, 0.5, 1.2
    >>> ms, w = sensitivity_peak([[a]], [b], [1.0], [[k]], ts_s=0.01)
    >>> p = a - k * b
    >>> bool(np.isclose(ms[0], max(abs(1 - a) / abs(1 - p), (1 + a) / (1 + p))))
    True
    """
    A, B, C, K, L, ts = _as_loop_arguments(A, B, C, K, Kob, ts_s, disturbance)
    loops = _loop_roots(A, B, C, K, L, disturbance)
    return _peak(loops, _THETA, _return_difference_on_grid(loops, _THETA), ts)


def delay_margin(A, B, C, K, Kob=None, *, ts_s: float, disturbance: bool = False) -> np.ndarray:
    """The delay margin of many designs at once, in samples, from the frequency response.

    An extra input delay of d samples multiplies L by e^{-jθd} (θ = ωTs): it turns
    the point L(e^{jθc}) of each gain crossover (|L| = 1) clockwise by θc·d, and the
    loop goes unstable when one reaches -1. So d = lag_i / θc_i, lag_i the clockwise
    angle from L(e^{jθc_i}) to -1 (python-control's phase margin, taken modulo 360°),
    minimised over the crossovers; inf when |L| never crosses 1.

    Parameters
    ----------
    A, B, C, K, Kob, ts_s, disturbance
        As :func:`sensitivity_peak`.

    Returns
    -------
    ndarray, shape (m,)
        Samples of Ts (may be fractional).

    Notes
    -----
    Where |L| >= 1 at the Nyquist frequency (and the loop is stable) a whole-sample
    delay may destabilise the loop before the crossovers say: the margin is then capped
    by the first whole number of samples with which the closed-loop eigenvalues leave
    the unit circle, as :func:`margins` does (one definition, :func:`_delay_margin`).
    The crossovers are the sign changes of |L| - 1 on the 257-point grid of
    :func:`sensitivity_peak`, each refined by safeguarded Newton steps on log|L|; two
    crossovers closer together than one grid step (π/256 rad per sample) would be missed.

    Examples
    --------
    First-order plant, state feedback: L = k b / (z - a) crosses |L| = 1 once.

    >>> a, b, k = 0.9, 0.5, 0.6
    >>> w = np.arccos((1 + a * a - (k * b) ** 2) / (2 * a))
    >>> lag = np.pi - np.angle(np.exp(1j * w) - a)
    >>> bool(np.isclose(delay_margin([[a]], [b], [1.0], [[k]], ts_s=0.01)[0], lag / w))
    True
    """
    A, B, C, K, L, _ = _as_loop_arguments(A, B, C, K, Kob, ts_s, disturbance)
    loops = _loop_roots(A, B, C, K, L, disturbance)
    T = _return_difference_on_grid(loops, _THETA)
    return _delay_margin(loops, _loop_state_space(A, B, C, K, L, disturbance),
                         _gain_crossovers(loops, _THETA, T))


def _newton_in_brackets(f, lo, hi, x, *, negative_at_lo=None):
    """Safeguarded Newton steps (Numerical Recipes' ``rtsafe``) on every bracket at once.

    `f(x)` gives (g, g') at the points x (R,): the function whose root is sought in
    [lo, hi] and its derivative. `negative_at_lo` (R,) of bool: whether g(lo) < 0 (a sign
    change in the bracket, kept by the sign of g); None for the maximum of a function
    whose derivative g is (decreasing through its root; the bracket kept by g > 0 on its
    left, and only uphill Newton steps taken).
    A Newton step that leaves the bracket, or does not exist, is a bisection. Stops when
    every step is below :data:`_NEWTON_TOL` (quadratic convergence: a few steps from a
    grid cell) or after :data:`_NEWTON_MAX_STEPS`. Returns the points.
    """
    for _ in range(_NEWTON_MAX_STEPS):
        g, dg = f(x)
        left = (g < 0) == negative_at_lo if negative_at_lo is not None else g > 0
        lo, hi = np.where(left, x, lo), np.where(left, hi, x)
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = g / dg
        step = x - delta
        # a converged point may sit on its bracket's edge, where the last step is round-off
        ok = np.isfinite(step) & (((step > lo) & (step < hi)) | (np.abs(delta) <= _NEWTON_TOL))
        if negative_at_lo is None:
            ok &= dg < 0  # toward a maximum only
        x_new = np.where(ok, step, 0.5 * (lo + hi))
        done = np.all(np.abs(x_new - x) <= _NEWTON_TOL)
        x = x_new
        if done:
            break
    return x


def _peak(loops: _Loops, theta: np.ndarray, T: np.ndarray, ts: float):
    """Ms and its frequency of every design from T on the grid `theta` (`T`, (m, W)): every
    local maximum of |S| on the grid (θ = 0 and π included, where |S| is even) refined by
    Newton's method on d/dθ log|S| in the cells either side, the largest kept."""
    with np.errstate(divide="ignore"):
        s = 1.0 / np.abs(T)
    ext = np.concatenate([s[:, 1:2], s, s[:, -2:-1]], axis=1)  # |S| is even about 0 and π
    rows, cols = np.nonzero((s >= ext[:, :-2]) & (s >= ext[:, 2:]))
    lo = theta[np.maximum(cols - 1, 0)]
    hi = theta[np.minimum(cols + 1, theta.size - 1)]
    zeros, poles = loops.rows(rows)

    def slope(t):  # d/dθ and d²/dθ² of log|S| = Σ log|z - poles| - Σ log|z - zeros|
        z, dz, dp = _factors(zeros, poles, t)
        with np.errstate(divide="ignore", invalid="ignore"):
            iz, ip = 1.0 / dz, 1.0 / dp
        g = np.real(1j * z * (np.sum(ip, axis=1) - np.sum(iz, axis=1)))
        dg = np.real(z * (np.sum(poles * ip * ip, axis=1) - np.sum(zeros * iz * iz, axis=1)))
        return g, dg

    # start at the vertex of the parabola through log|S| at the three samples
    with np.errstate(divide="ignore", invalid="ignore"):
        y0, y1, y2 = (np.log(ext[rows, cols + k]) for k in range(3))
        shift = 0.5 * (y0 - y2) / (y0 - 2.0 * y1 + y2)
    step = theta[1] - theta[0]
    start = theta[cols] + np.where(np.isfinite(shift), np.clip(shift, -0.5, 0.5), 0.0) * step
    t = _newton_in_brackets(slope, lo, hi, np.clip(start, lo, hi))
    with np.errstate(divide="ignore"):
        s_t = 1.0 / np.abs(_return_difference_at(zeros, poles, t))
    # a step that did not climb leaves the grid's own sample, so Ms is never below it
    better = s_t > s[rows, cols]
    t, s_t = np.where(better, t, theta[cols]), np.where(better, s_t, s[rows, cols])
    ms, w = np.full(loops.m, np.nan), np.full(loops.m, np.nan)
    order = np.lexsort((-s_t, rows))  # by design, largest first
    first = order[np.r_[True, rows[order][1:] != rows[order][:-1]]] if rows.size else order
    ms[rows[first]], w[rows[first]] = s_t[first], t[first] / ts
    return ms, w


def _gain_crossovers(loops: _Loops, theta: np.ndarray, T: np.ndarray):
    """Rows, θ and L of every gain crossover |L(e^{jθ})| = 1 of the designs, from T on the
    grid `theta`: the cells where |L| - 1 changes sign, each refined by Newton's method on
    log|L| (safeguarded by the cell)."""
    with np.errstate(invalid="ignore"):
        below = np.abs(T - 1.0) < 1.0
    rows, cols = np.nonzero(below[:, :-1] != below[:, 1:])
    zeros, poles = loops.rows(rows)

    def log_gain(t):  # log|L| and its derivative Re(L'/L), L' = dT/dθ = T jz (Σ 1/dz - Σ 1/dp)
        z, dz, dp = _factors(zeros, poles, t)
        with np.errstate(divide="ignore", invalid="ignore"):
            T_t = np.prod(dz, axis=1) / np.prod(dp, axis=1)
            L_t = T_t - 1.0
            dL = T_t * 1j * z * (np.sum(1.0 / dz, axis=1) - np.sum(1.0 / dp, axis=1))
            return np.log(np.abs(L_t)), np.real(dL / L_t)

    # start where log|L| interpolated linearly across the cell is 0
    lo, hi = theta[cols], theta[cols + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        h_lo, h_hi = np.log(np.abs(T[rows, cols] - 1.0)), np.log(np.abs(T[rows, cols + 1] - 1.0))
        start = lo + (hi - lo) * h_lo / (h_lo - h_hi)
    start = np.where(np.isfinite(start) & (start > lo) & (start < hi), start, 0.5 * (lo + hi))
    theta_c = _newton_in_brackets(log_gain, lo, hi, start, negative_at_lo=below[rows, cols])
    return rows, theta_c, _return_difference_at(zeros, poles, theta_c) - 1.0


def _lag_rad(L_c: np.ndarray) -> np.ndarray:
    """Clockwise angle (rad, in [0, 2π)) that turns L onto -1: the delay e^{-jθd} turns
    L clockwise, so an extra delay of lag/θ samples puts that point of L on -1."""
    return np.mod(np.angle(L_c) - np.pi, 2.0 * np.pi)


def _loop_state_space(A, B, C, K, L, disturbance=False):
    """A state space (A_L, b_L, c_L) of every design's L(z) = c_L (zI - A_L)^-1 b_L.

    State feedback: (A, B, K). PFC-O: the plant's state x and the compensator's
    x̂ (augmented with d̂ for a disturbance observer), fed by the plant input u,

        A_L = [[A, 0], [Kob C, A_c - B_c K_c - Kob C_c]],  b_L = [B; 0],  c_L = [0, K_c],

    a realisation that is not reduced, so A_L - b_L c_L is the closed loop with
    every mode of the real one (:func:`pneusid.law.closed_loop_matrices`),
    and A_L - k b_L c_L the closed loop with the loop gain scaled by k.

    Returns
    -------
    A_L : ndarray, shape (m, N, N)
    b_L : ndarray, shape (N,)
    c_L : ndarray, shape (m, N)
    """
    m, n = K.shape
    if L is None:
        return np.broadcast_to(A, (m, n, n)), B, K
    Ac, Bc, Cc = law.augment(A, B, C) if disturbance else (A, B, C)
    Kc = np.hstack([K, np.ones((m, 1))]) if disturbance else K
    Lm = np.broadcast_to(L, (m, L.shape[-1]))
    N = Bc.size
    A_L = np.zeros((m, n + N, n + N))
    A_L[:, :n, :n] = A
    A_L[:, n:, :n] = Lm[:, :, None] * C[None, None, :]
    A_L[:, n:, n:] = Ac[None] - Bc[None, :, None] * Kc[:, None, :] - Lm[:, :, None] * Cc[None, None, :]
    return A_L, np.concatenate([B, np.zeros(N)]), np.hstack([np.zeros((m, n)), Kc])


def _first_destabilising_delay(A_L, b_L, c_L, up_to: np.ndarray) -> np.ndarray:
    """The least whole number of samples d <= up_to of extra input delay z^-d with which the
    closed loop (A_L (R, N, N), b_L (N,), c_L (R, N)) of each loop is unstable, as floats
    (inf: none), all loops at once for each d."""
    R, n = c_L.shape
    out = np.full(R, np.inf)
    for d in range(1, int(up_to.max(initial=0)) + 1):
        live = np.nonzero((up_to >= d) & ~np.isfinite(out))[0]
        if live.size == 0:
            break
        # the delay line of d samples in front of the plant input: u_L(k) = w(k - d)
        M = np.zeros((live.size, n + d, n + d))
        M[:, :n, :n] = A_L[live]
        M[:, :n, n + d - 1] = b_L
        M[:, n, :n] = -c_L[live]  # negative feedback into the line
        M[:, n + 1:, n:n + d - 1] = np.eye(d - 1)
        unstable = np.max(np.abs(np.linalg.eigvals(M)), axis=1) >= 1.0
        out[live[unstable]] = float(d)
    return out


def _delay_margin(loops: _Loops, state_space, crossovers) -> np.ndarray:
    """The delay margin (samples) of every design from its gain crossovers (`crossovers`,
    the rows, θ and L of :func:`_gain_crossovers`): the least lag/θ over them, then, for a
    stable loop with |L| >= 1 at the Nyquist frequency, capped by the first whole number of
    samples that destabilises it (the one definition of :func:`delay_margin`,
    :func:`loop_robustness` and :func:`margins`).

    There the turn e^{-jθd} of a fractional delay d is no discrete system (e^{-jπd} is not
    real), so the crossover argument no longer bounds whole-sample delays; the closed-loop
    eigenvalues with the delay line do.
    """
    rows, theta_c, L_c = crossovers
    out = np.full(loops.m, np.inf)
    with np.errstate(divide="ignore"):
        np.minimum.at(out, rows, _lag_rad(L_c) / theta_c)
    every = np.arange(loops.m)
    zeros, poles = loops.rows(every)
    stable = np.all(np.abs(zeros) < 1.0, axis=1)
    nyquist = np.abs(_return_difference_at(zeros, poles, np.full(loops.m, np.pi)) - 1.0)
    cap = np.nonzero(stable & np.isfinite(out) & (nyquist >= 1.0))[0]
    if cap.size:
        A_L, b_L, c_L = state_space
        out[cap] = np.minimum(out[cap], _first_destabilising_delay(A_L[cap], b_L, c_L[cap], np.ceil(out[cap])))
    return out


def loop_robustness(A, B, C, K, Kob=None, *, ts_s: float, disturbance: bool = False,
                    closed_loop_poles=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ms, its frequency and the delay margin of many designs, from one frequency sweep.

    The same figures as :func:`sensitivity_peak` and :func:`delay_margin`, bit for
    bit, for half the work: the roots of the return difference and its values on the
    common grid are computed once for both (the tuning grid's gate,
    :func:`pneusid.tuning.tune_grid`).

    Parameters
    ----------
    A, B, C, K, Kob, ts_s, disturbance
        As :func:`sensitivity_peak`.
    closed_loop_poles : array_like of complex, shape (m, n), keyword-only
        eig(A - B K) of the designs when the caller has them already (the tuning grid,
        from :func:`pneusid.poles.closed_loop_poles`); None: computed here. Their order
        does not matter; the figures then agree with the two functions' to round-off.

    Returns
    -------
    ms : ndarray, shape (m,)
    omega_rad_s : ndarray, shape (m,)
        Where Ms occurs.
    delay_margin_samples : ndarray, shape (m,)

    Raises
    ------
    ParameterError
        As :func:`sensitivity_peak`; `closed_loop_poles` of another shape than K.

    Examples
    --------
    >>> a, b, k = 0.9, 0.5, 0.6
    >>> ms, w, dm = loop_robustness([[a]], [b], [1.0], [[k]], ts_s=0.01)
    >>> bool(ms[0] == sensitivity_peak([[a]], [b], [1.0], [[k]], ts_s=0.01)[0][0])
    True
    >>> bool(dm[0] == delay_margin([[a]], [b], [1.0], [[k]], ts_s=0.01)[0])
    True
    """
    A, B, C, K, L, ts = _as_loop_arguments(A, B, C, K, Kob, ts_s, disturbance)
    if closed_loop_poles is not None:
        closed_loop_poles = np.asarray(closed_loop_poles, dtype=complex)
        if closed_loop_poles.shape != K.shape:
            raise ParameterError(f"closed_loop_poles must have the shape of K, {K.shape} (eig(A - B K) of each "
                                 f"design); got {closed_loop_poles.shape}")
    loops = _loop_roots(A, B, C, K, L, disturbance, closed_loop_poles)
    T = _return_difference_on_grid(loops, _THETA)
    ms, w = _peak(loops, _THETA, T, ts)
    return ms, w, _delay_margin(loops, _loop_state_space(A, B, C, K, L, disturbance),
                                _gain_crossovers(loops, _THETA, T))


def _loop_matrices(design, observer=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The state space (A_L, b_L, c_L) of :func:`_loop_state_space` of one design."""
    A, B, C, K, L, dist = _matrices(design, observer)
    A_L, b_L, c_L = _loop_state_space(A, B, C, K[None, :], L, dist)
    return A_L[0], b_L, c_L[0]


def _stable_with_gain(A_L: np.ndarray, b_L: np.ndarray, c_L: np.ndarray, k: float) -> bool:
    """Whether the closed loop with the loop gain scaled by k has every pole inside the unit circle."""
    return bool(np.max(np.abs(np.linalg.eigvals(A_L - k * np.outer(b_L, c_L)))) < 1.0)


def _phase_crossovers(loops: _Loops, theta: np.ndarray, T: np.ndarray):
    """Rows and θ of every sign change of Im L on the grid `theta` (T on it, (m, W)), each
    refined by Newton's method on Im L (safeguarded by the cell); a sign change through a
    pole of L is among them (the caller checks that L is real there)."""
    negative = T.imag < 0  # Im L = Im T
    rows, cols = np.nonzero(negative[:, :-1] != negative[:, 1:])
    zeros, poles = loops.rows(rows)

    def imag(t):  # Im L and Im dL/dθ, dL/dθ = T jz (Σ 1/dz - Σ 1/dp)
        z, dz, dp = _factors(zeros, poles, t)
        with np.errstate(divide="ignore", invalid="ignore"):
            T_t = np.prod(dz, axis=1) / np.prod(dp, axis=1)
        return T_t.imag, np.imag(T_t * 1j * z * (np.sum(1.0 / dz, axis=1) - np.sum(1.0 / dp, axis=1)))

    lo, hi = theta[cols], theta[cols + 1]
    return rows, _newton_in_brackets(imag, lo, hi, 0.5 * (lo + hi), negative_at_lo=negative[rows, cols])


def margins(design, observer=None) -> Margins:
    """Gain, phase and delay margins and Ms of one design (module docstring).

    Parameters
    ----------
    design : pneusid.pfc.PfcDesign
    observer : pneusid.observer.ObserverDesign or None
        With it, the PFC-O compensator loop; without, the state-feedback loop.

    Returns
    -------
    Margins

    Notes
    -----
    Done here rather than with ``control.stability_margins`` (python-control
    0.10.2), whose figures are not the definition for the loops of this
    package: with two integrators (an integrating model and the disturbance
    estimate) the phase of L tends to -180° as ω → 0, where |L| → inf, and it
    reports that limit as a phase crossover (a gain margin below 1 at ω = 0);
    it misses a crossing exactly at the Nyquist frequency; it returns the gain
    margin of the crossing nearest to unit gain, not the factor at which the
    closed loop loses stability; its phase margin is arg L + 180° wrapped into
    (-180°, 180°], negative for a stable loop whose crossover sits at a
    positive phase; and for a loop of high order it falls back to a frequency
    grid. Here every -180° crossing of L gives the gain factor k = -1/L at
    which the closed loop has a pole on the unit circle there (k > 0 only, so
    the limit at an integrator, k = 0, is none), and the closed-loop
    eigenvalues between those factors (A_L - k b_L c_L) say which of them
    bound the stable range that holds k = 1.

    Examples
    --------
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer, PAPER_OBSERVER_POLES
    >>> d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    >>> m = margins(d, design_observer(d.A, d.C, PAPER_OBSERVER_POLES))
    >>> m.loop, m.stable, m.ms > 1, 0 < m.phase_margin_deg <= 180
    ('pfc-o', True, True, True)
    """
    A, B, C, K, L, dist = _matrices(design, observer)
    ts = float(design.ts_s)
    loops = _loop_roots(A, B, C, K[None, :], L, dist)
    state_space = _loop_state_space(A, B, C, K[None, :], L, dist)
    theta = _THETA_FINE
    T = _return_difference_on_grid(loops, theta)  # (1, W)

    # gain crossovers: the phase margin is the angle from L to -1 at each, the delay
    # margin the delay that turns the first of them onto -1 (:func:`_delay_margin`)
    crossovers = _gain_crossovers(loops, theta, T)
    _, theta_c, L_c = crossovers
    pm_each = 180.0 - np.abs(np.angle(L_c, deg=True))
    gain_crossovers = tuple((float(t / ts), float(p)) for t, p in zip(theta_c, pm_each))
    if theta_c.size:
        j = int(np.argmin(pm_each))
        pm, w_pm = float(pm_each[j]), float(theta_c[j] / ts)
    else:
        pm, w_pm = math.inf, math.nan
    dm = float(_delay_margin(loops, state_space, crossovers)[0])

    # phase crossovers: Im L = 0 with Re L < 0 inside the circle's half (the sweep), and
    # both ends of it, where L is real
    rows_p, theta_p = _phase_crossovers(loops, theta[1:-1], T[:, 1:-1])
    L_p = _loop_at(loops, rows_p, theta_p)
    # a sign change of Im L through a pole is no crossing: L is real at a true one
    real = np.abs(L_p.imag) <= 1e-6 * np.abs(L_p)
    theta_p, L_p = theta_p[real], L_p[real].real
    loop = _loop_matrices(design, observer)
    open_poles = np.linalg.eigvals(loop[0])
    ends = _loop_at(loops, np.zeros(2, dtype=int), np.array([0.0, math.pi])).real  # z = 1 (ω = 0), z = -1
    for t_end, z_end, value in zip((0.0, math.pi), (1.0, -1.0), ends):
        # L is infinite at an open-loop pole on the circle (an integrator at z = 1), which
        # the roots from computed eigenvalues only approach: that end is no crossing
        if np.isfinite(value) and np.min(np.abs(open_poles - z_end)) > 1e-6:
            near = np.abs(theta_p - t_end) < 1e-9  # the same crossing found by the sweep
            theta_p = np.append(theta_p[~near], t_end)
            L_p = np.append(L_p[~near], value)
    order = np.argsort(theta_p)
    theta_p, L_p = theta_p[order], L_p[order]
    neg = L_p < 0
    theta_p, k_p = theta_p[neg], -1.0 / L_p[neg]
    phase_crossovers = tuple((float(t / ts), float(k)) for t, k in zip(theta_p, k_p))

    poles = closed_loop_poles(A, B, K)
    stable = bool(np.all(np.abs(poles) < 1.0))
    if L is not None:
        m = law.matrices(design, observer)
        stable = stable and bool(np.all(np.abs(np.linalg.eigvals(m.A - np.outer(L, m.C))) < 1.0))
    (gm, w_gm), (gm_lower, w_lower) = _gain_margins(loop, theta_p / ts, k_p,
                                                    confirm=stable)
    ms, w_ms = sensitivity_peak(A, B, C, K[None, :], L, ts_s=ts, disturbance=dist)
    return Margins(
        loop="pfc-o" if L is not None else "state-feedback",
        gain_margin=gm, gain_margin_db=20 * math.log10(gm) if math.isfinite(gm) else math.inf,
        phase_crossover_rad_s=w_gm, phase_margin_deg=pm, gain_crossover_rad_s=w_pm,
        delay_margin_samples=dm, ms=float(ms[0]), ms_frequency_rad_s=float(w_ms[0]), stable=stable,
        crossing_method="sweep", gain_margin_lower=gm_lower, lower_phase_crossover_rad_s=w_lower,
        gain_crossovers=gain_crossovers, phase_crossovers=phase_crossovers,
    )


def _gain_margins(loop, w_rad_s: np.ndarray, k: np.ndarray, *, confirm: bool):
    """The upper and lower gain margins, each (factor, rad/s), from the critical factors k.

    The closed loop's poles move continuously with k and reach the unit circle
    only at a critical factor, so its stability is constant between two of them;
    the margins are the nearest factors on each side of 1 past which the closed
    loop is unstable (the eigenvalues at the midpoint of the next interval, or at
    twice / half the last factor). A loop that is not stable at k = 1 (`confirm`
    False) has no stable range: the nearest factors are given as they are.
    Upper: (inf, NaN) when none; lower: (0.0, NaN) when the loop stays stable
    down to zero gain.
    """
    order = np.argsort(k)
    k, w_rad_s = k[order], w_rad_s[order]
    above, below = np.nonzero(k > 1.0)[0], np.nonzero(k < 1.0)[0][::-1]
    upper, lower = (math.inf, math.nan), (0.0, math.nan)
    for i, nxt in zip(above, list(above[1:]) + [None]):
        probe = 2.0 * k[i] if nxt is None else 0.5 * (k[i] + k[nxt])
        if not confirm or not _stable_with_gain(*loop, probe):
            upper = (float(k[i]), float(w_rad_s[i]))
            break
    for i, nxt in zip(below, list(below[1:]) + [None]):
        probe = 0.5 * k[i] if nxt is None else 0.5 * (k[i] + k[nxt])
        if not confirm or not _stable_with_gain(*loop, probe):
            lower = (float(k[i]), float(w_rad_s[i]))
            break
    return upper, lower


def design_margins(design, observer=None) -> dict:
    """Both loops of a design: ``{"pfc-o": Margins, "state-feedback": Margins}``
    (the first only with an observer)."""
    out = {}
    if observer is not None:
        out["pfc-o"] = margins(design, observer)
    out["state-feedback"] = margins(design)
    return out
