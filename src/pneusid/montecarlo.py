"""Monte Carlo evaluation of PFC-O designs on the batched twin: scenarios, chunks, executors.

The engine robust tuning stands on: *evaluate these designs on
these scenarios -- load, mounting, a draw of the twin's parameters, a sensor
seed -- and give me the step metrics per (design, scenario)*.

- A :class:`ScenarioSet` is a frozen description: the paper's load cases
  (0/1/5/10 kg × horizontal/vertical, :data:`pneusid.loadcases.LOAD_CASES`)
  × Monte Carlo draws of the twin's parameters from stated distributions
  (:class:`ParameterSpread`, :data:`DEFAULT_SPREADS`), all from one seed
  through ``np.random.default_rng``.
- :func:`closed_loop_batch` runs many PFC-O controllers against the batched
  twin (:class:`pneusid.rig.batch.BatchRig`), one run per rig: the law of
  :mod:`pneusid.law` on arrays, the loop of :func:`pneusid.simulate.closed_loop`
  (read, command, step), the sensor-fault rule of
  :class:`pneusid.controllers.PFCOController` as masks. Run i equals
  ``closed_loop(controllers[i], Rig(params[i], seed=seeds[i]), ...)`` bit for
  bit (``tests/test_montecarlo.py``).
- :func:`evaluate_scenarios` cuts the (design, scenario) pairs into fixed chunks and
  hands them to a ``concurrent.futures.Executor``: by default a local process
  pool over the cores, or a Dask cluster (``client=`` a
  ``distributed.Client`` or a scheduler address ``"tcp://HOST:PORT"``). Every
  pair's result depends on its design and scenario alone -- the twin, the law
  and the metrics work element by element -- so the results are the same
  whichever executor runs the chunks, and whatever the chunk size.

Step metrics are those of :func:`pneusid.metrics.run_step_metrics` (the step
from the first measured position to the final setpoint, with
:data:`pneusid.metrics.DEFAULT_METRIC_OPTIONS` unless told otherwise), through
:func:`pneusid.metrics.batch_step_metrics`.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import os
import socket
import time
import warnings
from dataclasses import dataclass, field
from typing import Sequence
from urllib.parse import urlsplit

import numpy as np
import pandas as pd
from scipy.stats import truncnorm

from pneusid import _validate as v
from pneusid import law
from pneusid.cases import LOAD_CASES, LoadCase
from pneusid.constants import ORIENTATIONS, PWM_LIMIT, STROKE_MM
from pneusid.controllers import FROZEN_COMMAND_PWM, FROZEN_SAMPLES, FROZEN_TOLERANCE_MM, PFCOController
from pneusid.errors import ParameterError, ParameterTypeError, SensorFaultWarning
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, MetricOptions, StepMetrics, batch_step_metrics
from pneusid.rig import paper_twin
from pneusid.rig.batch import BatchRig
from pneusid.rig.parameters import RigParameters
from pneusid.simulate import single_step

__all__ = [
    "DISTRIBUTIONS",
    "ParameterSpread",
    "DEFAULT_SPREADS",
    "Scenario",
    "ScenarioSet",
    "BatchClosedLoop",
    "closed_loop_batch",
    "Chunk",
    "Evaluation",
    "evaluate_scenarios",
    "DEFAULT_CHUNK_SIZE",
    "MAX_DRAWS",
    "SCHEDULER_PROBE_TIMEOUT_S",
    "scheduler_address",
    "executor_for",
    "FullCommand",
    "full_command",
]

#: Distributions of a :class:`ParameterSpread`'s factor.
DISTRIBUTIONS = ("uniform", "normal")

#: Most parameter draws of a :class:`ScenarioSet`: 80 000 scenarios with the 8
#: load cases, each design's evaluation then ~320 MB per signal at 500 samples;
#: well beyond what a quantile of the IAE needs (a few hundred draws), and far
#: below what would exhaust a workstation's memory before any work.
MAX_DRAWS = 10_000

#: Pairs (design, scenario) per chunk: large enough that the batched twin's
#: NumPy calls work on long arrays, small enough to spread over the workers.
DEFAULT_CHUNK_SIZE = 1000


# --------------------------------------------------------------------------- scenarios
_FLOAT_FIELDS = tuple(f.name for f in dataclasses.fields(RigParameters) if f.type in ("float", float))


@dataclass(frozen=True)
class ParameterSpread:
    """How a group of :class:`~pneusid.rig.RigParameters` fields varies between draws.

    Every field of the group is multiplied by one factor per draw, so fields
    that must keep their order (static friction ≥ Coulomb friction) move
    together.

    Attributes
    ----------
    fields : tuple of str
        Float fields of :class:`~pneusid.rig.RigParameters`.
    distribution : {"uniform", "normal"}
        ``"uniform"``: factor ~ U(1 − relative, 1 + relative).
        ``"normal"``: factor ~ N(1, relative²) truncated at ±3 standard
        deviations (``scipy.stats.truncnorm``).
    relative : float
        Half-width (uniform) or standard deviation (normal) of the factor,
        0 < relative < 1 (normal: < 1/3, so the factor stays positive).

    Raises
    ------
    pneusid.errors.ParameterError
        An unknown or non-float field, an unknown distribution, a relative
        spread out of range.

    Examples
    --------
    >>> s = ParameterSpread(("supply_pressure_mpa",), "uniform", 0.1)
    >>> f = s.factors(np.random.default_rng(0), 1000)
    >>> bool(f.min() >= 0.9 and f.max() <= 1.1)
    True
    >>> ParameterSpread(("bore",))
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: ParameterSpread.fields must name float fields of RigParameters; got 'bore'
    """

    fields: tuple[str, ...]
    distribution: str = "uniform"
    relative: float = 0.1

    def __post_init__(self) -> None:
        names = (self.fields,) if isinstance(self.fields, str) else tuple(self.fields)
        if not names:
            raise ParameterError("ParameterSpread.fields must name at least one field; got none")
        for name in names:
            if name not in _FLOAT_FIELDS:
                raise ParameterError(
                    f"ParameterSpread.fields must name float fields of RigParameters; got {name!r}")
        object.__setattr__(self, "fields", names)
        v.choice(self.distribution, "ParameterSpread.distribution", DISTRIBUTIONS)
        top = 1.0 / 3.0 if self.distribution == "normal" else 1.0
        object.__setattr__(self, "relative", v.real(
            self.relative, f"ParameterSpread.relative ({self.distribution})", minimum=0.0,
            maximum=top, include_minimum=False, include_maximum=False))

    def factors(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """`n` factors drawn from `rng` (shape (n,))."""
        if self.distribution == "uniform":
            return rng.uniform(1.0 - self.relative, 1.0 + self.relative, size=n)
        return truncnorm.rvs(-3.0, 3.0, loc=1.0, scale=self.relative, size=n, random_state=rng)

    def describe(self) -> str:
        """E.g. ``"coulomb_friction_n, static_friction_n × U(0.8, 1.2)"``."""
        names = ", ".join(self.fields)
        if self.distribution == "uniform":
            return f"{names} × U({1 - self.relative:g}, {1 + self.relative:g})"
        return f"{names} × N(1, {self.relative:g}²) truncated at ±3σ"


#: The stated distributions of the twin's uncertain parameters:
#: friction levels (Coulomb and breakaway together, so breakaway stays the
#: larger) ±20 %, viscous friction ±20 %, payload friction ±20 %, each valve's
#: conductance ±10 %, supply pressure ±10 %, dead volume ±20 %; all uniform.
#: Chamber 2's regulator is fed from the supply, so it holds at most the
#: supply pressure (see :class:`ScenarioSet`).
DEFAULT_SPREADS = (
    ParameterSpread(("coulomb_friction_n", "static_friction_n"), "uniform", 0.2),
    ParameterSpread(("viscous_friction_n_s_m",), "uniform", 0.2),
    ParameterSpread(("payload_friction_n_per_n",), "uniform", 0.2),
    ParameterSpread(("inlet_conductance_dm3_s_bar",), "uniform", 0.1),
    ParameterSpread(("outlet_conductance_dm3_s_bar",), "uniform", 0.1),
    ParameterSpread(("supply_pressure_mpa",), "uniform", 0.1),
    ParameterSpread(("dead_volume_cm3",), "uniform", 0.2),
)


@dataclass(frozen=True)
class Scenario:
    """One scenario: a parameter draw of the twin, a load case and a sensor seed.

    Attributes
    ----------
    index : int
        Position in its :class:`ScenarioSet`.
    draw : int
        Which parameter draw (0 is the nominal rig when the set has ``nominal``).
    load_kg : float
    orientation : {"horizontal", "vertical"}
    seed : int
        Seed of the rig's sensor noise (:class:`pneusid.rig.Rig`'s `seed`).
    params : RigParameters
    """

    index: int
    draw: int
    load_kg: float
    orientation: str
    seed: int
    params: RigParameters

    def label(self) -> str:
        """Short text, e.g. ``"draw 3, 10 kg vertical"``."""
        return f"draw {self.draw}, {self.load_kg:g} kg {self.orientation}"


def _as_load_cases(cases) -> tuple[LoadCase, ...]:
    items = tuple(cases)
    if not items:
        raise ParameterError("load_cases must hold at least one LoadCase; got none")
    out = []
    for i, c in enumerate(items):
        if isinstance(c, LoadCase):
            load, orientation = c.load_kg, c.orientation
        elif isinstance(c, tuple) and len(c) == 2:
            load, orientation = c
        else:
            raise ParameterTypeError(
                f"load_cases[{i}] must be a pneusid.loadcases.LoadCase or (load_kg, orientation); "
                f"got {v.describe(c)}")
        out.append(LoadCase(v.real(load, f"load_cases[{i}].load_kg (kg)", minimum=0.0),
                            v.choice(orientation, f"load_cases[{i}].orientation", ORIENTATIONS)))
    if len(set(out)) != len(out):
        raise ParameterError(f"load_cases must not repeat a case; got {[c.label() for c in out]}")
    return tuple(out)


@dataclass(frozen=True)
class ScenarioSet:
    """Load cases × Monte Carlo draws of the twin's parameters, from one seed.

    Scenario ``i = draw × n_cases + case``: for every parameter draw, every
    load case, in the order of `load_cases`. Every load case of a draw uses
    that draw's sensor seed (common random numbers across the loads).

    Draws: ``rng = np.random.default_rng(seed)``; each spread of `spreads` in
    order draws one factor per random draw; then ``rng.integers(0, 2**32)``
    gives each random draw its sensor seed. A drawn parameter is the rig's
    value × its factor; then chamber 2 is held at ``min(chamber2, supply)``
    -- its regulator is fed from the supply and cannot hold more. With
    `nominal` (default), draw 0 is `rig` itself with sensor seed `seed`, and
    the random draws are 1..n_draws-1: the nominal scenarios are then the
    runs of :func:`pneusid.loadcases.run_load_cases` with ``seed=seed``.

    Parameters
    ----------
    rig : RigParameters, optional
        The nominal twin; default the shipped twin
        (:func:`pneusid.rig.paper_twin`), as the load cases use.
    load_cases : sequence of LoadCase or (load_kg, orientation), optional
        Default :data:`pneusid.loadcases.LOAD_CASES` (the paper's eight).
    n_draws : int
        Parameter draws (≥ 1), the nominal one included when `nominal`.
    spreads : sequence of ParameterSpread
        Default :data:`DEFAULT_SPREADS`.
    seed : int
    nominal : bool

    Raises
    ------
    pneusid.errors.ParameterError
        No load cases, repeated cases, ``n_draws < 1``, a negative seed, two
        spreads naming the same field, or a draw outside a parameter's range
        (the message names the draw and the field).
    pneusid.errors.ParameterTypeError
        `rig` is not a RigParameters, a spread is not a ParameterSpread.

    Examples
    --------
    >>> s = ScenarioSet(n_draws=3, seed=1)
    >>> len(s), s.n_cases, s.scenario(0).label(), s.scenario(9).label()
    (24, 8, 'draw 0, 0 kg horizontal', 'draw 1, 0 kg vertical')
    >>> s.scenario(0).params == s.rig, s.scenario(8).params == s.rig
    (True, False)
    """

    rig: RigParameters | None = None
    load_cases: Sequence = LOAD_CASES
    n_draws: int = 1
    spreads: Sequence[ParameterSpread] = DEFAULT_SPREADS
    seed: int = 0
    nominal: bool = True
    _draws: tuple = field(init=False, repr=False, compare=False)
    _seeds: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.rig is None:
            object.__setattr__(self, "rig", paper_twin())
        v.instance(self.rig, "rig", RigParameters)
        object.__setattr__(self, "load_cases", _as_load_cases(self.load_cases))
        object.__setattr__(self, "n_draws", v.integer(self.n_draws, "n_draws", minimum=1, maximum=MAX_DRAWS))
        spreads = tuple(self.spreads)
        seen: set[str] = set()
        for i, s in enumerate(spreads):
            v.instance(s, f"spreads[{i}]", ParameterSpread)
            twice = seen.intersection(s.fields)
            if twice:
                raise ParameterError(f"spreads[{i}] names {sorted(twice)[0]!r}, which an earlier spread varies")
            seen.update(s.fields)
        object.__setattr__(self, "spreads", spreads)
        object.__setattr__(self, "seed", v.seed(self.seed))
        object.__setattr__(self, "nominal", v.flag(self.nominal, "nominal"))
        draws, seeds = self._draw()
        object.__setattr__(self, "_draws", draws)
        object.__setattr__(self, "_seeds", seeds)

    def _draw(self) -> tuple[tuple[RigParameters, ...], tuple[int, ...]]:
        rng = np.random.default_rng(self.seed)
        n_random = self.n_draws - 1 if self.nominal else self.n_draws
        factors = [s.factors(rng, n_random) for s in self.spreads]
        seeds = [int(s) for s in rng.integers(0, 2**32, size=n_random)]
        base = self.rig.to_dict()
        draws = [self.rig] if self.nominal else []
        for j in range(n_random):
            values = dict(base)
            for s, f in zip(self.spreads, factors):
                for name in s.fields:
                    values[name] = base[name] * float(f[j])
            values["chamber2_pressure_mpa"] = min(values["chamber2_pressure_mpa"], values["supply_pressure_mpa"])
            try:
                draws.append(RigParameters(**values))
            except ParameterError as exc:
                raise type(exc)(f"ScenarioSet draw {len(draws)}: {exc}") from None
        return tuple(draws), tuple([self.seed] if self.nominal else []) + tuple(seeds)

    @property
    def n_cases(self) -> int:
        """Load cases per draw."""
        return len(self.load_cases)

    def __len__(self) -> int:
        return self.n_draws * self.n_cases

    @property
    def draws(self) -> tuple[RigParameters, ...]:
        """The parameter set of every draw (draw 0 the nominal rig when `nominal`)."""
        return self._draws

    def scenario(self, index: int) -> Scenario:
        """Scenario `index` (0 ≤ index < len(self))."""
        i = v.integer(index, "index", minimum=0, maximum=len(self) - 1)
        draw, case = divmod(i, self.n_cases)
        c = self.load_cases[case]
        return Scenario(i, draw, c.load_kg, c.orientation, self._seeds[draw], self._draws[draw])

    def table(self) -> pd.DataFrame:
        """One row per scenario: ``scenario, draw, load_kg, orientation, seed`` and every varied field."""
        rows = []
        for i in range(len(self)):
            s = self.scenario(i)
            row = {"scenario": i, "draw": s.draw, "load_kg": s.load_kg, "orientation": s.orientation,
                   "seed": s.seed}
            row.update({name: getattr(s.params, name) for sp in self.spreads for name in sp.fields})
            rows.append(row)
        return pd.DataFrame(rows)

    def describe(self) -> str:
        """The distributions, one per line, as a report states them."""
        head = (f"{self.n_draws} draw(s) × {self.n_cases} load case(s), seed {self.seed}"
                + (", draw 0 nominal" if self.nominal else ""))
        return "\n".join([head] + [f"  {s.describe()}" for s in self.spreads]
                         + ["  chamber2_pressure_mpa = min(chamber 2, supply)"])


# --------------------------------------------------------------------------- designs
@dataclass(frozen=True)
class _LawArrays:
    """The PFC-O law of M controllers as arrays, one column per controller.

    What :class:`pneusid.controllers.PFCOController` holds as floats: the
    matrices of :func:`pneusid.law.matrices` (augmented with d̂ for an
    offset-free design), u_limit, the fault rule's largest jump per sample,
    the hold band and the input compensation (:mod:`pneusid.law`).
    """

    A: np.ndarray       # (n, n, M)
    B: np.ndarray       # (n, M)
    C: np.ndarray       # (n, M)
    K: np.ndarray       # (n, M)
    beta: np.ndarray    # (M,)
    Kob: np.ndarray     # (n, M)
    u_limit: np.ndarray  # (M,)
    max_jump_mm: np.ndarray  # (M,)
    disturbance: np.ndarray  # (M,) bool: the last state is d̂ (held while saturated)
    hold_band_mm: np.ndarray  # (M,)
    compensated: np.ndarray  # (M,) bool
    compensation: np.ndarray  # (5, M): law.input_map's (u0, deadbands, gains); identity if off
    v_safe: np.ndarray  # (M,): the linear block's input of the safe command 0
    start_y: np.ndarray  # (n, M): law.start_gains, the restart after a fault
    start_u: np.ndarray  # (n, M)
    sensor_range: np.ndarray  # (2, M): readings outside are faults (±inf: no stroke)
    setpoint_range: np.ndarray  # (2, M): setpoints are clamped into it

    @property
    def n_states(self) -> int:
        return self.B.shape[0]

    def take(self, index: np.ndarray) -> "_LawArrays":
        """The controllers `index` (columns), in that order."""
        return _LawArrays(*(a[..., index] for a in dataclasses.astuple(self)))


def _as_controller(item, name: str):
    """A PFCOController from a PFCOController, a Gains or a (PfcDesign, ObserverDesign) pair."""
    if isinstance(item, PFCOController):
        return item
    if callable(getattr(item, "controller", None)) and hasattr(item, "observer"):
        return v.instance(item.controller(), name, PFCOController)
    if isinstance(item, tuple) and len(item) == 2:
        return PFCOController(*item)
    raise ParameterTypeError(
        f"{name} must be a pneusid.controllers.PFCOController, a pneusid.gains.Gains or a "
        f"(PfcDesign, ObserverDesign) pair; got {v.describe(item)}")


def _law_arrays(controllers, name: str = "controllers", *, ts_s: float | None = None,
                where: str = "the twin") -> _LawArrays:
    """The controllers' laws stacked for the batched loop; with `ts_s`, each must sample at it."""
    if isinstance(controllers, _LawArrays):
        return controllers
    if isinstance(controllers, (str, bytes)) or not isinstance(controllers, Sequence):
        raise ParameterTypeError(f"{name} must be a sequence of controllers; got {v.describe(controllers)}")
    items = list(controllers)
    if not items:
        raise ParameterError(f"{name} must hold at least one controller; got none")
    # A study repeats one design over many scenarios ([gains] * 1000): each
    # distinct object is converted and checked once, then its column repeated.
    first: dict[int, int] = {}
    ctrls = []
    for i, c in enumerate(items):
        if id(c) not in first:
            first[id(c)] = len(ctrls)
            ctrls.append((i, _as_controller(c, f"{name}[{i}]")))
    n = ctrls[0][1].n_states
    for i, c in ctrls:
        if c.n_states != n:
            raise ParameterError(
                f"{name}[{i}] has {c.n_states} states and {name}[0] {n}; one batch runs "
                "controllers of one order")
        if ts_s is not None and abs(c.ts_s - ts_s) > 1e-9 * ts_s:
            # a law runs at the sample time it was designed for: its gains and observer mean
            # nothing at another (a 1 ms design on a 10 ms twin)
            raise ParameterError(
                f"{name}[{i}] was designed at Ts = {c.ts_s:g} s but {where} samples at Ts = {ts_s:g} s; run "
                "a design on the twin of its own rig (identify and design at the twin's sample time, or "
                "calibrate a twin of the rig the design is for)")
        if c.u_limit > PWM_LIMIT:
            raise ParameterError(
                f"{name}[{i}].u_limit must be <= {PWM_LIMIT:g} PWM counts, the rig's command "
                f"range; got {c.u_limit!r}")

    def stack(get):
        return np.stack([np.asarray(get(c), dtype=float) for _, c in ctrls], axis=-1)

    identity = (0.0, 0.0, 0.0, 1.0, 1.0)  # u0, deadbands, gains: f(u - u0) = u
    unique = _LawArrays(
        A=stack(lambda c: c.law.A), B=stack(lambda c: c.law.B), C=stack(lambda c: c.law.C),
        K=stack(lambda c: c.law.K), beta=stack(lambda c: c.law.beta),
        Kob=stack(lambda c: c.law.Kob), u_limit=stack(lambda c: c.u_limit),
        # _Guarded: max_speed_mm_s * ts_s, per controller
        max_jump_mm=stack(lambda c: c.max_speed_mm_s * c.ts_s),
        disturbance=stack(lambda c: c.law.disturbance).astype(bool),
        hold_band_mm=stack(lambda c: c.hold_band_mm),
        compensated=stack(lambda c: c.compensation is not None).astype(bool),
        compensation=stack(lambda c: identity if c.compensation is None else c.compensation.parameters),
        v_safe=stack(lambda c: c._v_safe),
        start_y=stack(lambda c: c._start_gains()[0]), start_u=stack(lambda c: c._start_gains()[1]),
        sensor_range=stack(lambda c: c._sensor_range), setpoint_range=stack(lambda c: c._setpoint_range),
    )
    return unique.take(np.array([first[id(c)] for c in items]))


# --------------------------------------------------------------------------- closed loop
@dataclass(frozen=True)
class BatchClosedLoop:
    """Many closed-loop runs on the batched twin (one row per run).

    Attributes
    ----------
    time_s, setpoint_mm : ndarray, shape (n_samples,)
    position_mm, p1_mpa, u_pwm : ndarray, shape (n_runs, n_samples)
        The measured position and chamber-1 pressure at sample k and the
        saturated command u(k) -- the columns of
        :func:`pneusid.simulate.closed_loop`'s log.
    valve_a_duty, valve_b_duty : ndarray of int64, shape (n_runs, n_samples)
    n_faults : ndarray of int, shape (n_runs,)
        Sensor faults of each run (samples commanded 0, as the runtime's).
    """

    time_s: np.ndarray
    setpoint_mm: np.ndarray
    position_mm: np.ndarray
    p1_mpa: np.ndarray
    u_pwm: np.ndarray
    valve_a_duty: np.ndarray
    valve_b_duty: np.ndarray
    n_faults: np.ndarray

    def step_metrics(self, *, options: MetricOptions = DEFAULT_METRIC_OPTIONS) -> StepMetrics:
        """Step metrics of every run, as :func:`pneusid.metrics.run_step_metrics` measures a log.

        The step from each run's first measured position to the final
        setpoint, the command as input; fields of shape (n_runs,).
        """
        y = self.position_mm
        return batch_step_metrics(self.time_s, y, r_final=float(self.setpoint_mm[-1]),
                                  y_initial=y[:, 0], u=self.u_pwm, options=options)


def _law_step(L: _LawArrays, st: dict, y: np.ndarray, r: float) -> np.ndarray:
    """One sample of PFCOController.step for every controller; returns u (updates `st`)."""
    x = st["x"]
    # _measurement_fault: non-finite y or r, a reading outside the stroke, or a jump larger
    # than physically possible
    fault = ~np.isfinite(y) | (not math.isfinite(r)) | (y < L.sensor_range[0]) | (y > L.sensor_range[1])
    fault |= st["has_good"] & (np.abs(y - st["y_good"]) > L.max_jump_mm * st["since_good"])
    # _frozen_fault: a declared frozen reading holds until the reading moves
    still = np.abs(y - st["frozen_ref"]) <= FROZEN_TOLERANCE_MM
    thawed = st["frozen"] & ~fault & ~still
    fault |= st["frozen"] & ~fault & still
    st["frozen"] &= ~thawed
    st["frozen_ref"] = np.where(thawed, y, st["frozen_ref"])
    st["frozen_count"] = np.where(thawed, 0, st["frozen_count"])
    fault |= ~np.isfinite(x).all(axis=0)
    ok = ~fault
    r = law.clamp(np.full(y.shape, r), *L.setpoint_range)  # _setpoint (r only acts where there is no fault)
    restart = ok & (st["since_good"] > 1)  # the first good reading after a fault
    if restart.any():
        x = np.where(restart, np.array(law.start_state(
            L.start_y, L.start_u, y, law.restart_input(x, L.disturbance, L.u_limit, L.v_safe))), x)
    st["y_good"] = np.where(ok, y, st["y_good"])  # _accept
    st["since_good"] = np.where(ok, 1, st["since_good"])
    st["has_good"] |= ok
    cmd = law.unsaturated_command(L.K, L.beta, x, r)
    fault |= ~np.isfinite(cmd)  # a non-finite command is a fault after the measurement was accepted
    # The runtime's order (PFCOController.step): compensation, saturation, hold band.
    wanted = np.where(L.compensated, law.input_inverse(cmd, *L.compensation), cmd)
    sat = law.saturate(wanted, L.u_limit)
    saturated = sat != wanted
    u = np.where(fault, 0.0, law.hold(sat, y, r, L.hold_band_mm))  # a band of 0 never holds
    applied = np.where(L.compensated, law.input_map(u, *L.compensation), u)
    x_next = np.array(law.observe(L.A, L.B, L.C, L.Kob, x, applied, y))
    x_next[-1] = np.where(saturated & L.disturbance, x[-1], x_next[-1])  # d̂ held while saturated
    # _track_frozen after a good sample; _frozen_lost after a faulty one
    good = ~fault
    extend = good & (np.abs(u) >= FROZEN_COMMAND_PWM) & (np.abs(y - st["frozen_ref"]) <= FROZEN_TOLERANCE_MM)
    count = np.where(extend, st["frozen_count"] + 1, 0)
    lost = fault & ~st["frozen"]
    st["frozen_count"] = np.where(good | lost, count, st["frozen_count"])
    st["frozen_ref"] = np.where(good & ~extend, y, np.where(lost, np.nan, st["frozen_ref"]))
    st["frozen"] |= extend & (count >= FROZEN_SAMPLES)
    if fault.any():
        predicted = np.where(L.v_safe == 0.0, np.array(law.predict(L.A, x)),
                             np.array(law.advance(L.A, L.B, x, L.v_safe)))
        st["x"] = np.where(fault, predicted, x_next)
        st["since_good"] = np.where(fault, st["since_good"] + 1, st["since_good"])
        st["n_faults"] += fault
    else:
        st["x"] = x_next
    return u


def closed_loop_batch(
    controllers,
    rig: BatchRig,
    setpoint_mm,
    *,
    initial_position_mm=0.0,
    load_kg=0.0,
    orientation="horizontal",
) -> BatchClosedLoop:
    """Run controller i against rig i of `rig`, for every i, over one setpoint profile.

    The loop of :func:`pneusid.simulate.closed_loop` on arrays: at sample k
    every rig is read, every controller computes its saturated command from
    the reading and ``r(k)`` (:mod:`pneusid.law`, with the sensor-fault rule
    of :class:`pneusid.controllers.PFCOController`), and the commands act over
    the next sample. Run i equals ``closed_loop(controllers[i], Rig(...))``
    with the same parameters, load, mounting and seed, bit for bit.

    Parameters
    ----------
    controllers : sequence of PFCOController, Gains or (PfcDesign, ObserverDesign)
        One per rig (``rig.n_rigs``), all with the same number of states and
        ``u_limit <= 255``. Each starts from its reset state (x̂ = 0).
    rig : pneusid.rig.batch.BatchRig
    setpoint_mm : array_like, shape (n_samples,)
        The setpoint of every run (e.g. :func:`pneusid.simulate.single_step`).
    initial_position_mm, load_kg, orientation : keyword-only
        As :meth:`BatchRig.reset` (one value or one per rig).

    Returns
    -------
    BatchClosedLoop

    Raises
    ------
    pneusid.errors.ParameterError
        A count of controllers other than ``rig.n_rigs``, controllers of
        different orders, ``u_limit`` above 255, a bad setpoint or reset value.

    Warns
    -----
    pneusid.errors.SensorFaultWarning
        Once, naming how many runs had sensor faults (each commanded 0 there).

    Examples
    --------
    >>> from pneusid.calibration import paper_gains
    >>> from pneusid.simulate import single_step
    >>> runs = closed_loop_batch([paper_gains()] * 2, BatchRig(RigParameters(), seeds=[0, 1]),
    ...                          single_step(100.0, duration_s=2.0), load_kg=[0.0, 10.0],
    ...                          orientation=["horizontal", "vertical"])
    >>> runs.position_mm.shape, bool(runs.position_mm[0, -1] > runs.position_mm[1, -1])
    ((2, 200), True)
    """
    v.instance(rig, "rig", BatchRig)
    L = _law_arrays(controllers, ts_s=rig.ts_s, where="the batched rig")
    m = rig.n_rigs
    if L.beta.size != m:
        raise ParameterError(f"controllers must hold one controller per rig ({m}); got {L.beta.size}")
    r = v.signal(setpoint_mm, "setpoint_mm")
    n = r.size
    meas = rig.reset(position_mm=initial_position_mm, load_kg=load_kg, orientation=orientation)
    st = {"x": np.zeros_like(L.B), "y_good": np.zeros(m), "has_good": np.zeros(m, dtype=bool),
          "since_good": np.ones(m, dtype=np.int64), "n_faults": np.zeros(m, dtype=np.int64),
          "frozen": np.zeros(m, dtype=bool), "frozen_ref": np.full(m, np.nan),
          "frozen_count": np.zeros(m, dtype=np.int64)}
    # One row per run, filled a column (sample) at a time: the result's layout
    # without a transposing copy of five (runs, samples) arrays at the end.
    Y = np.empty((m, n))
    P = np.empty((m, n))
    U = np.empty((m, n))
    DA = np.empty((m, n), dtype=np.int64)
    DB = np.empty((m, n), dtype=np.int64)
    with np.errstate(invalid="ignore", over="ignore"):  # only in branches a fault mask discards
        for k in range(n):
            Y[:, k] = meas.position_mm
            P[:, k] = meas.p1_mpa
            u = _law_step(L, st, meas.position_mm, float(r[k]))
            U[:, k] = u
            meas = rig.step_checked(u)
            DA[:, k] = meas.valve_a_duty
            DB[:, k] = meas.valve_b_duty
    faulty = int(np.count_nonzero(st["n_faults"]))
    if faulty:
        warnings.warn(f"closed_loop_batch: {faulty} of {m} runs had sensor faults "
                      f"({int(st['n_faults'].sum())} samples commanded 0, both valves shut)",
                      SensorFaultWarning, stacklevel=2)
    return BatchClosedLoop(time_s=np.arange(n) * rig.ts_s, setpoint_mm=r, position_mm=Y, p1_mpa=P,
                           u_pwm=U, valve_a_duty=DA, valve_b_duty=DB, n_faults=st["n_faults"])


# --------------------------------------------------------------------------- chunks
@dataclass(frozen=True)
class Chunk:
    """A fixed slice of the (design, scenario) pairs: pair ``p = design × n_scenarios + scenario``.

    Attributes
    ----------
    index : int
    start, stop : int
        Pairs ``start <= p < stop``.
    """

    index: int
    start: int
    stop: int

    def __len__(self) -> int:
        return self.stop - self.start


def _chunks(n_pairs: int, chunk_size: int) -> tuple[Chunk, ...]:
    return tuple(Chunk(i, s, min(s + chunk_size, n_pairs)) for i, s in enumerate(range(0, n_pairs, chunk_size)))


@dataclass(frozen=True)
class _Task:
    """What a worker needs for one chunk (picklable, self-contained)."""

    chunk: Chunk
    law: _LawArrays          # one column per pair
    params: tuple            # RigParameters per pair
    seeds: tuple
    load_kg: tuple
    orientation: tuple
    setpoint_mm: np.ndarray
    options: MetricOptions


@dataclass(frozen=True)
class _ChunkResult:
    chunk: Chunk
    metrics: dict            # field -> (n_pairs,)
    n_faults: np.ndarray
    seconds: float


def _run_chunk(task: _Task) -> _ChunkResult:
    """Run one chunk on the batched twin and measure its step metrics (in a worker)."""
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SensorFaultWarning)  # counted in n_faults, reported once
        runs = closed_loop_batch(task.law, BatchRig(task.params, seeds=task.seeds), task.setpoint_mm,
                                 load_kg=task.load_kg, orientation=task.orientation)
    metrics = runs.step_metrics(options=task.options).as_dict()
    return _ChunkResult(task.chunk, metrics, runs.n_faults, time.perf_counter() - t0)


