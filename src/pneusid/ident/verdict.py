"""Can the model be trusted? Accept, caution or reject, with the reasons (MATLAB ``advice``).

MATLAB's ``advice(model, data)`` answers "does the model capture the essential
dynamics, is its order higher than necessary, is there feedback in the data";
this module turns the same questions into a decision an engineer (and the
pipeline's gate) can act on. Every identification result has the same checks,
each with its value and its threshold:

``stability`` (reject when it fails)
    Every *estimated* pole strictly inside the unit circle. A pole at z = 1 that
    was imposed (the integrating ARX, OE or Hammerstein with ``integrator=True``:
    the position model of a cylinder) is not estimated and is not "unstable";
    the reasons say it was imposed. An estimated pole on or outside the circle
    (an unconstrained ARX's 1.0002) makes the free run diverge.
``fit`` (reject below :data:`FIT_REJECT_PERCENT`, caution below :data:`FIT_ACCEPT_PERCENT`)
    The free-run fit (MATLAB ``compare``, NRMSE) on the validation data; a
    model with figures on its estimation data only is never accepted (nothing
    says it predicts data it has not seen).
``whiteness`` (caution)
    The residual auto-correlations at lags 1..M (MATLAB ``resid``'s M = 25)
    jointly white at 99 %: Ljung's chi-square test (System Identification,
    2nd ed., eq. 16.65). The joint test, not "every lag inside its band": 25
    bands at 99 % each fail a correct model about one time in five. It does
    not apply to output-error structures, whose noise model is 1: MATLAB's
    guidance is to judge those by the independence test and "pay less
    attention to the results of the whiteness of e".
``independence`` (caution)
    The input-residual cross-correlations at lags 0..M jointly zero at 99 %
    (Ljung section 16.6, their covariance accounted for): the residuals hold
    nothing that past inputs explain. Negative lags (feedback) are drawn by
    ``resid`` but not judged ("correlation ... for negative lags is not
    necessarily an indication of an inaccurate model").
A residual check fails only when its test rejects *and* the correlation it
detects is worth at least :data:`RESIDUAL_EFFECT_PERCENT` points of fit (what a
filter of the inputs, or an AR model of the residuals, fitted to them would add
to the fit of the predictor whose errors they are). Ljung (System
Identification, section 16.6) makes the point: with many samples of nearly
noise-free data the tests detect every deficiency, however small; the verdict
reports the test and the size, and lets only a deficiency of consequence count.

``conditioning`` (caution)
    No parameter whose standard deviation exceeds its magnitude (the data do
    not determine it: the structure is larger than the data support), and a
    condition number of the column-scaled regression (or Jacobian) below
    :data:`CONDITION_LIMIT`.

The status is ``reject`` when a reject-check fails, else ``caution`` when any
check fails, else ``accept``. The residual checks use the data the figures
are on (validation data when given), at 99 % as MATLAB does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from pneusid import _validate as v

__all__ = [
    "FIT_ACCEPT_PERCENT",
    "FIT_REJECT_PERCENT",
    "RESIDUAL_EFFECT_PERCENT",
    "RELATIVE_STD_LIMIT",
    "CONDITION_LIMIT",
    "STATUSES",
    "Check",
    "Verdict",
    "judge",
]

#: A validation free-run fit at or above this passes the fit check.
FIT_ACCEPT_PERCENT = 80.0
#: Below this fit the model is rejected: it explains less than half of the
#: output's spread around its mean (NRMSE), too little to design a controller on.
FIT_REJECT_PERCENT = 50.0
#: A residual test that rejects (99 %) fails its check only when what it detects
#: is worth at least this many points of fit: with long, nearly noise-free
#: records every model short of the truth is rejected, however small its error.
RESIDUAL_EFFECT_PERCENT = 1.0
#: A parameter whose standard deviation exceeds this multiple of its magnitude
#: is not determined by the data.
RELATIVE_STD_LIMIT = 1.0
#: Condition number of the column-scaled regression (or Jacobian) above which
#: the estimate is ill-conditioned: 1/sqrt(eps), where half the digits of a
#: normal-equations solution would be lost.
CONDITION_LIMIT = 1.0 / math.sqrt(np.finfo(float).eps)

#: The verdicts, best first; "unknown" is a model file written without one.
STATUSES = ("accept", "caution", "reject", "unknown")

_SEVERITIES = ("reject", "caution")


@dataclass(frozen=True)
class Check:
    """One check of a verdict.

    Attributes
    ----------
    name : str
        ``stability``, ``fit``, ``whiteness``, ``independence`` or ``conditioning``.
    passed : bool or None
        None when the check does not apply to this structure.
    value, threshold : float or None
        What was measured and the limit it is held to (the message says which side passes).
    severity : {"reject", "caution"}
        What a failure makes of the model.
    message : str
        One sentence: what was found, in numbers.
    details : mapping
        Further named values (the lag of the worst correlation, the data the
        figures are on, whether an integrator was imposed, ...).
    """

    name: str
    passed: bool | None
    value: float | None
    threshold: float | None
    severity: str
    message: str
    details: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The check as JSON-ready values (``pass`` for ``passed``; NaN as None)."""
        return {"pass": self.passed, "value": _finite(self.value), "threshold": _finite(self.threshold),
                "severity": self.severity, "message": self.message,
                **{k: _finite(x) if isinstance(x, float) else x for k, x in self.details.items()}}

    @classmethod
    def from_dict(cls, name: str, d: Mapping[str, Any]) -> "Check":
        """The inverse of :meth:`to_dict`."""
        core = {"pass", "value", "threshold", "severity", "message"}
        return cls(name=name, passed=d.get("pass"), value=d.get("value"), threshold=d.get("threshold"),
                   severity=d.get("severity", "caution"), message=d.get("message", ""),
                   details={k: x for k, x in d.items() if k not in core})


