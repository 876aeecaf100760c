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
For the PFC with the state measured (no observer) the loop at the plant input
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

__all__ = [
    "LOOPS",
    "MS_GUIDELINE",
    "Margins",
    "loop_transfer",
    "margins",
    "sensitivity_peak",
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
        return f"gain margin {gm}, phase margin {pm}, delay margin {dm}, Ms {ms}"


def _matrices(design, observer=None):
    A = np.asarray(design.A, dtype=float)
    B = np.asarray(design.B, dtype=float).reshape(-1)
    C = np.asarray(design.C, dtype=float).reshape(-1)
    K = np.asarray(design.K, dtype=float).reshape(-1)
    L = None if observer is None else np.asarray(observer.Kob, dtype=float).reshape(-1)
    return A, B, C, K, L


def loop_transfer(design, observer=None) -> control.StateSpace:
    """L(z) broken at the plant input (module docstring), as a python-control system.

    Parameters
    ----------
    design : pneusid.pfc.PfcDesign
    observer : pneusid.observer.ObserverDesign or None
        With it, L = F G with the PFC-O compensator F; without, the
        state-feedback loop K (zI - A)^-1 B.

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
    A, B, C, K, L = _matrices(design, observer)
    dt = float(design.ts_s)
    if L is None:
        return control.ss(A, B[:, None], K[None, :], 0.0, dt)
    plant = control.ss(A, B[:, None], C[None, :], 0.0, dt)
    compensator = control.ss(A - np.outer(B, K) - np.outer(L, C), L[:, None], K[None, :], 0.0, dt)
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


def _sensitivity(A, B, C, K, L, z):
    """|S(z)| for every design (rows of K, and of L when 2-D) at z (see :func:`_polyval`).

    Written with characteristic polynomials so that all designs and all
    frequencies are one array operation. By the matrix determinant lemma
    1 + q (zI - X)^-1 p = det(zI - X + p q) / det(zI - X), so for the
    state-feedback loop S = det(zI - A) / det(zI - (A - B K)); for the PFC-O
    loop F = det(zI - (M - Kob K)) / det(zI - M) - 1 with M = A - B K - Kob C,
    G = det(zI - (A - B C)) / det(zI - A) - 1, and S = 1 / (1 + F G).
    """
    m = K.shape[0]
    pa = _polyval(_char(A), z)
    if L is None:
        return np.abs(pa) / np.abs(_polyval(_char(A[None] - B[None, :, None] * K[:, None, :]), z))
    Lm = np.broadcast_to(L, (m, L.shape[-1])) if L.ndim == 1 else L
    M = A[None] - B[None, :, None] * K[:, None, :] - Lm[:, :, None] * C[None, None, :]
    p0 = _polyval(_char(M), z)
    p1 = _polyval(_char(M - Lm[:, :, None] * K[:, None, :]), z)
    g = _polyval(_char(A - np.outer(B, C)), z) / pa - 1.0
    return 1.0 / np.abs(1.0 + (p1 / p0 - 1.0) * g)


def sensitivity_peak(A, B, C, K, Kob=None, *, ts_s: float) -> tuple[np.ndarray, np.ndarray]:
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
    A = v.matrix(A, "A", square=True)
    n = A.shape[0]
    B = v.vector(B, "B", size=n)
    C = v.vector(C, "C", size=n)
    K = v.matrix(np.atleast_2d(v.array(K, "K")), "K", cols=n)
    L = None if Kob is None else v.array(Kob, "Kob")
    ts = v.positive(ts_s, "ts_s")
    theta = np.linspace(np.pi / _N_THETA, np.pi, _N_THETA)
    s = _sensitivity(A, B, C, K, L, np.exp(1j * theta))
    i = np.argmax(s, axis=1)
    lo = theta[np.maximum(i - 1, 0)]
    hi = theta[np.minimum(i + 1, _N_THETA - 1)]
    best_t, best_s = theta[i], s[np.arange(K.shape[0]), i]
    # Golden-section search by hand: scipy.optimize.minimize_scalar refines one function
    # of one variable at a time; this refines the peak of every design at once.
    g = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(_REFINE_STEPS):
        t1, t2 = hi - g * (hi - lo), lo + g * (hi - lo)
        s1 = _sensitivity(A, B, C, K, L, np.exp(1j * t1)[:, None])[:, 0]
        s2 = _sensitivity(A, B, C, K, L, np.exp(1j * t2)[:, None])[:, 0]
        left = s1 > s2
        hi = np.where(left, t2, hi)
        lo = np.where(left, lo, t1)
        for t, sv in ((t1, s1), (t2, s2)):
            better = sv > best_s
            best_s = np.where(better, sv, best_s)
            best_t = np.where(better, t, best_t)
    return best_s, best_t / ts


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
    >>> from pneusid.modelfile import PAPER_EQ1
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer, PAPER_OBSERVER_POLES
    >>> d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    >>> m = margins(d, design_observer(d.A, d.C, PAPER_OBSERVER_POLES))
    >>> m.loop, m.stable, m.ms > 1
    ('pfc-o', True, True)
    """
    from pneusid.pfc import closed_loop_poles

    A, B, C, K, L = _matrices(design, observer)
    ts = float(design.ts_s)
    sys = loop_transfer(design, observer)
    gm_all, pm_all, _, w180, wc, _ = control.stability_margins(sys, returnall=True)
    gm_all, pm_all = np.atleast_1d(gm_all).astype(float), np.atleast_1d(pm_all).astype(float)
    w180, wc = np.atleast_1d(w180).astype(float), np.atleast_1d(wc).astype(float)
    # python-control 0.10.2 misses a -180 deg crossing lying exactly on an end of the
    # unit circle's upper half (z = -1, the Nyquist frequency, where a real system's
    # response is real; e.g. k b / (z - a) with a > -1), so both ends are added here.
    for w_end, z_end in ((math.pi / ts, -1.0), (0.0, 1.0)):
        val = complex(np.squeeze(sys(z_end)))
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
        with np.errstate(divide="ignore", invalid="ignore"):
            delays = np.deg2rad(np.mod(pm_all, 360.0)) / (wc * ts)
        delays = delays[np.isfinite(delays) & (wc > 0)]
        dm = float(delays.min()) if delays.size else math.inf
    else:
        pm, w_pm, dm = math.inf, math.nan, math.inf
    ms, w_ms = sensitivity_peak(A, B, C, K[None, :], L, ts_s=ts)
    poles = closed_loop_poles(A, B, K)
    stable = bool(np.all(np.abs(poles) < 1.0))
    if L is not None:
        stable = stable and bool(np.all(np.abs(np.linalg.eigvals(A - np.outer(L, C))) < 1.0))
    return Margins(
        loop="pfc-o" if L is not None else "state-feedback",
        gain_margin=gm, gain_margin_db=20 * math.log10(gm) if math.isfinite(gm) else math.inf,
        phase_crossover_rad_s=w_gm, phase_margin_deg=pm, gain_crossover_rad_s=w_pm,
        delay_margin_samples=dm, ms=float(ms[0]), ms_frequency_rad_s=float(w_ms[0]), stable=stable,
    )


def design_margins(design, observer=None) -> dict:
    """Both loops of a design: ``{"pfc-o": Margins, "state-feedback": Margins}``
    (the first only with an observer)."""
    out = {}
    if observer is not None:
        out["pfc-o"] = margins(design, observer)
    out["state-feedback"] = margins(design)
    return out