# --------------------------------------------------------------------------- evaluate_scenarios
@dataclass(frozen=True)
class Evaluation:
    """Step metrics of every (design, scenario) pair.

    Attributes
    ----------
    metrics : StepMetrics
        Every field an ndarray of shape (n_designs, n_scenarios), read-only.
    n_faults : ndarray of int, shape (n_designs, n_scenarios)
        Sensor faults per run (0 in a healthy run).
    scenarios : ScenarioSet
    options : MetricOptions
        The definitions the metrics were measured with.
    conditions : dict
        Step, duration, chunk size, number of chunks, the executor and the
        wall time.
    """

    metrics: StepMetrics
    n_faults: np.ndarray
    scenarios: ScenarioSet
    options: MetricOptions
    conditions: dict

    @property
    def n_designs(self) -> int:
        return self.n_faults.shape[0]

    def values(self, metric: str = "iae_mm_s") -> np.ndarray:
        """One metric, shape (n_designs, n_scenarios)."""
        v.choice(metric, "metric", tuple(self.metrics.as_dict()))
        return getattr(self.metrics, metric)

    def worst(self, metric: str = "iae_mm_s") -> np.ndarray:
        """The largest value of `metric` over the scenarios, per design, shape (n_designs,).

        NaN where any scenario's value is NaN (a settling time never reached):
        a design that does not settle somewhere has no finite worst case.
        """
        return np.max(self.values(metric), axis=1)

    def quantile(self, q: float, metric: str = "iae_mm_s") -> np.ndarray:
        """The `q` quantile (0..1, linear interpolation) of `metric` over the scenarios, per design."""
        q = v.real(q, "q", minimum=0.0, maximum=1.0)
        return np.quantile(self.values(metric), q, axis=1)

    def table(self) -> pd.DataFrame:
        """One row per pair: ``design, scenario, draw, load_kg, orientation, seed``, the metrics, ``n_faults``."""
        sc = self.scenarios.table()[["scenario", "draw", "load_kg", "orientation", "seed"]]
        frame = pd.concat([sc] * self.n_designs, ignore_index=True)
        frame.insert(0, "design", np.repeat(np.arange(self.n_designs), len(sc)))
        for name, arr in self.metrics.as_dict().items():
            frame[name] = arr.reshape(-1)
        frame["n_faults"] = self.n_faults.reshape(-1)
        return frame


