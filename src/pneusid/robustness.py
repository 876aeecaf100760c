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
import warnings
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
        Factor the loop gain may be multiplied by before the loop goes
        unstable, at the -180° crossing nearest to unit gain (inf: none).
    gain_margin_db : float
        ``20 log10(gain_margin)``.
    phase_crossover_rad_s : float
        Frequency of that crossing (NaN: none).
    phase_margin_deg : float
        Phase margin at the gain crossover used by python-control (inf: |L| never 1).
    gain_crossover_rad_s : float
        Its frequency (NaN: none).
    delay_margin_samples : float
        Smallest extra input delay (samples of Ts, may be fractional) that
        destabilises the loop, over every gain crossover (inf: none).
    ms : float
        Sensitivity peak max |1 / (1 + L)| (inf if L passes through -1).
    ms_frequency_rad_s : float
        Where it occurs.
    stable : bool
        Whether the loop closed on the model is stable (margins of an unstable
        loop do not describe robustness).
    crossing_method : {"poly", "frd"} or None
        How python-control found the crossings of the gain and phase margins:
        "poly", the roots of the loop's polynomials (exact); "frd", its
        frequency-grid fallback, taken when those roots are ill-conditioned
        (a long horizon or an offset-free loop, of high order). None: not
        recorded (a gains file written before it was). The delay margin and
        Ms are this module's own, from the state space, either way.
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

    def as_dict(self) -> dict:
        """Plain dict; non-finite figures as None (JSON has no inf)."""
        out = {}
        for key, value in self.__dict__.items():
            if isinstance(value, float) and not math.isfinite(value):
                value = None
            out[key] = value
        return out

    def text(self) -> str:
        """One line for a terminal or a report, each figure rounded to what it means."""
        gm = "inf (no -180° crossing)" if not math.isfinite(self.gain_margin) else (
            f"{self.gain_margin:.3g} ({self.gain_margin_db:+.1f} dB)")
        pm = ("inf (|L| never 1)" if not math.isfinite(self.phase_margin_deg)
              else f"{self.phase_margin_deg:.1f}°")
        dm = ("inf" if not math.isfinite(self.delay_margin_samples)
              else f"{self.delay_margin_samples:.2f} samples")
        ms = "inf" if not math.isfinite(self.ms) else f"{self.ms:.3f}"
        grid = " (gain and phase crossings on python-control's frequency grid)" if self.crossing_method == "frd" else ""
        return f"gain margin {gm}, phase margin {pm}{grid}, delay margin {dm}, Ms {ms}"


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
    A, B, C, K, L, _ = _matrices(design, observer)
    dt = float(design.ts_s)
    if L is None:
        return control.ss(A, B[:, None], K[None, :], 0.0, dt)
    plant = control.ss(A, B[:, None], C[None, :], 0.0, dt)
    m = law.matrices(design, observer)
    compensator = control.ss(m.A - np.outer(m.B, m.K) - np.outer(m.Kob, m.C), m.Kob[:, None], m.K[None, :],
                             0.0, dt)
    return control.series(plant, compensator)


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

    def s_at(theta):  # |S| at one point per design
        return 1.0 / np.abs(1.0 + _loop_at(polys, np.exp(1j * theta)[:, None])[:, 0])

    s = 1.0 / np.abs(1.0 + _loop_at(polys, np.exp(1j * _THETA)))
    i = np.argmax(s, axis=1)
    lo = _THETA[np.maximum(i - 1, 0)]
    hi = _THETA[np.minimum(i + 1, _N_THETA - 1)]
    best_t, best_s = _THETA[i], s[np.arange(K.shape[0]), i]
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
    f = np.abs(_loop_at(polys, np.exp(1j * _THETA))) - 1.0  # (m, W)
    rows, cols = np.nonzero(np.sign(f[:, :-1]) * np.sign(f[:, 1:]) < 0)
    out = np.full(K.shape[0], np.inf)
    if rows.size == 0:
        return out
    lo, hi = _THETA[cols], _THETA[cols + 1]
    f_lo = f[rows, cols]
    sub = (polys[0],) + tuple(p[rows] if p.ndim > 1 else p for p in polys[1:])  # one row per crossing
    for _ in range(_REFINE_STEPS):  # bisection of every crossing at once
        mid = 0.5 * (lo + hi)
        f_mid = np.abs(_loop_at(sub, np.exp(1j * mid)[:, None])[:, 0]) - 1.0
        same = np.sign(f_mid) == np.sign(f_lo)
        lo, f_lo = np.where(same, mid, lo), np.where(same, f_mid, f_lo)
        hi = np.where(same, hi, mid)
    theta_c = 0.5 * (lo + hi)
    phase_deg = np.angle(_loop_at(sub, np.exp(1j * theta_c)[:, None])[:, 0], deg=True)
    lag = np.deg2rad(np.mod(np.remainder(phase_deg, 360.0) - 180.0, 360.0))
    np.minimum.at(out, rows, lag / theta_c)
    return out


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

    Examples
    --------
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer, PAPER_OBSERVER_POLES
    >>> d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    >>> m = margins(d, design_observer(d.A, d.C, PAPER_OBSERVER_POLES))
    >>> m.loop, m.stable, m.ms > 1
    ('pfc-o', True, True)
    """
    A, B, C, K, L, dist = _matrices(design, observer)
    ts = float(design.ts_s)
    sys = loop_transfer(design, observer)
    gm_all, pm_all, w180, wc, crossing_method = _control_margins(sys)
    gm_all, pm_all = np.atleast_1d(gm_all).astype(float), np.atleast_1d(pm_all).astype(float)
    w180, wc = np.atleast_1d(w180).astype(float), np.atleast_1d(wc).astype(float)
    # python-control 0.10.2 misses a -180 deg crossing lying exactly on an end of the
    # unit circle's upper half (z = -1, the Nyquist frequency, where a real system's
    # response is real; e.g. k b / (z - a) with a > -1), so both ends are added here.
    for w_end, z_end in ((math.pi / ts, -1.0), (0.0, 1.0)):
        # warn_infinite=False: a loop with an integrator (an integrating model, the
        # disturbance estimate) is infinite at z = 1, which the isfinite test skips
        val = complex(np.squeeze(sys(z_end, warn_infinite=False)))
        if np.isfinite(val) and val.real < 0 and not np.any(np.isclose(w180, w_end, rtol=1e-9, atol=1e-9)):
            gm_all = np.append(gm_all, 1.0 / abs(val.real))
            w180 = np.append(w180, w_end)
    finite = np.isfinite(gm_all) & (gm_all > 0)
    if finite.any():
        j = int(np.argmin(np.where(finite, np.abs(np.log(np.where(finite, gm_all, 1.0))), np.inf)))
        gm, w_gm = float(gm_all[j]), float(w180[j])
    else:
        gm, w_gm = math.inf, math.nan
    if pm_all.size:
        j = int(np.argmin(np.abs(pm_all)))
        pm, w_pm = float(pm_all[j]), float(wc[j])
    else:
        pm, w_pm = math.inf, math.nan
    dm = float(delay_margin(A, B, C, K[None, :], L, ts_s=ts, disturbance=dist)[0])
    ms, w_ms = sensitivity_peak(A, B, C, K[None, :], L, ts_s=ts, disturbance=dist)
    poles = closed_loop_poles(A, B, K)
    stable = bool(np.all(np.abs(poles) < 1.0))
    if L is not None:
        m = law.matrices(design, observer)
        stable = stable and bool(np.all(np.abs(np.linalg.eigvals(m.A - np.outer(L, m.C))) < 1.0))
    return Margins(
        loop="pfc-o" if L is not None else "state-feedback",
        gain_margin=gm, gain_margin_db=20 * math.log10(gm) if math.isfinite(gm) else math.inf,
        phase_crossover_rad_s=w_gm, phase_margin_deg=pm, gain_crossover_rad_s=w_pm,
        delay_margin_samples=dm, ms=float(ms[0]), ms_frequency_rad_s=float(w_ms[0]), stable=stable,
        crossing_method=crossing_method,
    )


# What python-control says when its polynomial method would be inaccurate and it uses the grid.
_FRD_FALLBACK = "Falling back to 'frd' method"


def _control_margins(sys):
    """python-control's margins of `sys` (every crossing) and the method it used.

    ``stability_margins(method="best")`` takes the polynomial roots, or -- for a
    loop of high order, whose polynomials are ill-conditioned -- falls back to
    its frequency grid, saying so with a UserWarning; converting the loop to a
    transfer function, SciPy warns of the near-zero leading numerator
    coefficients (BadCoefficients) on the way. Both are recorded here as the
    method of the result (:attr:`Margins.crossing_method`) instead of reaching
    a user of ``pneusid design`` as a traceback-like line from deep inside the
    libraries; any other warning passes on unchanged.
    """
    from scipy.signal import BadCoefficients

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gm_all, pm_all, _, w180, wc, _ = control.stability_margins(sys, returnall=True)
    fallback = False
    for w in caught:
        if issubclass(w.category, UserWarning) and _FRD_FALLBACK in str(w.message):
            fallback = True
        elif not issubclass(w.category, BadCoefficients):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return gm_all, pm_all, w180, wc, "frd" if fallback else "poly"


def design_margins(design, observer=None) -> dict:
    """Both loops of a design: ``{"pfc-o": Margins, "state-feedback": Margins}``
    (the first only with an observer)."""
    out = {}
    if observer is not None:
        out["pfc-o"] = margins(design, observer)
    out["state-feedback"] = margins(design)
    return out
