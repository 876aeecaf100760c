"""Reproduction of the paper's model, closed-loop poles and Table 1 on eq. (1).

Everything in the "ours" columns is computed here from the model of eq. (1)
(:data:`pneusid.ident.modelfile.PAPER_EQ1`); the paper's numbers live only in the
``PAPER_*`` constants and the "paper" columns, and are never used in a
computation. The poles and zeros of eq. (1) are *not* printed in the paper
(fig. 4a only plots them): they are shown derived from eq. (1), with status
"derived from eq. (1)", and compared with nothing. The closed-loop poles of
section 4.2 (-0.6200, 0.9721, 0.5175) are printed paper values and are
compared. Each compared entry gets a status -- "reproduced" (within the
stated tolerance), "differs" (outside it, with a reason that explains it:
another common definition of the same metric gives the paper's number, or
the paper prints "–"), "unexplained" (outside it and no reading we tried gives
the paper's number: the closed-loop poles, and the Table 1 cells no other
definition matches), "not reproducible" (our response does not reach the
event within the simulated time) -- and a reason with what the computation can
say about it (the values the same response gives under other common metric
definitions, and what they exclude).

Conditions of the Table 1 simulation (section 5.1, fig. 7): a step of
`step_mm` (100 mm) from rest at 0, simulated for `duration_s` (18 s, the
length of the paper's PI run), the command saturated at ±255 PWM counts (the
8-bit PWM) and the saturated value fed to the observer / internal model; PI
in parallel form with Kp = 2, Ki = 1; PFC (λ = 0.95, n1 = 2) with the state
from an internal model; PFC-O with the observer poles 0.05, 0.04, 0.001 --
all on the linear model itself. Metrics: one
:class:`pneusid.metrics.MetricOptions`, by default the project's
:data:`~pneusid.metrics.DEFAULT_METRIC_OPTIONS` -- rise time 10–90 %, settling
time 2 % band (``control.step_info`` definitions, at the samples),
steady-state error over the final 0.1 s, and IAE = ∫|r − y| dt in mm·s by the
rectangle rule ``Ts·Σ|e_k|``, a discrete accumulator, the value a Simulink
discrete-time integrator of |e| gives (the trapezoid value is reported beside
it); ``conditions["metrics"]`` says which were used.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pneusid import _validate as v
from pneusid.constants import PWM_LIMIT
from pneusid.controllers import DISCRETISATIONS, PFCController, PFCOController, PIController
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, MetricOptions, step_metrics
from pneusid.model import as_model
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import PAPER_EQ1_CLOSED_LOOP_POLES, design_pfc
from pneusid.simulate import LinearPlant, closed_loop, single_step

__all__ = [
    "DERIVED",
    "PAPER_EQ1_CLOSED_LOOP_POLES",
    "PAPER_LAM",
    "PAPER_N1",
    "PAPER_PI_KP",
    "PAPER_PI_KI",
    "TABLE1_STEP_MM",
    "TABLE1_DURATION_S",
    "PAPER_TABLE1",
    "TABLE1_TOLERANCES",
    "POLE_TOLERANCE",
    "Reproduction",
    "paper_reproduction",
]

#: Status of the rows that are computed from eq. (1) and not printed in the
#: paper (its poles and zeros: fig. 4a only plots them).
DERIVED = "derived from eq. (1)"

#: The paper's PFC design for Table 1 and the closed-loop poles (section 4.2).
PAPER_LAM = 0.95
PAPER_N1 = 2
#: The paper's PI baseline of Table 1, parallel form.
PAPER_PI_KP = 2.0
PAPER_PI_KI = 1.0
#: Table 1's step (mm, from rest) and simulated time (s; the PI run of fig. 7).
TABLE1_STEP_MM = 100.0
TABLE1_DURATION_S = 18.0

#: Table 1 of the paper (simulation). None: the paper prints "–" (no overshoot).
PAPER_TABLE1 = {
    "PI": {"overshoot_percent": 31.15, "settling_time_s": 7.19, "rise_time_s": 1.43,
           "steady_state_error_percent": 0.01, "iae_mm_s": 168.6},
    "PFC": {"overshoot_percent": None, "settling_time_s": 0.79, "rise_time_s": 0.57,
            "steady_state_error_percent": 0.01, "iae_mm_s": 38.92},
    "PFC-O": {"overshoot_percent": None, "settling_time_s": 0.79, "rise_time_s": 0.57,
              "steady_state_error_percent": 0.01, "iae_mm_s": 38.92},
}

#: Agreement needed for "reproduced": (absolute, relative) -- the larger wins.
#: Times to two samples (0.02 s); percentages to 0.05 points; IAE to 1 %.
TABLE1_TOLERANCES = {
    "overshoot_percent": (0.05, 0.0),
    "settling_time_s": (0.02, 0.0),
    "rise_time_s": (0.02, 0.0),
    "steady_state_error_percent": (0.05, 0.0),
    "iae_mm_s": (0.0, 0.01),
}

#: Agreement needed for a closed-loop pole to be "reproduced": the paper prints
#: poles to 4 decimals, so half a unit of the last digit.
POLE_TOLERANCE = 5e-4


@dataclass(frozen=True)
class Reproduction:
    """What :func:`paper_reproduction` computed.

    Attributes
    ----------
    model_poles : pandas.DataFrame
        Poles and zeros of eq. (1), derived from it: ``kind, paper`` (NaN: the
        paper does not print them), ``ours, abs_difference`` (NaN), ``status``
        (:data:`DERIVED`) (+ stability in ``conditions``).
    closed_loop_poles : pandas.DataFrame
        eig(A − B K) for the chosen λ, n1: ``paper, ours, abs_difference,
        status`` (sorted by decreasing value; the paper prints three reals).
    table1 : pandas.DataFrame
        One row per (controller, metric): ``controller, metric, paper, ours,
        difference, tolerance, status, reason``; status "reproduced", "differs"
        (explained by the reason), "unexplained" or "not reproducible".
    conditions : dict
        Step, duration, saturation, gains, metric definitions (the
        :class:`~pneusid.metrics.MetricOptions` used, as a dict and as text),
        stability.
    runs : dict of str to pneusid.logs.RunLog
        The simulated closed-loop logs, by controller ("PI", "PFC", "PFC-O").
    """

    model_poles: pd.DataFrame
    closed_loop_poles: pd.DataFrame
    table1: pd.DataFrame
    conditions: dict
    runs: dict


def _status(diff: float, tol: float) -> str:
    return "reproduced" if abs(diff) <= tol else "differs"


def _sorted_roots(roots) -> np.ndarray:
    roots = np.asarray(roots)
    return np.sort(np.real(roots))[::-1] if np.allclose(np.imag(roots), 0) else roots


def _compare_roots(kind, paper, ours) -> list[dict]:
    paper = np.sort(np.asarray(paper, dtype=float))[::-1]
    ours = _sorted_roots(ours)
    rows = []
    for i in range(max(paper.size, ours.size)):
        p = paper[i] if i < paper.size else np.nan
        o = ours[i] if i < ours.size else np.nan
        d = abs(o - p)
        # no reading of the paper (sign of eq. (11), realisation, n1) gives its poles: both are shown, side by side
        rows.append({"kind": kind, "paper": p, "ours": o, "abs_difference": d,
                     "status": "reproduced" if d <= POLE_TOLERANCE else "unexplained"})
    return rows


def _derived_roots(kind, ours) -> list[dict]:
    """Rows of roots the paper does not print: shown, compared with nothing."""
    return [{"kind": kind, "paper": np.nan, "ours": o, "abs_difference": np.nan, "status": DERIVED}
            for o in _sorted_roots(ours)]


def paper_reproduction(
    *,
    step_mm: float = TABLE1_STEP_MM,
    duration_s: float = TABLE1_DURATION_S,
    u_limit: float = PWM_LIMIT,
    lam: float = PAPER_LAM,
    n1: int = PAPER_N1,
    observer_poles=PAPER_OBSERVER_POLES,
    pi_kp: float = PAPER_PI_KP,
    pi_ki: float = PAPER_PI_KI,
    pi_discretisation: str = "backward-euler",
    options: MetricOptions = DEFAULT_METRIC_OPTIONS,
    model=None,
) -> Reproduction:
    """Compute eq. (1)'s poles (derived), the PFC closed-loop poles and Table 1.

    Parameters
    ----------
    step_mm : float, keyword-only
        Step size (mm), from rest at 0.
    duration_s : float, keyword-only
        Simulated time (s); 18 s like the paper's fig. 7.
    u_limit : float, keyword-only
        Saturation ±u_limit (PWM counts).
    lam, n1 : keyword-only
        PFC design (the paper's λ = 0.95, n1 = 2).
    observer_poles : sequence, keyword-only
        PFC-O observer poles (the paper's 0.05, 0.04, 0.001).
    pi_kp, pi_ki : float, keyword-only
        PI gains (the paper's Kp = 2, Ki = 1), parallel form.
    pi_discretisation : str, keyword-only
        Integral discretisation of :class:`pneusid.controllers.PIController`
        for the PI column; the reason column reports the others too.
    options : MetricOptions, keyword-only
        The step-metric definitions of the "ours" column (default
        :data:`pneusid.metrics.DEFAULT_METRIC_OPTIONS`, the project's one set:
        rise 10-90 %, 2 % band, IAE by the rectangle rule); the reason column
        adds the values under other definitions, each a
        ``dataclasses.replace`` of these.
    model : PolynomialModel, ModelFile, TransferFunction or StateSpace, optional
        Default :data:`pneusid.ident.modelfile.PAPER_EQ1`.

    Returns
    -------
    Reproduction

    Examples
    --------
    >>> rep = paper_reproduction(duration_s=5.0)
    >>> rep.table1.set_index(["controller", "metric"]).loc[("PFC-O", "iae_mm_s"), "status"]
    'reproduced'
    """
    model = PAPER_EQ1 if model is None else model
    poly = as_model(model)
    v.instance(options, "options", MetricOptions)
    v.choice(pi_discretisation, "pi_discretisation", DISCRETISATIONS)
    step_mm = v.real(step_mm, "step_mm")
    duration_s = v.positive(duration_s, "duration_s")
    u_limit = v.positive(u_limit, "u_limit")
    poles = poly.poles
    # not printed in the paper (fig. 4a only plots them): derived, not compared
    model_poles = pd.DataFrame(_derived_roots("pole", poles) + _derived_roots("zero", poly.zeros))

    design = design_pfc(model, lam=lam, n1=n1)
    observer = design_observer(design.A, design.C, observer_poles)
    cl = pd.DataFrame(_compare_roots("closed-loop pole", PAPER_EQ1_CLOSED_LOOP_POLES,
                                     design.closed_loop_poles)).drop(columns="kind")

    r = single_step(step_mm, duration_s=duration_s, ts_s=design.ts_s)
    plant = LinearPlant(model, u_limit=u_limit)
    controllers = {
        "PI": PIController(pi_kp, pi_ki, ts_s=design.ts_s, u_limit=u_limit,
                           discretisation=pi_discretisation),
        "PFC": PFCController(design, state_source="model", u_limit=u_limit),
        "PFC-O": PFCOController(design, observer, u_limit=u_limit),
    }
    runs = {name: closed_loop(c, plant, r, run_id=f"table1-{name.lower()}")
            for name, c in controllers.items()}
    pi_alt = {
        disc: closed_loop(PIController(pi_kp, pi_ki, ts_s=design.ts_s, u_limit=u_limit,
                                       discretisation=disc), plant, r)
        for disc in ("backward-euler", "forward-euler", "tustin") if disc != pi_discretisation
    }

    def metrics(log, **changes):
        return step_metrics(log.time_s, log.position_mm, r_final=step_mm, u=log.u_pwm,
                            options=dataclasses.replace(options, **changes))

    rows = []
    for name, log in runs.items():
        main = metrics(log)
        alt = {
            "rise_time_s": {"5–95 %": metrics(log, rise_limits=(0.05, 0.95)).rise_time_s,
                            "0–90 %": metrics(log, rise_limits=(0.0, 0.9)).rise_time_s},
            "settling_time_s": {"5 % band": metrics(log, settling_threshold=0.05).settling_time_s},
            "iae_mm_s": {"trapezoid": metrics(log, integration="trapezoid").iae_mm_s},
            "overshoot_percent": {},
            "steady_state_error_percent": {},
        }
        if name == "PI":
            for metric in alt:
                alt[metric].update({
                    f"PI {disc}": getattr(metrics(other), metric) for disc, other in pi_alt.items()
                })
        for metric, paper in PAPER_TABLE1[name].items():
            ours = float(getattr(main, metric))
            atol, rtol = TABLE1_TOLERANCES[metric]
            paper_value = 0.0 if paper is None else float(paper)
            tol = max(atol, rtol * abs(paper_value))
            diff = ours - paper_value
            status = _status(diff, tol)
            others = "; ".join(f"{k}: {v:.4g}" for k, v in alt[metric].items())
            if not np.isfinite(ours):
                status = "not reproducible"
                reason = (f"not reached within the simulated {duration_s:g} s "
                          "(lengthen duration_s)")
            elif paper is None:
                reason = ("paper prints '–' (no overshoot), compared as 0; "
                          f"ours {ours:.3g} %")
            elif status == "reproduced":
                reason = f"within ±{tol:.3g} of the paper"
            else:
                reason = f"differs by {diff:+.4g} ({100 * diff / paper_value:+.1f} %)"
            if others and np.isfinite(ours):
                reason += f"; other definitions / PI forms: {others}"
            if status == "differs":
                match = [k for k, v in alt[metric].items() if abs(v - paper_value) <= tol]
                if match:
                    reason += f"; the paper's value matches: {', '.join(match)}"
                else:
                    status = "unexplained"
                    reason += ("; none of these gives the paper's value" if alt[metric] else
                               "; no other definition to try") + ": unexplained"
            if name == "PI" and metric == "overshoot_percent" and status == "differs":
                reason += (f"; the command never saturates (peak |u| = {main.peak_abs_u:.4g} "
                           f"< {u_limit:g}), so anti-windup plays no part")
            if name != "PI" and metric == "steady_state_error_percent":
                reason += "; the PFC law has zero steady-state error on an exact model"
            rows.append({"controller": name, "metric": metric,
                         "paper": np.nan if paper is None else paper_value, "ours": ours,
                         "difference": diff, "tolerance": tol, "status": status,
                         "reason": reason})
    table1 = pd.DataFrame(rows)

    conditions = {
        "model": getattr(model, "provenance", {}).get("source", "given model"),
        "model_stable": poly.stable,
        "step_mm": float(step_mm), "duration_s": float(duration_s),
        "n_samples": int(r.size), "ts_s": design.ts_s, "u_limit_pwm": float(u_limit),
        "lam": design.lam, "n1": design.n1, "K": design.K.tolist(), "beta": design.beta,
        "observer_poles": list(map(float, observer_poles)), "Kob": observer.Kob.tolist(),
        "pi": {"kp": pi_kp, "ki": pi_ki, "form": "parallel", "discretisation": pi_discretisation},
        "metrics": options.describe(),
        "metric_options": options.as_dict(),
        "tolerances": TABLE1_TOLERANCES,
    }
    return Reproduction(model_poles=model_poles, closed_loop_poles=cl, table1=table1,
                        conditions=conditions, runs=runs)