#: Longest wait for a Dask scheduler's port to accept a connection, s: a
#: scheduler that listens answers within milliseconds; a host that drops the
#: packets would otherwise hold the command for distributed's 30 s timeout.
SCHEDULER_PROBE_TIMEOUT_S = 5.0

_SCHEDULER_SCHEMES = ("tcp", "tls")


def scheduler_address(value, name: str = "client", *, probe: bool = True) -> str:
    """A Dask scheduler address ``tcp://HOST:PORT`` (or ``tls://``), checked, and by
    default reached: its port must accept a TCP connection.

    The check is made here, before ``distributed.Client`` is built: the client
    raises a bare ``ValueError`` on a missing or non-numeric port and waits 30 s
    on a port that the operating system has already refused.

    Parameters
    ----------
    value : str
    name : str
        The option or argument, for the message (``--scheduler``).
    probe : bool, keyword-only
        Also open (and close) a TCP connection to HOST:PORT, waiting at most
        :data:`SCHEDULER_PROBE_TIMEOUT_S`.

    Returns
    -------
    str
        `value`, unchanged.

    Raises
    ------
    ParameterError
        Not ``tcp://HOST:PORT`` or ``tls://HOST:PORT`` with PORT in 1..65535.
    ConnectionError
        (`probe`) Nothing accepts connections there; the message names the
        address and what the operating system said.

    Examples
    --------
    >>> scheduler_address("tcp://127.0.0.1:notaport", "--scheduler")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: --scheduler tcp://127.0.0.1:notaport: the port must be an integer 1..65535; got 'notaport'
    """
    if not isinstance(value, str):
        raise ParameterTypeError(f"{name} must be a scheduler address string; got {v.describe(value)}")
    scheme, sep, rest = value.partition("://")
    if not sep or scheme not in _SCHEDULER_SCHEMES:
        raise ParameterError(f"{name} must be a Dask scheduler address such as tcp://HOST:PORT; got {value!r}")
    host, colon, port_text = urlsplit(f"//{rest}").netloc.rpartition(":")
    if not rest or "/" in rest or not colon or not host.strip("[]"):
        raise ParameterError(f"{name} {value}: expected {scheme}://HOST:PORT (a host and a port); got {value!r}")
    if not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
        raise ParameterError(f"{name} {value}: the port must be an integer 1..65535; got {port_text!r}")
    if probe:
        try:
            socket.create_connection((host.strip("[]"), int(port_text)), timeout=SCHEDULER_PROBE_TIMEOUT_S).close()
        except OSError as exc:
            why = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc) or type(exc).__name__)
            raise ConnectionError(f"{name} {value}: no Dask scheduler reachable there ({why.lower()})") from None
    return value


