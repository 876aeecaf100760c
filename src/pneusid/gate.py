"""The design gate: is a PFC(-O) design fit to run on the rig?

:func:`check_design` closes the loop of a design (:mod:`pneusid.pfc`), with its
observer (:mod:`pneusid.observer`) when given, over the design's own model and
says "safe" or "unsafe" (:class:`DesignVerdict`) with one reason per failed check:
an unstable loop, a dominant pole far from λ, a ringing pole (:func:`ringing`, the
one definition the tuning rules use too), too small a delay margin
(:mod:`pneusid.robustness`), or a model that identification rejected. An unsafe
design is refused by ``pneusid design`` and :func:`pneusid.gains.write_gains` unless
forced.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pneusid import _validate as v
from pneusid.law import closed_loop_matrices
from pneusid.pfc import PfcDesign
from pneusid.poles import by_decreasing_modulus, closed_loop_poles
from pneusid.robustness import delay_margin

__all__ = [
    "DEFAULT_LAM_TOLERANCE",
    "DEFAULT_MAX_RINGING_MODULUS",
    "DEFAULT_MIN_DELAY_MARGIN_SAMPLES",
    "VERDICTS",
    "DesignVerdict",
    "ringing",
    "check_design",
]

#: How far the dominant closed-loop pole may lie from λ for the design to have
#: the dynamics λ asks for (the gate of :func:`check_design`): one step of the
#: paper's λ search, which moves λ in 0.05 increments (section 4.1) -- a
#: dominant pole further off than that is the dynamics of another λ.
DEFAULT_LAM_TOLERANCE = 0.05

#: A closed-loop pole of negative real part, or a complex one, with a modulus
#: above this makes the command alternate sign or oscillate from sample to
#: sample ("ringing", Åström & Wittenmark, *Computer-Controlled Systems*, on
#: poles on the negative real axis); the gate of :func:`check_design` and the
#: "paper" rule of :func:`pneusid.tuning.select` refuse such designs.
DEFAULT_MAX_RINGING_MODULUS = 0.5

#: Smallest delay margin (samples of Ts) of the loop at the plant input that the
#: gate accepts (:func:`pneusid.robustness.delay_margin`): the rig's valves alone
#: lag ~2 ms (0.2 Ts, ``valve_open_time_constant_ms`` of the shipped twin) and a
#: DAQ adds latency, so a loop that half a sample of extra delay destabilises
#: cannot be trusted on the real rig.
DEFAULT_MIN_DELAY_MARGIN_SAMPLES = 0.5

#: What :func:`check_design` says of a design.
VERDICTS = ("safe", "unsafe")

# A pole counts as complex (oscillating) when its angle is more than this,
# rad: round-off leaves ~1e-9 j on a real double pole.
_COMPLEX_ANGLE_RAD = 1e-6


@dataclass(frozen=True)
class DesignVerdict:
    """What the design gate (:func:`check_design`) says of one PFC(-O) design.

    Attributes
    ----------
    status : {"safe", "unsafe"}
        "unsafe" when any check fails; such a design is refused by
        ``pneusid design`` and :func:`pneusid.gains.write_gains` unless forced,
        and a forced one never reaches a target without a second force
        (:meth:`pneusid.gains.Gains.controller`, :func:`pneusid.codegen.c_header`).
    reasons : tuple of str
        One sentence per failed check, naming the pole; empty when safe.
    checks : dict
        The figures and the limits each check used (JSON-ready): the
        closed-loop poles, whether each loop is stable, the dominant pole and
        its distance to λ, the ringing poles, the tolerances, and the model
        verdict that was taken into account.
    """

    status: str
    reasons: tuple
    checks: dict

    @property
    def safe(self) -> bool:
        """True when every check passed."""
        return self.status == "safe"


def ringing(poles, max_modulus: float = DEFAULT_MAX_RINGING_MODULUS) -> np.ndarray:
    """Which poles ring: negative real part, or complex, with modulus above `max_modulus`.

    The one definition of ringing of the package (the design gate and the
    tuning rules both use it). Vectorised over any shape of `poles`.

    Parameters
    ----------
    poles : array_like of complex
    max_modulus : float
        See :data:`DEFAULT_MAX_RINGING_MODULUS`.

    Returns
    -------
    ndarray of bool, the shape of `poles`
        NaN poles (a design without a law) do not ring.

    Examples
    --------
    >>> ringing([-0.73, 0.95, 0.4 + 0.6j, -0.2]).tolist()
    [True, False, True, False]
    """
    p = np.asarray(poles, dtype=complex)
    oscillates = (p.real < 0) | (np.abs(np.angle(p)) > _COMPLEX_ANGLE_RAD)
    with np.errstate(invalid="ignore"):
        return oscillates & (np.abs(p) > float(max_modulus))


def _pole_text(p) -> str:
    p = complex(p)
    return f"{p.real:.4g}" if abs(p.imag) < 1e-12 else f"{p.real:.4g}{p.imag:+.4g}j"


def check_design(
    design: PfcDesign,
    observer=None,
    *,
    lam_tolerance: float = DEFAULT_LAM_TOLERANCE,
    max_ringing_modulus: float = DEFAULT_MAX_RINGING_MODULUS,
    min_delay_margin_samples: float = DEFAULT_MIN_DELAY_MARGIN_SAMPLES,
    model_verdict: str | None = None,
    model_reasons=(),
) -> DesignVerdict:
    """The design gate: is this design fit to run on the rig?

    Checks, each on the loop closed over the design's own model (eq. 2):

    1. **plant + PFC** stable: every pole of eig(A - B K) (eq. 16) inside the
       unit circle;
    2. **plant + PFC + observer** stable: every eigenvalue of the augmented
       matrix [[A, -B K], [Kob C, A - B K - Kob C]] of plant state and
       estimate (:func:`pneusid.law.closed_loop_matrices`) inside the
       unit circle (by separation these are eig(A - B K) and eig(A - Kob C);
       computed from the augmented matrix, not assumed); with a disturbance
       observer (offset-free PFC-O) the estimate is [x̂; d̂] and the matrices
       those of :func:`pneusid.law.matrices`, the loop of
       :func:`pneusid.law.closed_loop_matrices`;
    3. the **dominant pole** of eig(A - B K) within `lam_tolerance` of λ (the
       reference trajectory of eq. 7 is the dynamics of a pole at λ);
    4. no **ringing** pole (:func:`ringing`) in the closed loop (with the
       observer when given);
    5. **robust** to delay: the loop broken at the plant input (PFC-O compensator
       with the observer, else the state-feedback loop) tolerates at least
       `min_delay_margin_samples` of extra input delay
       (:func:`pneusid.robustness.delay_margin`);
    6. the model it was designed on was not rejected by identification
       (`model_verdict` "reject").

    Parameters
    ----------
    design : PfcDesign
    observer : pneusid.observer.ObserverDesign or None
        With an observer, check 2 runs and check 4 covers the observer poles.
    lam_tolerance : float, keyword-only
        Largest |dominant pole - λ| accepted (default
        :data:`DEFAULT_LAM_TOLERANCE`).
    max_ringing_modulus : float, keyword-only
        See :func:`ringing` (default :data:`DEFAULT_MAX_RINGING_MODULUS`).
    min_delay_margin_samples : float, keyword-only
        Smallest delay margin accepted, samples (default
        :data:`DEFAULT_MIN_DELAY_MARGIN_SAMPLES`); 0 switches the check off.
    model_verdict : {"accept", "caution", "reject"} or None, keyword-only
        The identification verdict of the model (``read_model(path).verdict``);
        None: unknown.
    model_reasons : sequence of str, keyword-only
        Its reasons, quoted in the refusal.

    Returns
    -------
    DesignVerdict

    Examples
    --------
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> from pneusid.pfc import design_pfc
    >>> check_design(design_pfc(PAPER_EQ1, lam=0.95, n1=2)).status
    'safe'
    >>> v = check_design(design_pfc(PAPER_EQ1, lam=0.95, n1=1))
    >>> v.status, v.reasons[0][:60]
    ('unsafe', 'rings: closed-loop pole -0.7323 (|p| = 0.7323 > max_ringing_')
    """
    v.instance(design, "design", PfcDesign)
    min_dm = v.real(min_delay_margin_samples, "min_delay_margin_samples", minimum=0.0)
    tol = v.positive(lam_tolerance, "lam_tolerance")
    max_ring = v.real(max_ringing_modulus, "max_ringing_modulus", minimum=0.0, maximum=1.0)
    if model_verdict is not None:
        model_verdict = v.choice(model_verdict, "model_verdict", ("accept", "caution", "reject", "unknown"))
    reasons = []
    pfc_poles = by_decreasing_modulus(closed_loop_poles(design.A, design.B, design.K))
    pfc_stable = bool(np.all(np.abs(pfc_poles) < 1.0))
    if not pfc_stable:
        out = [p for p in pfc_poles if abs(p) >= 1.0]
        reasons.append(
            "unstable: the closed loop plant + PFC has the pole(s) "
            + ", ".join(f"{_pole_text(p)} (|p| = {abs(p):.4g} >= 1)" for p in out)
            + " of eig(A - B K), outside the unit circle"
        )
    loop_poles = pfc_poles
    pfc_o_stable = None
    if observer is not None:
        Acl, _, _ = closed_loop_matrices(design, observer)
        loop_poles = by_decreasing_modulus(np.linalg.eigvals(Acl).astype(complex))
        pfc_o_stable = bool(np.all(np.abs(loop_poles) < 1.0))
        if not pfc_o_stable and pfc_stable:
            out = [p for p in loop_poles if abs(p) >= 1.0]
            reasons.append(
                "unstable: the closed loop plant + PFC + observer has the pole(s) "
                + ", ".join(f"{_pole_text(p)} (|p| = {abs(p):.4g} >= 1)" for p in out)
                + " outside the unit circle"
            )
    dominant = complex(pfc_poles[0])
    distance = abs(dominant - design.lam)
    if distance > tol:
        reasons.append(
            f"off target: the dominant closed-loop pole {_pole_text(dominant)} lies {distance:.4g} from "
            f"lambda = {design.lam:g} (tolerance {tol:g}), so the loop does not have the dynamics lambda asks for"
        )
    rings = [p for p in loop_poles if ringing(p, max_ring) and abs(p) < 1.0]
    if rings:
        reasons.append(
            "rings: closed-loop pole "
            + ", ".join(f"{_pole_text(p)} (|p| = {abs(p):.4g} > max_ringing_modulus = {max_ring:g})" for p in rings)
            + " has a negative real part or is complex, so the command alternates sign from sample to sample"
        )
    dm = float(delay_margin(design.A, design.B, design.C, design.K[None, :],
                            None if observer is None else observer.Kob, ts_s=design.ts_s,
                            disturbance=bool(getattr(observer, "disturbance", False)))[0])
    if pfc_stable and (pfc_o_stable is not False) and dm < min_dm:
        loop = "PFC-O loop" if observer is not None else "state-feedback loop"
        reasons.append(
            f"fragile: the {loop} at the plant input goes unstable with {dm:.3g} sample(s) of extra input "
            f"delay (delay margin < {min_dm:g}; the valves alone lag about 0.2 sample)"
        )
    if model_verdict == "reject":
        why = "; ".join(str(r) for r in model_reasons) or "no reasons given"
        reasons.append(f"model rejected by identification: {why}")
    checks = {
        "closed_loop_poles": [[float(p.real), float(p.imag)] for p in pfc_poles],
        "loop_poles": [[float(p.real), float(p.imag)] for p in loop_poles],
        "pfc_loop_stable": pfc_stable,
        "pfc_o_loop_stable": pfc_o_stable,
        "dominant_pole": [float(dominant.real), float(dominant.imag)],
        "dominant_distance_to_lam": float(distance),
        "lam_tolerance": float(tol),
        "ringing_poles": [[float(p.real), float(p.imag)] for p in rings],
        "max_ringing_modulus": float(max_ring),
        "delay_margin_samples": dm if np.isfinite(dm) else None,
        "min_delay_margin_samples": float(min_dm),
        "model_verdict": model_verdict,
    }
    return DesignVerdict(status="unsafe" if reasons else "safe", reasons=tuple(reasons), checks=checks)
