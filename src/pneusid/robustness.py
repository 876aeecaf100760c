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

# Frequency grid of sensitivity_peak: points over (0, π] in θ = ω Ts, then a
# golden-section refinement around each design's largest sample.
_N_THETA = 1024
_REFINE_STEPS = 40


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
        refined by bisection with the gain margins confirmed by closed-loop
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


def _monic_poly(roots: np.ndarray) -> np.ndarray:
    """Coefficients (highest power first) of prod (z - r), batched over the leading axes."""
    c = np.ones(roots.shape[:-1] + (1,), dtype=complex)
    for k in range(roots.shape[-1]):
        r = roots[..., k:k + 1]
        c = np.concatenate([c, np.zeros_like(c[..., :1])], axis=-1) - np.concatenate(
            [np.zeros_like(c[..., :1]), c * r], axis=-1)
    return c


def _polyval(c: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Horner's rule: coefficient rows c (..., d+1) at z, broadcast against c[..., 0:1]
    (z of shape (W,) for all rows, or (m, 1) for one point per row)."""
    out = c[..., :1] + 0 * z
    for j in range(1, c.shape[-1]):
        out = out * z + c[..., j:j + 1]
    return out


def _char(X: np.ndarray) -> np.ndarray:
    """det(zI - X) as coefficients, batched over leading axes of X."""
    return _monic_poly(np.linalg.eigvals(X).astype(complex))


def _loop_polynomials(A, B, C, K, L, disturbance=False):
    """The characteristic polynomials that give L(z) of every design (rows of K, and of
    Kob = L when 2-D), computed once.

    Written with characteristic polynomials so that all designs and all
    frequencies are one array operation. By the matrix determinant lemma
    1 + q (zI - X)^-1 p = det(zI - X + p q) / det(zI - X), so the state-feedback
    loop is K (zI - A)^-1 B = det(zI - (A - B K)) / det(zI - A) - 1; for the PFC-O
    loop F = det(zI - (M - Kob K)) / det(zI - M) - 1 with M = A - B K - Kob C,
    G = det(zI - (A - B C)) / det(zI - A) - 1, and L = F G. With `disturbance`
    the compensator's A, B, C, K are the augmented ones of :func:`pneusid.law.augment`
    (K_a = [K, 1], Kob of n + 1 entries); G stays the plant's.
    """
    m = K.shape[0]
    pa = _char(A)
    if L is None:
        return ("state-feedback", pa, _char(A[None] - B[None, :, None] * K[:, None, :]))
    Ac, Bc, Cc = law.augment(A, B, C) if disturbance else (A, B, C)
    Kc = np.hstack([K, np.ones((m, 1))]) if disturbance else K
    Lm = np.broadcast_to(L, (m, L.shape[-1])) if L.ndim == 1 else L
    M = Ac[None] - Bc[None, :, None] * Kc[:, None, :] - Lm[:, :, None] * Cc[None, None, :]
    return ("pfc-o", pa, _char(A - np.outer(B, C)), _char(M), _char(M - Lm[:, :, None] * Kc[:, None, :]))


def _loop_at(polys, z):
    """L(z) from :func:`_loop_polynomials`, at z (see :func:`_polyval`)."""
    if polys[0] == "state-feedback":
        _, pa, pc = polys
        return _polyval(pc, z) / _polyval(pa, z) - 1.0
    _, pa, pg, p0, p1 = polys
    g = _polyval(pg, z) / _polyval(pa, z) - 1.0
    return (_polyval(p1, z) / _polyval(p0, z) - 1.0) * g


def _on_grid(c: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Coefficient rows c (..., d+1) at z = e^{jθ} for every θ of a grid (W,).

    The coefficients are those of characteristic polynomials of real matrices, so
    real (their imaginary parts are eigenvalue round-off): p(e^{jθ}) = Σ c_k cos kθ
    + j Σ c_k sin kθ is one real matrix product with a table of cos and sin, where
    Horner's rule makes 2d complex temporaries of the size (m, W).
    """
    d = c.shape[-1] - 1
    k_theta = np.arange(d, -1, -1)[:, None] * theta[None, :]
    out = np.real(c) @ np.hstack([np.cos(k_theta), np.sin(k_theta)])
    return out[..., :theta.size] + 1j * out[..., theta.size:]


def _loop_on_grid(polys, theta: np.ndarray) -> np.ndarray:
    """L(e^{jθ}) of every design on the grid θ (W,): shape (m, W) (see :func:`_loop_at`)."""
    if polys[0] == "state-feedback":
        _, pa, pc = polys
        return _on_grid(pc, theta) / _on_grid(pa, theta) - 1.0
    _, pa, pg, p0, p1 = polys
    g = _on_grid(pg, theta) / _on_grid(pa, theta) - 1.0
    return (_on_grid(p1, theta) / _on_grid(p0, theta) - 1.0) * g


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


_THETA = np.linspace(np.pi / _N_THETA, np.pi, _N_THETA)
# The finer grid of one design's margins (:func:`margins`), where the cost of 8 times the
# points is nothing: two crossings closer than one of its steps would be taken for none.
_THETA_FINE = np.linspace(np.pi / (8 * _N_THETA), np.pi, 8 * _N_THETA)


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
    |S| is evaluated on 1024 points of θ = ωTs in (0, π], then the largest
    sample of each design is refined by golden-section search between its
    neighbours; a design whose closed loop is unstable still gets a number
    (its Ms says nothing of robustness: check stability first).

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
    polys = _loop_polynomials(A, B, C, K, L, disturbance)
    return _peak(polys, _loop_on_grid(polys, _THETA), ts)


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
    Where |L| >= 1 at the Nyquist frequency a whole-sample delay may destabilise the
    loop before the crossovers say (:func:`margins` checks those by eigenvalues).
    The crossovers are the sign changes of |L| - 1 on the 1024-point grid of
    :func:`sensitivity_peak`, each refined by bisection; two crossovers closer
    together than one grid step (π/1024 rad per sample) would be missed.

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
    polys = _loop_polynomials(A, B, C, K, L, disturbance)
    return _delay_margin(polys, _loop_on_grid(polys, _THETA))


def _peak(polys, Lw: np.ndarray, ts: float):
    """Ms and its frequency of every design from L on the grid :data:`_THETA` (`Lw`, (m, W)),
    refined per design (the body of :func:`sensitivity_peak`)."""
    def s_at(theta):  # |S| at one point per design
        return 1.0 / np.abs(1.0 + _loop_at(polys, np.exp(1j * theta)[:, None])[:, 0])

    s = 1.0 / np.abs(1.0 + Lw)
    i = np.argmax(s, axis=1)
    lo = _THETA[np.maximum(i - 1, 0)]
    hi = _THETA[np.minimum(i + 1, _N_THETA - 1)]
    best_t, best_s = _THETA[i], s[np.arange(s.shape[0]), i]
    # Golden-section search by hand: scipy.optimize.minimize_scalar refines one function
    # of one variable at a time; this refines the peak of every design at once.
    g = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(_REFINE_STEPS):
        t1, t2 = hi - g * (hi - lo), lo + g * (hi - lo)
        s1, s2 = s_at(t1), s_at(t2)
        left = s1 > s2
        hi = np.where(left, t2, hi)
        lo = np.where(left, lo, t1)
        for t, sv in ((t1, s1), (t2, s2)):
            better = sv > best_s
            best_s = np.where(better, sv, best_s)
            best_t = np.where(better, t, best_t)
    return best_s, best_t / ts


def _delay_margin(polys, Lw: np.ndarray) -> np.ndarray:
    """The delay margin (samples) of every design from L on the grid :data:`_THETA`
    (`Lw`, (m, W)), crossovers refined per design (the body of :func:`delay_margin`)."""
    rows, theta_c, L_c = _gain_crossovers(polys, _THETA, Lw)
    out = np.full(Lw.shape[0], np.inf)
    np.minimum.at(out, rows, _lag_rad(L_c) / theta_c)
    return out


def loop_robustness(A, B, C, K, Kob=None, *, ts_s: float, disturbance: bool = False
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ms, its frequency and the delay margin of many designs, from one frequency sweep.

    The same figures as :func:`sensitivity_peak` and :func:`delay_margin`, bit for
    bit, for half the work: the loop polynomials and L on the common grid are
    computed once for both (the tuning grid's gate, :func:`pneusid.tuning.tune_grid`).

    Parameters
    ----------
    A, B, C, K, Kob, ts_s, disturbance
        As :func:`sensitivity_peak`.

    Returns
    -------
    ms : ndarray, shape (m,)
    omega_rad_s : ndarray, shape (m,)
        Where Ms occurs.
    delay_margin_samples : ndarray, shape (m,)

    Raises
    ------
    ParameterError
        As :func:`sensitivity_peak`.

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
    polys = _loop_polynomials(A, B, C, K, L, disturbance)
    Lw = _loop_on_grid(polys, _THETA)
    ms, w = _peak(polys, Lw, ts)
    return ms, w, _delay_margin(polys, Lw)


def _loop_matrices(design, observer=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A state space (A_L, b_L, c_L) of L(z) = c_L (zI - A_L)^-1 b_L (module docstring).

    State feedback: (A, B, K). PFC-O: the plant's state x and the compensator's
    x̂ (augmented with d̂ for a disturbance observer), fed by the plant input u,

        A_L = [[A, 0], [Kob C, A_c - B_c K_c - Kob C_c]],  b_L = [B; 0],  c_L = [0, K_c],

    a realisation that is not reduced, so A_L - b_L c_L is the closed loop with
    every mode of the real one (:func:`pneusid.controllers.closed_loop_matrices`),
    and A_L - k b_L c_L the closed loop with the loop gain scaled by k.
    """
    A, B, C, K, L, _ = _matrices(design, observer)
    if L is None:
        return A, B, K
    m = law.matrices(design, observer)
    n, N = B.size, m.B.size
    A_L = np.block([[A, np.zeros((n, N))],
                    [np.outer(L, C), m.A - np.outer(m.B, m.K) - np.outer(L, m.C)]])
    return A_L, np.concatenate([B, np.zeros(N)]), np.concatenate([np.zeros(n), m.K])


def _stable_with_gain(A_L: np.ndarray, b_L: np.ndarray, c_L: np.ndarray, k: float) -> bool:
    """Whether the closed loop with the loop gain scaled by k has every pole inside the unit circle."""
    return bool(np.max(np.abs(np.linalg.eigvals(A_L - k * np.outer(b_L, c_L)))) < 1.0)


def _sign_changes(values: np.ndarray, evaluate, theta: np.ndarray):
    """Every sign change of `values` (m, W) along the grid `theta`, refined by bisection.

    `evaluate(rows, t)` gives the function at one point t[i] for design rows[i].
    Returns (rows, theta) of the roots, all designs at once.
    """
    rows, cols = np.nonzero(np.sign(values[:, :-1]) * np.sign(values[:, 1:]) < 0)
    lo, hi = theta[cols], theta[cols + 1]
    f_lo = values[rows, cols]
    for _ in range(_REFINE_STEPS):  # bisection of every root at once
        mid = 0.5 * (lo + hi)
        f_mid = evaluate(rows, mid)
        same = np.sign(f_mid) == np.sign(f_lo)
        lo, f_lo = np.where(same, mid, lo), np.where(same, f_mid, f_lo)
        hi = np.where(same, hi, mid)
    return rows, 0.5 * (lo + hi)


def _rows_of(polys, rows):
    """The polynomials of :func:`_loop_polynomials` of the designs `rows`, one per row."""
    return (polys[0],) + tuple(p[rows] if p.ndim > 1 else p for p in polys[1:])


def _gain_crossovers(polys, theta: np.ndarray, Lw: np.ndarray):
    """Rows, θ and L of every gain crossover |L(e^{jθ})| = 1 on the grid, refined."""
    def at(rows, t):
        return _loop_at(_rows_of(polys, rows), np.exp(1j * t)[:, None])[:, 0]
    rows, theta_c = _sign_changes(np.abs(Lw) - 1.0, lambda r, t: np.abs(at(r, t)) - 1.0, theta)
    return rows, theta_c, at(rows, theta_c)


def _lag_rad(L_c: np.ndarray) -> np.ndarray:
    """Clockwise angle (rad, in [0, 2π)) that turns L onto -1: the delay e^{-jθd} turns
    L clockwise, so an extra delay of lag/θ samples puts that point of L on -1."""
    return np.mod(np.angle(L_c) - np.pi, 2.0 * np.pi)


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
    polys = _loop_polynomials(A, B, C, K[None, :], L, dist)
    theta = _THETA_FINE
    Lw = _loop_on_grid(polys, theta)  # (1, W)

    # gain crossovers: the phase margin is the angle from L to -1 at each, the delay
    # margin the delay that turns the first of them onto -1
    _, theta_c, L_c = _gain_crossovers(polys, theta, Lw)
    pm_each = 180.0 - np.abs(np.angle(L_c, deg=True))
    gain_crossovers = tuple((float(t / ts), float(p)) for t, p in zip(theta_c, pm_each))
    if theta_c.size:
        j = int(np.argmin(pm_each))
        pm, w_pm = float(pm_each[j]), float(theta_c[j] / ts)
        dm = float(np.min(_lag_rad(L_c) / theta_c))
    else:
        pm, w_pm, dm = math.inf, math.nan, math.inf

    # phase crossovers: Im L = 0 with Re L < 0, and both ends of the circle where L is real
    def imag_at(rows, t):
        return _loop_at(_rows_of(polys, rows), np.exp(1j * t)[:, None])[:, 0].imag
    _, theta_p = _sign_changes(Lw.imag, imag_at, theta)
    L_p = _loop_at(polys, np.exp(1j * theta_p)[None, :])[0] if theta_p.size else np.zeros(0, complex)
    # a sign change of Im L through a pole is no crossing: L is real at a true one
    real = np.abs(L_p.imag) <= 1e-6 * np.abs(L_p)
    theta_p, L_p = theta_p[real], L_p[real].real
    loop = _loop_matrices(design, observer)
    open_poles = np.linalg.eigvals(loop[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        ends = _loop_at(polys, np.array([1.0 + 0j, -1.0 + 0j]))[0].real  # z = 1 (ω = 0), z = -1
    for t_end, z_end, value in zip((0.0, math.pi), (1.0, -1.0), ends):
        # L is infinite at an open-loop pole on the circle (an integrator at z = 1), which
        # the polynomials from computed eigenvalues only approach: that end is no crossing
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
    if stable and math.isfinite(dm) and abs(_loop_at(polys, np.array([-1.0 + 0j]))[0, 0]) >= 1.0:
        # |L| >= 1 at the Nyquist frequency: the turn e^{-jθd} of a fractional delay d is no
        # discrete system there (e^{-jπd} is not real), so the crossover argument no longer
        # bounds whole-sample delays; the first whole number of samples that destabilises the
        # closed loop (eigenvalues) caps the margin
        dm = min(dm, _first_destabilising_delay(loop, math.ceil(dm)))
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


def _first_destabilising_delay(loop, up_to: int) -> float:
    """The least whole number of samples d <= up_to of extra input delay z^-d with which the
    closed loop of `loop` (A_L, b_L, c_L) is unstable, as a float (inf: none)."""
    A_L, b_L, c_L = loop
    n = A_L.shape[0]
    for d in range(1, up_to + 1):
        # the delay line of d samples in front of the plant input: u_L(k) = w(k - d)
        N = n + d
        M = np.zeros((N, N))
        M[:n, :n] = A_L
        M[:n, n + d - 1] = b_L
        M[n, :n] = -c_L  # negative feedback into the line
        M[n + 1:, n:n + d - 1] = np.eye(d - 1)
        if np.max(np.abs(np.linalg.eigvals(M))) >= 1.0:
            return float(d)
    return math.inf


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