def executor_for(executor, client, n_chunks: int):
    """Where chunks of work run: the one place the executor is chosen (:func:`evaluate_scenarios`
    and the robust tuning of :mod:`pneusid.tuning` both use it).

    Parameters
    ----------
    executor : concurrent.futures.Executor or None
        Run there, as given.
    client : distributed.Client, str or None
        A Dask client, or a scheduler address (``tcp://HOST:PORT``) to connect to.
    n_chunks : int
        How many chunks will be submitted: one runs in this process, more on a
        process pool of up to ``os.cpu_count()`` workers when neither is given.

    Returns
    -------
    (executor or None, str, object or None)
        The executor (None: this process), how it is named in progress and results,
        and what the caller must close when done (a pool or client made here).

    Raises
    ------
    ParameterError
        Both `executor` and `client`, or a `client` string that is no scheduler address.
    ParameterTypeError
        An `executor` or `client` of the wrong type.

    Examples
    --------
    >>> executor_for(None, None, 1)
    (None, 'this process (one chunk)', None)
    """
    if executor is not None and client is not None:
        raise ParameterError("give executor= or client=, not both")
    if client is not None:
        if isinstance(client, str):
            if client.startswith(("inproc://", "ucx://")):
                pass  # distributed's own transports: no TCP port to check
            elif client.startswith(tuple(f"{s}://" for s in _SCHEDULER_SCHEMES)):
                scheduler_address(client, "client")
            else:
                raise ParameterError(f"client must be a distributed.Client or a scheduler address "
                                     f"such as 'tcp://HOST:PORT'; got {client!r}")
            # dask.distributed: an optional extra (cluster), only for a scheduler address
            from distributed import Client

            owned = Client(client)
            return owned.get_executor(), f"dask {client}", owned
        if not callable(getattr(client, "get_executor", None)):
            raise ParameterTypeError(f"client must be a distributed.Client or a scheduler address; "
                                     f"got {v.describe(client)}")
        address = getattr(getattr(client, "scheduler", None), "address", None)
        return client.get_executor(), f"dask {address}", None
    if executor is not None:
        v.instance(executor, "executor", cf.Executor, "a concurrent.futures.Executor")
        return executor, type(executor).__name__, None
    if n_chunks == 1:
        return None, "this process (one chunk)", None
    workers = min(os.cpu_count() or 1, n_chunks)
    pool = cf.ProcessPoolExecutor(max_workers=workers)
    return pool, f"ProcessPoolExecutor({workers})", pool