@dataclass(frozen=True)
class Verdict:
    """Accept, caution or reject, with the reasons and every check.

    Attributes
    ----------
    status : {"accept", "caution", "reject", "unknown"}
    reasons : tuple of str
        Why: each failed check's message (reject-checks first), then notes
        (an imposed integrator, a test that does not apply, what the
        estimator fixed).
    checks : mapping of str to Check

    Examples
    --------
    >>> Verdict.unknown().status
    'unknown'
    """

    status: str
    reasons: tuple[str, ...]
    checks: Mapping[str, Check] = field(default_factory=dict)

    @classmethod
    def unknown(cls, why: str = "the model file carries no verdict (written before pneusid judged models, "
                                "or by hand)") -> "Verdict":
        """The verdict of a model nobody judged."""
        return cls(status="unknown", reasons=(why,), checks={})

    def to_dict(self) -> dict:
        """``{"status", "reasons", "checks"}`` as the model JSON stores it."""
        return {"status": self.status, "reasons": list(self.reasons),
                "checks": {name: c.to_dict() for name, c in self.checks.items()}}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Verdict":
        """The inverse of :meth:`to_dict`."""
        checks = {name: Check.from_dict(name, c) for name, c in dict(d.get("checks", {})).items()}
        return cls(status=str(d["status"]), reasons=tuple(d.get("reasons", ())), checks=checks)

    def summary(self) -> str:
        """One line: the status and the first reason."""
        return f"{self.status}: {self.reasons[0]}" if self.reasons else self.status


def _finite(x: Any) -> Any:
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x


def _fmt(z: complex) -> str:
    z = complex(z)
    return f"{z.real:.6g}" if abs(z.imag) < 1e-12 else f"{z.real:.6g}{z.imag:+.6g}j"


def _stability(result) -> tuple[Check, list[str]]:
    poles = np.asarray(result.free_poles)
    imposed = bool(result.integrator)
    notes = []
    where = " of the linearisation at the operating point" if result.structure == "narx" else ""
    if imposed:
        notes.append("a pole at z = 1 is imposed (the position model integrates its speed): it is "
                     "part of the structure, not an estimate, and not counted as unstable")
    if poles.size == 0:
        return Check("stability", True, 0.0, 1.0, "reject",
                     "no estimated poles" + (" besides the imposed integrator" if imposed else ""),
                     {"integrator_imposed": imposed}), notes
    worst = poles[int(np.argmax(np.abs(poles)))]
    rho = float(abs(worst))
    ok = rho < 1.0
    if ok:
        msg = (f"stable: every estimated pole{where} lies inside the unit circle (largest |p| = {rho:.4g} at "
               f"{_fmt(worst)})")
    else:
        msg = (f"unstable: the estimated pole {_fmt(worst)}{where} lies on or outside the unit circle "
               f"(|p| = {rho:.6g} >= 1), so the free run diverges"
               + ("" if imposed else "; a plant that integrates wants the pole imposed "
                  "(structure arx-integrator, or integrator=True)"))
    return Check("stability", ok, rho, 1.0, "reject", msg, {"integrator_imposed": imposed}), notes


