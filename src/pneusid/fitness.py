"""Does a design get the rod there? The design run on the declared load cases on the twin.

The design gate (:mod:`pneusid.gate`) judges a design on its own linear model:
stable, no ringing, the dynamics λ asks for, a delay margin. A design can pass
all of that and still leave the rod short of the setpoint on the rig -- the
10 kg vertical load sags under gravity while an observer that is too slow for
the valves' nonlinearity holds the command back. This module runs the design
as it would run on the rig: a step from rest on the batched twin
(:mod:`pneusid.montecarlo`, the shipped calibrated twin unless told otherwise)
in each declared load case, and says per case whether the rod settled in the
band of the step (±2 %, :data:`pneusid.metrics.DEFAULT_METRIC_OPTIONS`) -- the
same definition ``pneusid simulate`` prints as "NOT REACHED".

A case that the twin cannot reach even at full command (a load too heavy for
its supply) is no design's fault: it is reported as unreachable and does not
count against the design.

:func:`check_load_cases` takes many designs at once (the candidates of a tuning
rule) and runs them in one batch.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pneusid import _validate as v
from pneusid import montecarlo as mc
from pneusid.errors import ParameterError
from pneusid.gains import Gains, build_gains
from pneusid.ident.modelfile import RIG_INPUT_UNIT
from pneusid.loadcases import LOAD_CASES, compare_designs
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, MetricOptions, reached_setpoint
from pneusid.observer import design_observer
from pneusid.rig import PAPER_TWIN_FILE, read_rig
from pneusid.rig.parameters import RigParameters

__all__ = ["DEFAULT_STEP_MM", "DEFAULT_DURATION_S", "CaseFitness", "LoadCaseVerdict", "check_load_cases", "twin_of",
           "twin_mismatch",
           "NO_WORSE_IAE_RATIO", "NO_WORSE_ESS_POINTS", "NO_WORSE_DRAWS", "FeatureCost", "features_text",
           "plain_of", "compare_with_plain"]

#: The step every case runs: 100 mm from rest, the paper's step (section 5).
DEFAULT_STEP_MM = 100.0

#: How long each case runs, s: the paper's single-step runs settle within 2 s; 5 s
#: leaves the slowest of its cases (10 kg vertical) more than twice that.
DEFAULT_DURATION_S = 5.0


@dataclass(frozen=True)
class CaseFitness:
    """One load case of one design on the twin.

    Attributes
    ----------
    case : str
        ``"10 kg vertical"`` (:meth:`pneusid.loadcases.LoadCase.label`).
    reached : bool
        The rod rose through the step and settled in the band within the run.
    reachable : bool
        The twin at full command reaches the band at all; when False the case
        says nothing about the design and is not counted against it.
    steady_state_error_percent, settling_time_s, iae_mm_s : float
        The run's step metrics (NaN settling: never settled).
    """

    case: str
    reached: bool
    reachable: bool
    steady_state_error_percent: float
    settling_time_s: float
    iae_mm_s: float

    @property
    def fit(self) -> bool:
        """Reached, or unreachable by any command (not the design's fault)."""
        return self.reached or not self.reachable


@dataclass(frozen=True)
class LoadCaseVerdict:
    """What :func:`check_load_cases` says of one design.

    Attributes
    ----------
    cases : tuple of CaseFitness
        In the order of the load cases.
    step_mm, duration_s : float
        The step and the length of each run.
    settling_band : float
        Half-width of the band, a fraction of the step (0.02: ±2 %).
    twin : str
        Which twin ran them (its file name).
    """

    cases: tuple
    step_mm: float
    duration_s: float
    settling_band: float
    twin: str

    @property
    def fit(self) -> bool:
        """True when the design reaches the band in every case the twin can reach."""
        return all(c.fit for c in self.cases)

    @property
    def unfit_cases(self) -> tuple[str, ...]:
        """The cases the design does not reach though full command would."""
        return tuple(c.case for c in self.cases if not c.fit)

    @property
    def unreachable_cases(self) -> tuple[str, ...]:
        """The cases no command reaches on this twin."""
        return tuple(c.case for c in self.cases if not c.reachable)

    def band_text(self) -> str:
        """``"the ±2 % band of a 100 mm step within 5 s on paper_twin.rig.json"``."""
        return (f"the ±{100 * self.settling_band:g} % band of a {self.step_mm:g} mm step within "
                f"{self.duration_s:g} s on {self.twin}")

    def reasons(self) -> tuple[str, ...]:
        """One sentence per case the design is not fit for, naming it, with its steady-state error."""
        return tuple(
            f"not fit for {c.case}: the rod never settles in {self.band_text()} (steady-state error "
            f"{c.steady_state_error_percent:.2f} %)" for c in self.cases if not c.fit)

    def summary(self) -> str:
        """One line: fit for every case, or the cases it is not fit for."""
        n = len(self.cases)
        skipped = (f"; {len(self.unreachable_cases)} case(s) no command reaches on this twin, not counted "
                   f"({', '.join(self.unreachable_cases)})" if self.unreachable_cases else "")
        if self.fit:
            return f"load cases: reaches {self.band_text()} in all {n - len(self.unreachable_cases)} case(s){skipped}"
        return (f"load cases: NOT FIT for {len(self.unfit_cases)} of {n} ({', '.join(self.unfit_cases)}): "
                f"never settles in {self.band_text()}{skipped}")

    def as_dict(self) -> dict:
        """JSON-ready: the conditions and one entry per case."""
        return {"fit": self.fit, "step_mm": self.step_mm, "duration_s": self.duration_s,
                "settling_band": self.settling_band, "twin": self.twin,
                "unfit_cases": list(self.unfit_cases), "unreachable_cases": list(self.unreachable_cases),
                "cases": [{"case": c.case, "reached": c.reached, "reachable": c.reachable,
                           "steady_state_error_percent": c.steady_state_error_percent,
                           "settling_time_s": c.settling_time_s, "iae_mm_s": c.iae_mm_s} for c in self.cases]}


def twin_of(rig=None) -> tuple[RigParameters, str]:
    """The twin's parameters and its name: `rig` a RigFile, RigParameters or path, None the shipped one."""
    if rig is None or not isinstance(rig, RigParameters) and not hasattr(rig, "parameters"):
        rig_file = read_rig(PAPER_TWIN_FILE if rig is None else rig)
        return rig_file.parameters, rig_file.path.name
    if isinstance(rig, RigParameters):
        return rig, "the given twin"
    return rig.parameters, rig.path.name


def twin_mismatch(gains, rig=None) -> str | None:
    """Why `gains` cannot run on the twin, or None: the twin runs a design of its own rig only.

    A model identified on another plant (the EMPS benchmark's 1 ms, volts) designs a valid law for
    that plant, but the pneumatic twin at 10 ms and PWM counts would run it meaninglessly: its
    load cases would all report "not fit" for a reason that has nothing to do with the design.

    Parameters
    ----------
    gains : pneusid.gains.Gains
    rig : keyword, as :func:`check_load_cases`

    Returns
    -------
    str or None
        The reason, naming both sample times or both units.
    """
    return _mismatch(gains, *twin_of(rig))


def _mismatch(gains, params: RigParameters, twin: str) -> str | None:
    ts, unit = float(gains.design.ts_s), gains.model.input_unit
    if abs(ts - params.ts_s) > 1e-9 * params.ts_s:
        return f"the design samples at Ts = {ts:g} s and the twin {twin} at {params.ts_s:g} s"
    if unit != RIG_INPUT_UNIT:
        return f"the model's input is in {unit!r} and the twin {twin} takes {RIG_INPUT_UNIT}"
    return None


def check_load_cases(
    designs,
    *,
    rig=None,
    load_cases=LOAD_CASES,
    step_mm: float = DEFAULT_STEP_MM,
    duration_s: float = DEFAULT_DURATION_S,
    options: MetricOptions = DEFAULT_METRIC_OPTIONS,
    executor=None,
    client=None,
) -> tuple[LoadCaseVerdict, ...]:
    """Run designs on the declared load cases on the nominal twin, and say where each gets the rod there.

    Parameters
    ----------
    designs : sequence of Gains, PFCOController or (PfcDesign, ObserverDesign)
        As :func:`pneusid.montecarlo.evaluate_scenarios` takes them (all of one order per chunk).
    rig : pneusid.rig.RigFile, RigParameters, path-like or None, keyword-only
        The twin; None: the shipped one, calibrated to the paper's tables.
    load_cases : sequence of LoadCase or (load_kg, orientation), keyword-only
        Default the paper's eight (:data:`pneusid.loadcases.LOAD_CASES`).
    step_mm, duration_s : float, keyword-only
        The step from rest and the run's length.
    options : MetricOptions, keyword-only
        Its ``settling_threshold`` is the band (default ±2 %).
    executor, client : keyword-only
        As :func:`pneusid.montecarlo.evaluate_scenarios` (default: this process or a local pool).

    Returns
    -------
    tuple of LoadCaseVerdict
        One per design, in order.

    Raises
    ------
    ParameterError
        As :func:`pneusid.montecarlo.evaluate_scenarios` (no designs, bad step or duration, ...).

    Examples
    --------
    >>> from pneusid.gains import design_gains
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> g = design_gains(PAPER_EQ1, lam=0.95, n1=2)
    >>> (verdict,) = check_load_cases([g], load_cases=[(0.0, "horizontal")], duration_s=3.0)
    >>> verdict.fit, verdict.cases[0].case
    (True, '0 kg horizontal')
    """
    params, twin = twin_of(rig)
    if isinstance(designs, Iterable) and not isinstance(designs, (str, bytes)):
        designs = list(designs)  # a generator too; evaluate_scenarios checks what it holds
    for i, g in enumerate(designs if isinstance(designs, list) else ()):
        reason = _mismatch(g, params, twin) if isinstance(g, Gains) else None
        if reason is not None:
            raise ParameterError(f"designs[{i}] cannot run on the twin: {reason}")
    v.instance(options, "options", MetricOptions)
    scenarios = mc.ScenarioSet(load_cases=load_cases, rig=params, n_draws=1)
    ev = mc.evaluate_scenarios(list(designs), scenarios, step_mm=step_mm, duration_s=duration_s, options=options,
                     executor=executor, client=client)
    m = ev.metrics
    reached = reached_setpoint(m.rise_time_s, m.settling_time_s)
    reachable = mc.full_command(scenarios, step_mm=step_mm, duration_s=duration_s, options=options).reachable
    labels = [c.label() for c in scenarios.load_cases]  # one draw: scenario j is load case j
    out = []
    for i in range(reached.shape[0]):
        cases = tuple(CaseFitness(case=labels[j], reached=bool(reached[i, j]), reachable=bool(reachable[j]),
                                  steady_state_error_percent=float(m.steady_state_error_percent[i, j]),
                                  settling_time_s=float(m.settling_time_s[i, j]), iae_mm_s=float(m.iae_mm_s[i, j]))
                      for j in range(len(labels)))
        out.append(LoadCaseVerdict(cases=cases, step_mm=float(step_mm), duration_s=float(duration_s),
                                   settling_band=float(options.settling_threshold), twin=twin))
    return tuple(out)


#: Slack of the no-worse-than-off rule (:func:`compare_with_plain`): a feature's IAE may exceed
#: plain PFC-O's by 2 % (a figure this close is within the spread of the twin's stick-slip), its
#: steady-state error by 2 % of plain's plus 0.05 % of the step (five 0.01 mm sensor steps of a
#: 100 mm step: below that the error is the sensor's resolution, not the law's).
NO_WORSE_IAE_RATIO = 1.02
NO_WORSE_ESS_POINTS = 0.05

#: Twins of the comparison: draw 0 the nominal one, 19 draws of its parameters.
NO_WORSE_DRAWS = 20


@dataclass(frozen=True)
class FeatureCost:
    """A design with optional law features against the same design without them (plain PFC-O).

    Attributes
    ----------
    features : str
        What is on, in words (``"disturbance observer (pole 0.99)"``).
    table : pandas.DataFrame
        One row per load case: ``case``, ``draws`` (reachable), and for ``iae`` and ``ess``
        (steady-state error, % of the step, magnitude) the ``plain_`` and ``feature_``
        median and worst over the reachable draws, with ``worse`` True where the feature
        breaks the rule.
    n_draws : int
    """

    features: str
    table: object
    n_draws: int

    @property
    def no_worse(self) -> bool:
        """True when no case is worse with the features on (median and worst draw, IAE and ess)."""
        return not bool(self.table["worse"].any())

    def lines(self) -> list[str]:
        """The verdict as printed lines: one summary, then one line per case that is worse, by how much."""
        head = (f"{self.features} against plain PFC-O on {len(self.table)} load cases × {self.n_draws} twins "
                f"(median and worst reachable draw; IAE within +{100 * (NO_WORSE_IAE_RATIO - 1):g} %, steady-state "
                f"error within +{100 * (NO_WORSE_IAE_RATIO - 1):g} % + {NO_WORSE_ESS_POINTS:g} points): ")
        if self.no_worse:
            return [head + "no worse in any case"]
        out = [head + f"WORSE in {int(self.table['worse'].sum())} case(s)"]
        for r in self.table[self.table["worse"]].itertuples():
            parts = []
            for stat in ("median", "worst"):
                for metric, unit in (("iae", "IAE"), ("ess", "steady-state error")):
                    plain, feat = getattr(r, f"plain_{metric}_{stat}"), getattr(r, f"feature_{metric}_{stat}")
                    if _worse(metric, plain, feat):
                        parts.append(f"{stat} {unit} {feat:.3g} against {plain:.3g}"
                                     + (f" ({100 * (feat / plain - 1):+.1f} %)" if plain > 0 else ""))
            out.append(f"  - {r.case}: " + "; ".join(parts))
        return out


def _worse(metric: str, plain: float, feature: float) -> bool:
    if metric == "iae":
        return bool(feature > NO_WORSE_IAE_RATIO * plain)
    return bool(feature > NO_WORSE_IAE_RATIO * plain + NO_WORSE_ESS_POINTS)


def features_text(gains) -> str:
    """The optional law features of a Gains in words, or ``""`` when it is plain PFC-O."""
    parts = []
    if gains.offset_free:
        parts.append(f"disturbance observer (pole {complex(gains.observer.requested_poles[-1]).real:g})")
    if gains.hold_band_mm > 0:
        parts.append(f"hold band {gains.hold_band_mm:g} mm")
    if gains.compensation is not None:
        parts.append("input compensation")
    return ", ".join(parts)


def plain_of(gains):
    """The same λ, n1 and observer poles as `gains`, without the disturbance state, the hold band
    and the input compensation: the plain PFC-O the features are measured against."""
    poles = np.asarray(gains.observer.requested_poles)
    poles = poles[:-1] if gains.offset_free else poles  # the disturbance pole is the last
    observer = design_observer(gains.design.A, gains.design.C, poles.real if np.all(np.imag(poles) == 0) else poles)
    return build_gains(gains.design, observer, model=gains.model, u_limit=gains.u_limit,
                       max_speed_mm_s=gains.max_speed_mm_s, margins=False)


def compare_with_plain(gains, *, rig=None, n_draws: int = NO_WORSE_DRAWS, seed: int = 0,
                       duration_s: float = DEFAULT_DURATION_S) -> FeatureCost:
    """Is a design with optional law features no worse than without them, on the twin?

    Both designs run the 8 load cases on `n_draws` twins (:func:`pneusid.loadcases.compare_designs`:
    the nominal twin and draws of its parameters); per case the median and the worst of
    the reachable draws are compared, for IAE and the steady-state error (magnitude). A
    case is worse when either figure of the feature exceeds plain PFC-O's by more than
    :data:`NO_WORSE_IAE_RATIO` (and, for the error, :data:`NO_WORSE_ESS_POINTS`).

    Parameters
    ----------
    gains : pneusid.gains.Gains
        With at least one feature on (:func:`features_text`).
    rig, n_draws, seed, duration_s : keyword-only
        As :func:`pneusid.loadcases.compare_designs`.

    Returns
    -------
    FeatureCost

    Raises
    ------
    ParameterError
        `gains` has no feature on.
    """
    what = features_text(gains)
    if not what:
        raise ParameterError("gains has no optional law feature on (disturbance observer, hold band, input "
                             "compensation): nothing to compare with plain PFC-O")
    t = compare_designs({"plain": plain_of(gains), "feature": gains}, rig=rig, n_draws=n_draws, seed=seed,
                        duration_s=duration_s)
    t = t[t["reachable"]].assign(ess=lambda d: d["steady_state_error_percent"].abs(),
                                 case=lambda d: [f"{x:g} kg {o}" for x, o in zip(d["load_kg"], d["orientation"])])
    rows = []
    for case, g in t.groupby("case", sort=False):
        row = {"case": case, "draws": int((g["design"] == "plain").sum())}
        for name in ("plain", "feature"):
            d = g[g["design"] == name]
            for metric, col in (("iae", "iae_mm_s"), ("ess", "ess")):
                row[f"{name}_{metric}_median"] = float(d[col].median())
                row[f"{name}_{metric}_worst"] = float(d[col].max())
        row["worse"] = any(_worse(m, row[f"plain_{m}_{s}"], row[f"feature_{m}_{s}"])
                           for m in ("iae", "ess") for s in ("median", "worst"))
        rows.append(row)
    return FeatureCost(features=what, table=pd.DataFrame(rows), n_draws=int(n_draws))