def evaluate_scenarios(
    designs,
    scenarios: ScenarioSet,
    *,
    step_mm: float = 100.0,
    duration_s: float = 5.0,
    options: MetricOptions = DEFAULT_METRIC_OPTIONS,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    executor: cf.Executor | None = None,
    client=None,
    progress=None,
) -> Evaluation:
    """Step metrics of every design on every scenario, chunk by chunk on an executor.

    Each run is a single step of `step_mm` from rest at 0 mm (chamber 1
    empty) over `duration_s`, as the paper's load cases (Tables 2–4,
    :func:`pneusid.loadcases.run_load_cases`), on the batched twin with the
    scenario's parameters, load, mounting and sensor seed.

    Parameters
    ----------
    designs : sequence of PFCOController, Gains or (PfcDesign, ObserverDesign)
        The designs to evaluate (``u_limit <= 255``).
    scenarios : ScenarioSet
    step_mm, duration_s : float, keyword-only
        Step size (0 < step ≤ stroke) and run length.
    options : MetricOptions, keyword-only
        The metric definitions (default the project's one set).
    chunk_size : int, keyword-only
        (design, scenario) pairs per chunk; the chunks are fixed by the pair
        count and this size alone, and the results do not depend on it.
    executor : concurrent.futures.Executor, keyword-only
        Where the chunks run; default a ``ProcessPoolExecutor`` over the
        cores, which is shut down after (a single chunk runs in this process).
        A given executor is left open.
    client : distributed.Client or str, keyword-only
        Run on a Dask cluster instead: a client (left open) or a scheduler
        address ``"tcp://HOST:PORT"`` (connected and closed here). Needs the
        ``cluster`` extra (``pip install 'pneusid[cluster]'``).
    progress : None, True or callable, keyword-only
        After each chunk, ``progress(done, total, chunk, seconds)``; True
        logs one line per chunk (:func:`pneusid._validate.progress`).

    Returns
    -------
    Evaluation

    Raises
    ------
    pneusid.errors.ParameterError
        No designs, designs of different orders within a chunk, ``u_limit``
        above 255, a bad step, duration or chunk size, both `executor` and
        `client`.
    pneusid.errors.ParameterTypeError
        A design, scenario set, executor or client of the wrong type.

    Examples
    --------
    >>> from pneusid.calibration import paper_gains
    >>> s = ScenarioSet(load_cases=[(10.0, "vertical")], n_draws=2)
    >>> res = evaluate_scenarios([paper_gains()], s, duration_s=1.0)
    >>> res.values("iae_mm_s").shape, res.n_faults.tolist()
    ((1, 2), [[0, 0]])
    """
    v.instance(scenarios, "scenarios", ScenarioSet)
    step = v.real(step_mm, "step_mm (mm)", minimum=0.0, maximum=STROKE_MM, include_minimum=False)
    r = single_step(step, duration_s=duration_s, ts_s=scenarios.rig.ts_s)
    v.instance(options, "options", MetricOptions)
    size = v.integer(chunk_size, "chunk_size", minimum=1)
    report = v.progress(progress, line=lambda done, total, chunk, seconds: (
        f"montecarlo: chunk {done}/{total} done ({len(chunk)} runs, {seconds:.2f} s)"))
    return evaluate_checked(designs, scenarios, r, step_mm=step, duration_s=float(duration_s), options=options,
                            chunk_size=size, executor=executor, client=client, progress=report)