def _fit(result, accept: float, reject: float) -> Check:
    data = result.figures_data
    fit = float(result.figures.fit_percent)
    details = {"data": data, "accept_threshold": accept}
    if not math.isfinite(fit) or fit < reject:
        shown = "diverged" if not math.isfinite(fit) else f"{fit:.1f} %"
        return Check("fit", False, fit, reject, "reject",
                     f"free-run fit on the {data} data {shown} < {reject:g} % (NRMSE, MATLAB compare): the "
                     "model explains too little of the output to design on", details)
    if data != "validation":
        return Check("fit", False, fit, accept, "caution",
                     f"free-run fit {fit:.1f} % on the estimation data only: no validation data, so "
                     "nothing shows that the model predicts data it was not fitted to", details)
    if fit < accept:
        return Check("fit", False, fit, accept, "caution",
                     f"free-run fit on the validation data {fit:.1f} % < {accept:g} % (NRMSE, MATLAB compare)",
                     details)
    return Check("fit", True, fit, accept, "caution",
                 f"free-run fit on the validation data {fit:.1f} % >= {accept:g} % (NRMSE, MATLAB compare)",
                 details)


def _residual_check(result, name: str) -> Check:
    """Whiteness or independence: fails when Ljung's joint test rejects at 99 % *and* what it
    detects is worth at least RESIDUAL_EFFECT_PERCENT points of fit."""
    fig = result.figures
    r = fig.residual_test
    data = result.figures_data
    if name == "whiteness":
        stat, limit, passed = r.whiteness_statistic, r.whiteness_limit, r.whiteness_pass
        effect, dof = fig.whiteness_effect_percent, r.max_lag
        lag, ratio = r.worst_auto
        statistic = "N sum r_e(tau)^2, tau = 1..M (Ljung eq. 16.65)"
        what = "an AR model of the residuals themselves (a noise model)"
        lags = f"M = {r.max_lag}"
    else:
        stat, limit, passed = r.independence_statistic, r.independence_limit, r.independence_pass
        effect, dof = fig.independence_effect_percent, r.independence_dof
        lag, ratio = r.worst_cross_past
        statistic = "N r^T P^-1 r over lags 0..M (Ljung section 16.6)"
        what = f"a filter of the inputs at lags 0..{r.max_lag}"
        lags = f"{dof} lags 0..{r.max_lag}"
    predictor = "free-run" if fig.prediction_horizon and not result.whiteness_applies else "one-step"
    details = {"data": data, "statistic": statistic, "degrees_of_freedom": dof, "confidence": r.confidence,
               "effect_percent": effect, "effect_limit_percent": RESIDUAL_EFFECT_PERCENT, "worst_lag": lag,
               "worst_lag_band_ratio": ratio}
    test = f"chi-square {stat:.4g} {'<=' if passed else '>'} {limit:.4g} ({lags}, {r.confidence:.0%})"
    size = (f"explaining it with {what} would add {effect:.2g} points to the {predictor} fit "
            f"({'<' if effect < RESIDUAL_EFFECT_PERCENT else '>='} {RESIDUAL_EFFECT_PERCENT:g})")
    label = "white" if name == "whiteness" else "independent of past inputs"
    if name == "whiteness" and not result.whiteness_applies:
        return Check(name, None, stat, limit, "caution",
                     f"whiteness not judged: an output-error structure has no noise model (its residuals are the "
                     f"simulation errors; {test})", details)
    if passed:
        return Check(name, True, stat, limit, "caution", f"residuals {label} on the {data} data: {test}", details)
    if effect < RESIDUAL_EFFECT_PERCENT:
        return Check(name, True, stat, limit, "caution",
                     f"residuals not {label} on the {data} data ({test}; the largest correlation is {ratio:.2f} x "
                     f"its band at lag {lag}, MATLAB resid), but the correlation is small: {size}", details)
    return Check(name, False, stat, limit, "caution",
                 f"residuals not {label} on the {data} data: {test}, and {size}; the largest correlation is "
                 f"{ratio:.2f} x its band at lag {lag} (MATLAB resid): "
                 + ("disturbance dynamics the model leaves unexplained" if name == "whiteness"
                    else "input-driven dynamics the model does not describe"), details)


