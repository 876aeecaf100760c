"""Interactive PFC-O tuning: one design's step on the twin and the model, its gate and margins.

What a control engineer reaches for when tuning by hand (a PID Tuner, a Control
System Designer): move λ or n1, see the step, the gate's verdict and the margins
at once. The computation is a pure function, :func:`tune`, of a frozen
:class:`TunerSettings`; it only composes the library (:func:`pneusid.gains.design_gains`
for the design, the gate and the margins; :func:`pneusid.simulate.closed_loop` on
:class:`pneusid.rig.Rig` and :class:`pneusid.simulate.LinearPlant`;
:func:`pneusid.metrics.run_step_metrics`; :func:`pneusid.tuning.tune_grid` and
:func:`pneusid.tuning.select` for the λ/n1 map), so what it shows is what
``pneusid design`` / ``pneusid simulate`` / ``pneusid tune`` compute for the same settings.

:func:`pneusid.tunerpanel.tuner_panel` wraps it in ipywidgets (a notebook cell, or ``pneusid app``
through Voilà); :func:`tuner_figure` draws a result.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pneusid import _validate as v
from pneusid.constants import ORIENTATIONS, STROKE_MM
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, run_step_metrics
from pneusid.observer import DEFAULT_DISTURBANCE_POLE, PAPER_OBSERVER_POLES
from pneusid.pfc import lam_value

__all__ = ["TunerSettings", "TunerResult", "tune", "tuner_grid", "tuner_figure",
           "write_tuned_gains", "write_tuned_header"]

#: Metrics the panel lists, with their labels.
_METRICS = {
    "rise_time_s": "rise time", "settling_time_s": "settling time", "overshoot_percent": "overshoot",
    "steady_state_error_percent": "steady-state error", "iae_mm_s": "IAE",
}


@dataclass(frozen=True)
class TunerSettings:
    """Everything the tuner's controls set.

    Attributes
    ----------
    lam : float
        Reference-trajectory factor, 0 < λ < 1 (eqs. 7-12).
    n1 : int
        Coincidence point, samples (>= 1).
    observer_poles : tuple of float
        eig(A - Kob C); default the paper's.
    offset_free : bool
        The offset-free PFC-O (a disturbance observer).
    disturbance_pole : float
        Pole of the disturbance estimate (with `offset_free`).
    hold_band_mm : float
        Valves shut while |r - y| is below it (mm); 0: off.
    input_compensation : bool
        Invert the model's operating point and input map on the command.
    load_kg : float
        Load on the rod of the twin (kg), >= 0 (the panel offers the paper's
        load cases, :data:`pneusid.cases.LOADS_KG`).
    orientation : {"horizontal", "vertical"}
    step_mm : float
        Step size (mm, either sign); start + step must stay inside the stroke.
    start_mm : float
        Rod position at t = 0 (mm).
    duration_s : float
        Simulated time (s).
    """

    lam: float = 0.95
    n1: int = 2
    observer_poles: tuple = tuple(PAPER_OBSERVER_POLES)
    offset_free: bool = False
    disturbance_pole: float = DEFAULT_DISTURBANCE_POLE
    hold_band_mm: float = 0.0
    input_compensation: bool = False
    load_kg: float = 0.0
    orientation: str = ORIENTATIONS[0]
    step_mm: float = 100.0
    start_mm: float = 0.0
    duration_s: float = 5.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: store the checked, converted values
        set_(self, "lam", lam_value(self.lam))
        set_(self, "n1", v.integer(self.n1, "n1", minimum=1))
        set_(self, "observer_poles", tuple(float(p) for p in v.vector(self.observer_poles, "observer_poles")))
        set_(self, "offset_free", v.flag(self.offset_free, "offset_free"))
        set_(self, "input_compensation", v.flag(self.input_compensation, "input_compensation"))
        set_(self, "disturbance_pole", v.real(self.disturbance_pole, "disturbance_pole", minimum=0.0,
                                              maximum=1.0, include_maximum=False))
        set_(self, "hold_band_mm", v.real(self.hold_band_mm, "hold_band_mm", minimum=0.0))
        set_(self, "load_kg", v.real(self.load_kg, "load_kg", minimum=0.0))
        set_(self, "orientation", v.choice(self.orientation, "orientation", ORIENTATIONS))
        set_(self, "start_mm", v.real(self.start_mm, "start_mm", minimum=0.0, maximum=STROKE_MM))
        set_(self, "step_mm", v.real(self.step_mm, "step_mm"))
        set_(self, "duration_s", v.positive(self.duration_s, "duration_s", maximum=60.0))
        if self.step_mm == 0.0:
            from pneusid.errors import ParameterError  # only on the error path

            raise ParameterError("step_mm must not be 0 mm: a step of size 0 has no step metrics")
        if not 0.0 <= self.start_mm + self.step_mm <= STROKE_MM:
            from pneusid.errors import ParameterError  # only on the error path

            raise ParameterError(
                f"start_mm {self.start_mm:g} with step_mm {self.step_mm:g} puts the setpoint at "
                f"{self.start_mm + self.step_mm:g} mm, outside the cylinder's 0..{STROKE_MM:g} mm stroke")

    def design_options(self) -> dict:
        """The keyword arguments of :func:`pneusid.gains.design_gains` these settings give."""
        return dict(lam=self.lam, n1=self.n1, observer_poles=self.observer_poles,
                    disturbance_observer=self.offset_free, disturbance_pole=self.disturbance_pole,
                    hold_band_mm=self.hold_band_mm, input_compensation=self.input_compensation)


@dataclass(frozen=True, eq=False)
class TunerResult:
    """What the tuner shows for one :class:`TunerSettings`.

    Attributes
    ----------
    settings : TunerSettings
    gains : pneusid.gains.Gains
        The design, gated (not forced: an unsafe design keeps its "unsafe" verdict).
    twin, linear : pneusid.logs.RunLog
        The step on the rig twin (with the load case) and on the linear model
        (an unsafe design is still simulated, so its step can be seen).
    twin_metrics, linear_metrics : pneusid.metrics.StepMetrics
        :func:`pneusid.metrics.run_step_metrics` of each run.
    definitions : dict of str to str
        The definition each listed metric used (``MetricOptions.definition``).
    grid : pandas.DataFrame
        :func:`tuner_grid` (λ/n1 map of the settings' observer poles and step).
    paper_choice, grid_choice : tuple (lam, n1) or None
        :func:`pneusid.tuning.select` with rule "paper" and "min_iae_no_overshoot"
        (None when no design of the grid passes).
    """

    settings: TunerSettings
    gains: object
    twin: object
    linear: object
    twin_metrics: object
    linear_metrics: object
    definitions: dict
    grid: pd.DataFrame
    paper_choice: tuple | None
    grid_choice: tuple | None

    @property
    def safe(self) -> bool:
        """True when the design gate passed."""
        return self.gains.safe

    @property
    def reasons(self) -> tuple:
        """The gate's reasons for refusing (empty when safe)."""
        return tuple(self.gains.verdict.reasons)

    @property
    def margins(self):
        """:class:`pneusid.robustness.Margins` of the PFC-O loop at the plant input."""
        return self.gains.robustness["pfc-o"]

    def verdict_text(self) -> str:
        """One line: "safe" or "unsafe: <reasons>" with the design's label."""
        if self.safe:
            return f"safe: {self.gains.label}"
        return f"unsafe, refused by the design gate: {'; '.join(self.reasons)}"

    def margins_text(self) -> str:
        """GM, PM, delay margin and Ms of the PFC-O loop, one line."""
        m = self.margins
        return (f"GM {m.gain_margin_db:.2f} dB, PM {m.phase_margin_deg:.1f}°, "
                f"delay margin {m.delay_margin_samples:.2f} samples, Ms {m.ms:.3f}")

    def metrics_table(self) -> pd.DataFrame:
        """The listed step metrics of both runs, with the definition each used."""
        rows = [{"metric": label, "twin": getattr(self.twin_metrics, key),
                 "linear model": getattr(self.linear_metrics, key), "definition": self.definitions[key]}
                for key, label in _METRICS.items()]
        return pd.DataFrame(rows)


def tuner_grid(model, *, observer_poles=PAPER_OBSERVER_POLES, step_mm: float = 100.0) -> pd.DataFrame:
    """The λ/n1 map of :func:`pneusid.tuning.tune_grid` for the tuner (n1 <= 30, 18 s steps).

    It depends on the model, the observer poles and the step only, so the
    panel computes it once per such change, not per moved λ.
    """
    from pneusid.tuning import tune_grid  # start-up time: the grid pulls in python-control

    return tune_grid(model, observer_poles=tuple(observer_poles), step_mm=abs(float(step_mm)))


def _choice(grid: pd.DataFrame, rule: str):
    from pneusid.errors import PneusidError  # start-up time, as tuner_grid
    from pneusid.tuning import select  # start-up time, as tuner_grid

    try:
        row = select(grid, rule)
    except (PneusidError, ValueError):  # no design of the grid passes the gate
        return None
    return float(row["lam"]), int(row["n1"])


def _design(model, settings: TunerSettings, *, force: bool = False):
    from pneusid.gains import design_gains  # start-up time: gains pulls in python-control

    return design_gains(model, force=force, provenance={"source": "pneusid tuner"}, **settings.design_options())


def tune(model, settings: TunerSettings = TunerSettings(), *, rig=None, grid: pd.DataFrame | None = None
         ) -> TunerResult:
    """Design, gate and simulate one setting of the tuner.

    Parameters
    ----------
    model : PolynomialModel, ModelFile, ArxResult or control.TransferFunction
        The identified model.
    settings : TunerSettings
    rig : pneusid.rig.Rig, path or None, keyword-only
        The twin (a fresh one is reset for each run); None: the shipped paper twin.
    grid : pandas.DataFrame or None, keyword-only
        A :func:`tuner_grid` to reuse; None: computed here.

    Returns
    -------
    TunerResult

    Raises
    ------
    ParameterError
        Bad settings (named), or a twin whose sample time is not the design's.
    DesignError
        The observer cannot be placed.

    Examples
    --------
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> r = tune(PAPER_EQ1, TunerSettings(lam=0.95, n1=2, duration_s=2.0))
    >>> r.safe, r.paper_choice
    (True, (0.95, 2))
    """
    from pneusid.errors import ParameterError  # start-up time: the twin and the plants load on first use
    from pneusid.rig import PAPER_TWIN_FILE, Rig  # start-up time, as above
    from pneusid.simulate import LinearPlant, closed_loop, single_step  # start-up time, as above

    settings = v.instance(settings, "settings", TunerSettings)
    if rig is None or isinstance(rig, (str, os.PathLike)):
        rig = Rig.from_file(PAPER_TWIN_FILE if rig is None else rig)
    gains = _design(model, settings)
    if abs(rig.ts_s - gains.design.ts_s) > 1e-9 * gains.design.ts_s:
        raise ParameterError(f"rig: the twin samples at Ts = {rig.ts_s:g} s but the model at "
                             f"Ts = {gains.design.ts_s:g} s; calibrate the twin at the model's sample time")
    r = single_step(settings.step_mm, duration_s=settings.duration_s, ts_s=rig.ts_s, initial_mm=settings.start_mm)
    from_rest = settings.start_mm == 0.0  # as `pneusid simulate`: elsewhere start at the first reading
    runs = {}
    for name, plant, load in (("twin", rig, settings.load_kg), ("linear", LinearPlant(gains.model, u_limit=gains.u_limit), 0.0)):
        runs[name] = closed_loop(gains.controller(allow_unsafe=True), plant, r,
                                 initial_position_mm=settings.start_mm, load_kg=load,
                                 orientation=settings.orientation if name == "twin" else ORIENTATIONS[0],
                                 run_id=f"tuner-{name}", reset_at_reading=not from_rest)
    options = DEFAULT_METRIC_OPTIONS
    if grid is None:
        grid = tuner_grid(model, observer_poles=settings.observer_poles, step_mm=settings.step_mm)
    return TunerResult(
        settings=settings, gains=gains, twin=runs["twin"], linear=runs["linear"],
        twin_metrics=run_step_metrics(runs["twin"], options=options),
        linear_metrics=run_step_metrics(runs["linear"], options=options),
        definitions={k: options.definition(k) for k in _METRICS},
        grid=grid, paper_choice=_choice(grid, "paper"), grid_choice=_choice(grid, "min_iae_no_overshoot"))


def tuner_figure(result: TunerResult, fig=None):
    """Draw a :class:`TunerResult`: position and command of both runs, and the λ/n1 map.

    Parameters
    ----------
    result : TunerResult
    fig : matplotlib.figure.Figure or None
        Drawn into (cleared first); None: a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Top left: position (twin, linear model, setpoint); bottom left: command;
        right: IAE over λ and n1 of the designs that pass the gate (blank: refused),
        with the paper's choice (square), the grid's (triangle) and the current point (cross).
    """
    from matplotlib.figure import Figure  # no pyplot: no backend, no global state

    if fig is None:
        fig = Figure(figsize=(11, 5.5))
    fig.clear()
    gs = fig.add_gridspec(2, 2, width_ratios=(1.5, 1))
    ax_y, ax_u = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0])
    ax_g = fig.add_subplot(gs[:, 1])
    s = result.settings
    tw, li = result.twin, result.linear
    ax_y.plot(tw.time_s, tw.setpoint_mm, color="0.5", ls=":", lw=1.2, label="setpoint")
    ax_y.plot(tw.time_s, tw.position_mm, color="k", lw=1.3, label=f"twin ({s.orientation}, {s.load_kg:g} kg)")
    ax_y.plot(li.time_s, li.position_mm, color="tab:orange", lw=1.1, ls="--", label="linear model")
    status = "safe" if result.safe else "UNSAFE"
    ax_y.set(title=f"λ = {s.lam:g}, n1 = {s.n1} ({status}): position", ylabel="position (mm)")
    ax_y.legend(fontsize=8, loc="best")
    ax_u.plot(tw.time_s, tw.u_pwm, color="k", lw=0.9, label="twin")
    ax_u.plot(li.time_s, li.u_pwm, color="tab:orange", lw=0.9, ls="--", label="linear model")
    ax_u.set(title="command", xlabel="time (s)", ylabel="u (PWM counts)")
    g = result.grid
    table = g.pivot(index="n1", columns="lam", values="iae_mm_s")
    passed = g.pivot(index="n1", columns="lam", values="gate_pass").astype(bool)
    z = np.where(passed.to_numpy(), table.to_numpy(dtype=float), np.nan)
    lams, n1s = table.columns.to_numpy(dtype=float), table.index.to_numpy(dtype=float)
    # imshow, not pcolormesh: the grid is regular and the panel redraws it on every moved control
    dl, dn = (lams[1] - lams[0] if lams.size > 1 else 0.05), (n1s[1] - n1s[0] if n1s.size > 1 else 1.0)
    mesh = ax_g.imshow(z, origin="lower", aspect="auto", cmap="viridis", interpolation="nearest",
                       extent=(lams[0] - dl / 2, lams[-1] + dl / 2, n1s[0] - dn / 2, n1s[-1] + dn / 2))
    fig.colorbar(mesh, ax=ax_g, label="IAE (mm·s), designs passing the gate")
    for choice, marker, label in ((result.paper_choice, "s", "paper's choice"),
                                  (result.grid_choice, "^", "grid's choice (least IAE, no overshoot)")):
        if choice is not None:
            ax_g.plot(*choice, marker=marker, ms=9, mfc="none", mec="magenta", mew=1.8, ls="none", label=label)
    ax_g.plot(s.lam, s.n1, marker="x", ms=10, color="tab:red", mew=2, ls="none", label="current")
    ax_g.set(title="λ/n1 grid", xlabel="λ", ylabel="n1 (samples)")
    ax_g.legend(fontsize=7, loc="upper left")
    # a fixed layout, not tight_layout: it measures every text and costs more than the drawing
    fig.subplots_adjust(left=0.07, right=0.97, bottom=0.1, top=0.94, wspace=0.25, hspace=0.35)
    return fig