def evaluate_checked(designs, scenarios: ScenarioSet, setpoint_mm: np.ndarray, *, step_mm: float,
                     duration_s: float, options: MetricOptions, chunk_size: int, executor=None, client=None,
                     progress=None) -> Evaluation:
    """:func:`evaluate_scenarios` on arguments already checked at a public edge.

    :func:`evaluate_scenarios` checks its own once; :func:`pneusid.tuning.robust`, which
    evaluates a batch of designs every generation, checks the step, run length, metric
    options and chunk size once (:class:`pneusid.tuning.RobustSettings`) and builds the
    setpoint once. The designs are converted (and their orders and ``u_limit`` checked) here,
    since every call brings new ones.

    Parameters
    ----------
    designs : sequence of PFCOController, Gains or (PfcDesign, ObserverDesign)
    scenarios : ScenarioSet
    setpoint_mm : ndarray, shape (n_samples,)
        The single step of `step_mm` over `duration_s` (:func:`pneusid.simulate.single_step`).
    step_mm, duration_s : float, keyword-only
        The step and run length the setpoint was built from (recorded in the conditions).
    options : MetricOptions, keyword-only
    chunk_size : int, keyword-only
    executor, client : keyword-only
        As :func:`evaluate_scenarios`.
    progress : callable or None, keyword-only
        ``progress(done, total, chunk, seconds)`` after each chunk.

    Returns
    -------
    Evaluation

    Raises
    ------
    pneusid.errors.ParameterError, pneusid.errors.ParameterTypeError
        Bad designs (as :func:`evaluate_scenarios`), or both `executor` and `client`.
    """
    law_all = _law_arrays(designs, "designs", ts_s=scenarios.rig.ts_s, where="the twin")
    n_designs = law_all.beta.size
    n_sc = len(scenarios)
    chunks = _chunks(n_designs * n_sc, chunk_size)
    all_sc = [scenarios.scenario(i) for i in range(n_sc)]

    def task(c: Chunk) -> _Task:
        pairs = np.arange(c.start, c.stop)
        d, s = np.divmod(pairs, n_sc)
        sc = [all_sc[i] for i in s.tolist()]
        return _Task(c, law_all.take(d), tuple(x.params for x in sc), tuple(x.seed for x in sc),
                     tuple(x.load_kg for x in sc), tuple(x.orientation for x in sc), setpoint_mm, options)

    pool, where, owned = executor_for(executor, client, len(chunks))
    t0 = time.perf_counter()
    results: list[_ChunkResult] = []
    try:
        if pool is None:
            for c in chunks:
                results.append(_run_chunk(task(c)))
                if progress:
                    progress(len(results), len(chunks), c, results[-1].seconds)
        else:
            futures = [pool.submit(_run_chunk, task(c)) for c in chunks]
            for fut in cf.as_completed(futures):
                results.append(fut.result())
                if progress:
                    progress(len(results), len(chunks), results[-1].chunk, results[-1].seconds)
    finally:
        if owned is not None:
            (owned.shutdown if isinstance(owned, cf.Executor) else owned.close)()
    results.sort(key=lambda res: res.chunk.index)
    fields = {}
    for name in results[0].metrics:
        arr = np.concatenate([res.metrics[name] for res in results]).reshape(n_designs, n_sc)
        arr.setflags(write=False)
        fields[name] = arr
    n_faults = np.concatenate([res.n_faults for res in results]).reshape(n_designs, n_sc)
    n_faults.setflags(write=False)
    if n_faults.any():
        warnings.warn(f"evaluate_scenarios: {int(np.count_nonzero(n_faults))} of {n_faults.size} runs had sensor "
                      "faults (commanded 0 there); see Evaluation.n_faults", SensorFaultWarning, stacklevel=3)
    conditions = {"step_mm": step_mm, "duration_s": duration_s, "chunk_size": chunk_size,
                  "n_chunks": len(chunks), "executor": where, "seconds": time.perf_counter() - t0,
                  "metric_definitions": options.describe(), "scenarios": scenarios.describe()}
    return Evaluation(StepMetrics(**fields), n_faults, scenarios, options, conditions)