def _conditioning(result) -> Check:
    theta = np.asarray(result.parameters, dtype=float)
    std = np.asarray(result.std_errors, dtype=float)
    names = list(result.parameter_names)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(theta != 0.0, std / np.abs(theta), np.inf)
    i = int(np.argmax(rel)) if rel.size else 0
    worst = float(rel[i]) if rel.size else 0.0
    cond = float(result.condition_number)
    details = {"condition_number": cond, "condition_limit": CONDITION_LIMIT,
               "parameter": names[i] if names else None}
    if rel.size and worst > RELATIVE_STD_LIMIT:
        return Check("conditioning", False, worst, RELATIVE_STD_LIMIT, "caution",
                     f"parameter {names[i]} = {theta[i]:.4g} +/- {std[i]:.2g} (1 std): its standard deviation "
                     f"exceeds its magnitude, so the data do not determine it -- a smaller structure would do",
                     details)
    if not math.isfinite(cond) or cond > CONDITION_LIMIT:
        return Check("conditioning", False, worst, RELATIVE_STD_LIMIT, "caution",
                     f"ill-conditioned: condition number {cond:.3g} of the column-scaled regression exceeds "
                     f"{CONDITION_LIMIT:.2g}", details)
    return Check("conditioning", True, worst, RELATIVE_STD_LIMIT, "caution",
                 f"well determined: every standard deviation below {RELATIVE_STD_LIMIT:g} x its parameter "
                 f"(largest {worst:.2g}, {names[i] if names else '-'}); condition number {cond:.3g}", details)


def judge(result, *, fit_accept_percent: float = FIT_ACCEPT_PERCENT,
          fit_reject_percent: float = FIT_REJECT_PERCENT) -> Verdict:
    """The verdict on an identification result (every structure's ``.verdict`` calls this).

    Parameters
    ----------
    result : pneusid.ident.result.IdentifiedModel
        An :class:`~pneusid.ident.regression.ArxResult`, :class:`~pneusid.ident.output_error.OeResult`,
        :class:`~pneusid.ident.block_oriented.HammersteinResult` or
        :class:`~pneusid.ident.polynomial_narx.NarxResult`.
    fit_accept_percent, fit_reject_percent : float, keyword-only
        The fit thresholds (default :data:`FIT_ACCEPT_PERCENT`,
        :data:`FIT_REJECT_PERCENT`).

    Returns
    -------
    Verdict

    Examples
    --------
    >>> import numpy as np
    >>> from pneusid.ident import arx, simulate
    >>> rng = np.random.default_rng(0)
    >>> def record(n=2000):  # an ARX system: A y = B u + e
    ...     u = rng.standard_normal(n)
    ...     return u, simulate([1, -0.8], [0, 1.0], u) + simulate([1, -0.8], [1.0], 0.1 * rng.standard_normal(n))
    >>> (u, y), val = record(), record()
    >>> v = arx(u, y, 1, 1, 1, 0.01, validation=val).verdict
    >>> v.status, v.checks["stability"].passed, round(v.checks["fit"].value, 1)
    ('accept', True, 88.9)
    >>> arx(u, y, 1, 1, 1, 0.01).verdict.reasons[0]
    'free-run fit 90.0 % on the estimation data only: no validation data, so nothing shows that the model predicts data it was not fitted to'
    """
    accept = v.real(fit_accept_percent, "fit_accept_percent", maximum=100.0)
    reject = v.real(fit_reject_percent, "fit_reject_percent", maximum=accept)
    stability, notes = _stability(result)
    checks = [stability, _fit(result, accept, reject), _residual_check(result, "whiteness"),
              _residual_check(result, "independence"), _conditioning(result)]
    failed = [c for c in checks if c.passed is False]
    if any(c.severity == "reject" for c in failed):
        status = "reject"
    elif failed:
        status = "caution"
    else:
        status = "accept"
    failed.sort(key=lambda c: _SEVERITIES.index(c.severity))
    # a residual test whose statistic exceeds its limit has failed, however small the
    # effect that excuses it: the card says so beside the figure that shows it
    excused = [c for c in checks if c.passed and c.name in ("whiteness", "independence") and c.value > c.threshold]
    reasons = [c.message for c in failed]
    reasons += [f"failed, excused: {c.message}" for c in excused]
    clean = [c for c in checks if c.passed and c not in excused]
    if status == "accept":
        reasons.append(("every other check passes: " if excused else "every check passes: ")
                       + "; ".join(c.message for c in clean))
    reasons += notes
    reasons += [c.message for c in checks if c.passed is None]
    reasons += list(getattr(result, "notes", ()))
    return Verdict(status=status, reasons=tuple(reasons), checks={c.name: c for c in checks})
