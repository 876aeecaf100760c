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

from dataclasses import dataclass

import numpy as np

from pneusid import _validate as v
from pneusid import montecarlo as mc
from pneusid.loadcases import LOAD_CASES
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, MetricOptions, reached_setpoint

__all__ = ["DEFAULT_STEP_MM", "DEFAULT_DURATION_S", "CaseFitness", "LoadCaseVerdict", "check_load_cases"]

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
        As :func:`pneusid.montecarlo.evaluate` takes them (all of one order per chunk).
    rig : pneusid.rig.RigFile, RigParameters, path-like or None, keyword-only
        The twin; None: the shipped one, calibrated to the paper's tables.
    load_cases : sequence of LoadCase or (load_kg, orientation), keyword-only
        Default the paper's eight (:data:`pneusid.loadcases.LOAD_CASES`).
    step_mm, duration_s : float, keyword-only
        The step from rest and the run's length.
    options : MetricOptions, keyword-only
        Its ``settling_threshold`` is the band (default ±2 %).
    executor, client : keyword-only
        As :func:`pneusid.montecarlo.evaluate` (default: this process or a local pool).

    Returns
    -------
    tuple of LoadCaseVerdict
        One per design, in order.

    Raises
    ------
    ParameterError
        As :func:`pneusid.montecarlo.evaluate` (no designs, bad step or duration, ...).

    Examples
    --------
    >>> from pneusid.gains import design_gains
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> g = design_gains(PAPER_EQ1, lam=0.95, n1=2)
    >>> (verdict,) = check_load_cases([g], load_cases=[(0.0, "horizontal")], duration_s=3.0)
    >>> verdict.fit, verdict.cases[0].case
    (True, '0 kg horizontal')
    """
    from pneusid.rig import PAPER_TWIN_FILE, read_rig
    from pneusid.rig.parameters import RigParameters

    if rig is None or not isinstance(rig, RigParameters) and not hasattr(rig, "parameters"):
        rig_file = read_rig(PAPER_TWIN_FILE if rig is None else rig)
        params, twin = rig_file.parameters, rig_file.path.name
    elif isinstance(rig, RigParameters):
        params, twin = rig, "the given twin"
    else:
        params, twin = rig.parameters, rig.path.name
    v.instance(options, "options", MetricOptions)
    scenarios = mc.ScenarioSet(load_cases=load_cases, rig=params, n_draws=1)
    ev = mc.evaluate(list(designs), scenarios, step_mm=step_mm, duration_s=duration_s, options=options,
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