# --------------------------------------------------------------------------- full command
@dataclass(frozen=True)
class FullCommand:
    """Every scenario pushed at full command: which a controller could settle, and an IAE bound.

    Attributes
    ----------
    reachable : ndarray of bool, shape (n_scenarios,)
        The rod enters the step's settling band at some sample.
    iae_lower_bound_mm_s : ndarray, shape (n_scenarios,)
        ``Ts · Σ_k max(r − y_full(k), 0)``: no controller whose command stays
        within ±255 has a smaller IAE, *if* full command is the fastest way up
        (valve A fully open fills chamber 1 fastest; chamber 2 is regulated) --
        a physical assumption, not a theorem.
    position_mm : ndarray, shape (n_scenarios, n_samples)
        The measured positions at full command.
    """

    reachable: np.ndarray
    iae_lower_bound_mm_s: np.ndarray
    position_mm: np.ndarray


def full_command(
    scenarios: ScenarioSet,
    *,
    step_mm: float = 100.0,
    duration_s: float = 5.0,
    options: MetricOptions = DEFAULT_METRIC_OPTIONS,
) -> FullCommand:
    """Push every scenario's twin at full command: reachable scenarios and the least IAE possible.

    Every twin starts from rest at 0 mm and gets u = +:data:`~pneusid.constants.PWM_LIMIT`
    (valve A fully open) for `duration_s`. A scenario is reachable when the
    measured position enters the settling band of the step (``step_mm · (1 −
    settling_threshold)``, the band of `options`) at some sample. A draw whose
    supply pressure is too low to lift the load against gravity and friction
    (10 kg vertical with the supply 10 % down) never gets there: its IAE is
    the same for every design (step · duration), so it says nothing about a
    tuning, and robust tuning leaves it out, counted (:func:`pneusid.tuning.robust`).

    Parameters
    ----------
    scenarios : ScenarioSet
    step_mm, duration_s : float, keyword-only
        As :func:`evaluate_scenarios`.
    options : MetricOptions, keyword-only
        Its ``settling_threshold`` sets the band; IAE by the rectangle rule.

    Returns
    -------
    FullCommand

    Examples
    --------
    >>> s = ScenarioSet(load_cases=[(0.0, "horizontal"), (10.0, "vertical")])
    >>> full_command(s, duration_s=2.0).reachable.tolist()
    [True, False]
    >>> res = full_command(s, duration_s=5.0)
    >>> res.reachable.tolist(), res.iae_lower_bound_mm_s.round(1).tolist()
    ([True, True], [..., 157.0])
    """
    v.instance(scenarios, "scenarios", ScenarioSet)
    step = v.real(step_mm, "step_mm (mm)", minimum=0.0, maximum=STROKE_MM, include_minimum=False)
    n = int(round(v.positive(duration_s, "duration_s (s)") / scenarios.rig.ts_s))
    v.instance(options, "options", MetricOptions)
    sc = [scenarios.scenario(i) for i in range(len(scenarios))]
    rig = BatchRig(tuple(x.params for x in sc), seeds=tuple(x.seed for x in sc))
    meas = rig.reset(load_kg=[x.load_kg for x in sc], orientation=[x.orientation for x in sc])
    Y = np.empty((rig.n_rigs, max(n, 1)))
    Y[:, 0] = meas.position_mm
    u = np.full(rig.n_rigs, float(PWM_LIMIT))
    for k in range(1, n):  # the readings of samples 1..n-1, as a run of n samples measures them
        Y[:, k] = rig.step_checked(u).position_mm
    reached = (Y >= step * (1.0 - options.settling_threshold)).any(axis=1)
    bound = rig.ts_s * np.maximum(step - Y, 0.0).sum(axis=1)
    return FullCommand(reachable=reached, iae_lower_bound_mm_s=bound, position_mm=Y)


# --------------------------------------------------------------------------- old names
#: Names this module's functions went by, kept for one release with a DeprecationWarning.
_RENAMED = {"evaluate": "evaluate_scenarios"}


def __getattr__(name: str):
    """An old name still works (PEP 562), warning with its new one."""
    return v.renamed_attribute(__name__, name, _RENAMED, globals())