def write_tuned_gains(model, settings: TunerSettings, path, *, force: bool = False,
                      model_file=None):
    """Write the gains of `settings` through the gate of ``pneusid design``.

    Parameters
    ----------
    model : as :func:`tune`
    settings : TunerSettings
    path : path-like
        The gains JSON to write (atomically).
    force : bool, keyword-only
        Write a design the gate refuses, marked unsafe (``pneusid design --force``).
    model_file : path-like or None, keyword-only
        Recorded (hashed) in the provenance.

    Returns
    -------
    Path

    Raises
    ------
    UnsafeDesignError
        The gate refuses the design and `force` is False; the message gives the reasons.
    """
    from pneusid.errors import UnsafeDesignError  # start-up time, as _design
    from pneusid.gains import design_gains, write_gains  # start-up time, as _design

    settings = v.instance(settings, "settings", TunerSettings)
    provenance = {"source": "pneusid tuner"}
    if model_file is not None:
        provenance["model_file"] = Path(model_file)
    gains = design_gains(model, force=v.flag(force, "force"), provenance=provenance, **settings.design_options())
    if not gains.safe and not gains.forced:
        raise UnsafeDesignError(f"design lambda = {settings.lam:g}, n1 = {settings.n1} refused: "
                                + "; ".join(gains.verdict.reasons) + "; tick force to write it marked unsafe")
    return write_gains(path, gains)


def write_tuned_header(gains_path, out_path) -> Path:
    """Write the C99 header of a gains file (:func:`pneusid.codegen.write_c_header`; it refuses an unsafe one)."""
    from pneusid.codegen import write_c_header  # start-up time: codegen pulls in jinja2

    return write_c_header(gains_path, out_path)
