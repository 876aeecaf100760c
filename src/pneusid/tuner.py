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
:class:`Tuner` is the same computation keeping what a moved control leaves unchanged
(the twin, the map, designs and runs already seen), and :class:`TunerFigure` a figure
built once whose curves are redrawn alone: together they keep the response from a
moved control to the updated figure within the 150 ms a slider needs to feel live
(``benchmarks/bench_tuner.py``).

:func:`pneusid.tunerpanel.tuner_panel` wraps them in ipywidgets (a notebook cell, or ``pneusid app``
through Voilà); :func:`tuner_figure` draws a result.
"""

from __future__ import annotations

import os
import dataclasses
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pneusid import _validate as v
from pneusid.constants import ORIENTATIONS, STROKE_MM
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, run_step_metrics
from pneusid.observer import DEFAULT_DISTURBANCE_POLE, PAPER_OBSERVER_POLES
from pneusid.pfc import lam_value
from pneusid.reproduction import PAPER_LAM, PAPER_N1
from pneusid.robustness import MS_GUIDELINE

__all__ = ["TunerSettings", "TunerResult", "Tuner", "TunerFigure", "tune", "tuner_grid", "grid_choices",
           "tuner_figure", "write_tuned_gains", "write_tuned_header"]

#: The fields of :class:`TunerSettings` that make the design (the rest are the test it is put to).
_DESIGN_FIELDS = ("lam", "n1", "observer_poles", "offset_free", "disturbance_pole", "hold_band_mm",
                  "input_compensation")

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

    lam: float = PAPER_LAM
    n1: int = PAPER_N1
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

    def with_design_of(self, other: "TunerSettings") -> "TunerSettings":
        """These settings' load case, step and duration with the design of `other` (its λ, n1,
        observer and options): the same test of another design."""
        return dataclasses.replace(self, **{name: getattr(other, name) for name in _DESIGN_FIELDS})


@dataclass(frozen=True, eq=False)
class TunerResult:
    """What the tuner shows for one :class:`TunerSettings`.

    Attributes
    ----------
    settings : TunerSettings
    gains : pneusid.gains.Gains
        The design, gated (not forced: an unsafe design keeps its "unsafe" verdict).
    margins : pneusid.robustness.Margins
        :func:`pneusid.robustness.margins` of the PFC-O loop at the plant input
        (the loop the panel lists; ``gains.robustness`` is left empty); None from
        ``Tuner.tune(..., margins=False)``.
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
        :func:`pneusid.tuning.select` with rule "paper" (λ =
        :data:`pneusid.reproduction.PAPER_LAM`, Ms at most
        :data:`pneusid.robustness.MS_GUIDELINE`: the design notebook 03 selects) and
        "min_iae_no_overshoot" (None when no design of the grid passes).
    """

    settings: TunerSettings
    gains: object
    margins: object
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

    def metric_rows(self) -> list:
        """The listed step metrics: ``(field, label, twin, linear model, definition)`` per metric."""
        return [(key, label, getattr(self.twin_metrics, key), getattr(self.linear_metrics, key),
                 self.definitions[key]) for key, label in _METRICS.items()]

    def metrics_table(self) -> pd.DataFrame:
        """The listed step metrics of both runs, with the definition each used (:meth:`metric_rows`)."""
        return pd.DataFrame([{"metric": label, "twin": twin, "linear model": linear, "definition": definition}
                             for _, label, twin, linear, definition in self.metric_rows()])


def tuner_grid(model, *, observer_poles=PAPER_OBSERVER_POLES, step_mm: float = 100.0) -> pd.DataFrame:
    """The λ/n1 map of :func:`pneusid.tuning.tune_grid` for the tuner (n1 <= 30, 18 s steps).

    It depends on the model, the observer poles and the step only, so the
    panel computes it once per such change, not per moved λ.
    """
    from pneusid.tuning import tune_grid  # start-up time: the grid pulls in python-control

    return tune_grid(model, observer_poles=tuple(observer_poles), step_mm=abs(float(step_mm)),
                     chosen_lam=PAPER_LAM)


def grid_choices(grid: pd.DataFrame) -> tuple:
    """The paper's and the grid's choice of a :func:`tuner_grid`: ``(paper_choice, grid_choice)``.

    The paper's is notebook 03's selected design, ``select(grid, "paper",
    chosen_lam=PAPER_LAM, max_ms=MS_GUIDELINE)``; the grid's is the least IAE
    without overshoot. Each is ``(lam, n1)``, or None when no design of the grid passes.
    """
    return (_choice(grid, "paper", chosen_lam=PAPER_LAM, max_ms=MS_GUIDELINE),
            _choice(grid, "min_iae_no_overshoot"))


def _choice(grid: pd.DataFrame, rule: str, **options):
    from pneusid.errors import PneusidError  # start-up time, as tuner_grid
    from pneusid.tuning import select  # start-up time, as tuner_grid

    try:
        row = select(grid, rule, **options)
    except (PneusidError, ValueError):  # no design of the grid passes the gate
        return None
    return float(row["lam"]), int(row["n1"])


def _design(model, settings: TunerSettings):
    """The gated design, without the margins (:func:`_margins`: the figure does not need them)."""
    from pneusid.gains import design_gains  # start-up time: gains pulls in python-control

    return design_gains(model, provenance={"source": "pneusid tuner"}, margins=False, **settings.design_options())


def _margins(gains):
    """The margins of the PFC-O loop (only that loop: the panel lists no other)."""
    from pneusid.robustness import margins  # start-up time, as _design

    return margins(gains.design, gains.observer)


class _Recent:
    """The last few values computed, by key (least recently used dropped first)."""

    def __init__(self, size: int) -> None:
        self._size, self._items = size, OrderedDict()

    def get(self, key, make):
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        value = self._items[key] = make()
        if len(self._items) > self._size:
            self._items.popitem(last=False)
        return value

    def __contains__(self, key) -> bool:
        return key in self._items


class Tuner:
    """:func:`tune` for one model and twin, keeping what a moved control leaves unchanged.

    A moved λ changes the design and both runs, and nothing else: the twin (read
    and checked once), the λ/n1 map and its two choices (once per observer poles
    and step size) stay. A moved load case changes only the twin's run; going
    back to a setting seen before costs nothing. What it returns for a setting is
    what :func:`tune` returns for it (``tests/test_tuner.py`` compares them).

    Parameters
    ----------
    model : as :func:`tune`
    rig : pneusid.rig.Rig, path or None, keyword-only
        As :func:`tune` (read once; reset before each run).
    keep : int, keyword-only
        How many designs and runs are kept (the least recently used go first).

    Raises
    ------
    RigFileError
        A rig file that cannot be read (:func:`pneusid.rig.read_rig`).
    ParameterError
        `keep` below 1; from :meth:`tune`, as :func:`tune`.

    Examples
    --------
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> t = Tuner(PAPER_EQ1)
    >>> a = t.tune(TunerSettings(duration_s=1.0))
    >>> b = t.tune(TunerSettings(duration_s=1.0, load_kg=5.0))
    >>> a.gains is b.gains, a.linear is b.linear, a.twin is b.twin
    (True, True, False)
    """

    def __init__(self, model, *, rig=None, keep: int = 64) -> None:
        from pneusid.rig import PAPER_TWIN_FILE, Rig  # start-up time: the twin loads on first use

        if rig is None or isinstance(rig, (str, os.PathLike)):
            rig = Rig.from_file(PAPER_TWIN_FILE if rig is None else rig)
        self.model, self.rig = model, rig
        keep = v.integer(keep, "keep", minimum=1)
        self._designs, self._margins, self._runs = _Recent(keep), _Recent(keep), _Recent(keep)
        self._maps = _Recent(4)

    def kept(self, settings: TunerSettings) -> bool:
        """True when :meth:`tune` of `settings` finds its design and both runs kept (computes none)."""
        design_key, step_key = _keys(settings)
        return (design_key in self._designs and design_key in self._margins and ("linear", *step_key) in self._runs
                and ("twin", *step_key, settings.load_kg, settings.orientation) in self._runs)

    def choices(self, settings: TunerSettings) -> tuple:
        """:func:`grid_choices` of :meth:`grid`: ``(paper_choice, grid_choice)``."""
        return self._map(settings)[1:]

    def _map(self, settings: TunerSettings):
        def make():
            grid = tuner_grid(self.model, observer_poles=settings.observer_poles, step_mm=settings.step_mm)
            return (grid, *grid_choices(grid))

        return self._maps.get((settings.observer_poles, abs(settings.step_mm)), make)

    def tune(self, settings: TunerSettings, *, grid: pd.DataFrame | None = None,
             margins: bool = True) -> TunerResult:
        """As :func:`tune` (`grid` None: this tuner's map of the settings).

        `margins` False leaves ``TunerResult.margins`` None: the panel draws the figure, which
        needs none, before it computes them for the texts.
        """
        s = v.instance(settings, "settings", TunerSettings)
        design, linear, twin, loop = self.pieces(s)
        gains, linear, twin = design(), linear(), twin()
        margins = loop() if v.flag(margins, "margins") else None
        if grid is None:
            grid, paper_choice, grid_choice = self._map(s)
        else:
            paper_choice, grid_choice = grid_choices(grid)
        return TunerResult(
            settings=s, gains=gains, margins=margins, twin=twin[0], linear=linear[0],
            twin_metrics=twin[1], linear_metrics=linear[1],
            definitions={k: DEFAULT_METRIC_OPTIONS.definition(k) for k in _METRICS},
            grid=grid, paper_choice=paper_choice, grid_choice=grid_choice)

    def pieces(self, settings: TunerSettings) -> tuple:
        """The parts of :meth:`tune` -- the design, the linear model's run, the twin's, the
        margins -- as functions that compute each (or return it kept), in that order.

        :meth:`tune` calls them in turn; the panel calls them one at a time while it is idle, for
        the settings a next move likely reaches, so that moving there costs only the figure.
        """
        from pneusid.errors import ParameterError  # start-up time: the plants load on first use
        from pneusid.simulate import LinearPlant, single_step  # start-up time, as above

        s, rig = settings, self.rig
        design_key, step_key = _keys(s)

        def design():
            gains = self._designs.get(design_key, lambda: _design(self.model, s))
            if abs(rig.ts_s - gains.design.ts_s) > 1e-9 * gains.design.ts_s:
                raise ParameterError(f"rig: the twin samples at Ts = {rig.ts_s:g} s but the model at "
                                     f"Ts = {gains.design.ts_s:g} s; calibrate the twin at the model's sample time")
            return gains

        def setpoint():
            return single_step(s.step_mm, duration_s=s.duration_s, ts_s=rig.ts_s, initial_mm=s.start_mm)

        def linear():
            gains = design()
            return self._runs.get(("linear", *step_key), lambda: _run(
                gains, LinearPlant(gains.model, u_limit=gains.u_limit), setpoint(), s, name="linear"))

        def twin():
            return self._runs.get(("twin", *step_key, s.load_kg, s.orientation), lambda: _run(
                design(), rig, setpoint(), s, name="twin", load_kg=s.load_kg, orientation=s.orientation))

        def loop_margins():
            return self._margins.get(design_key, lambda: _margins(design()))

        return design, linear, twin, loop_margins


def _keys(s: TunerSettings) -> tuple:
    """What a design depends on, and what a run on the linear model does (the twin's adds the load case)."""
    design_key = tuple(sorted(s.design_options().items()))
    return design_key, (design_key, s.step_mm, s.start_mm, s.duration_s)


def _run(gains, plant, r, s: TunerSettings, *, name: str, load_kg: float = 0.0,
         orientation: str = ORIENTATIONS[0]):
    """One step of the settings on a plant, and its metrics."""
    from pneusid.simulate import closed_loop  # start-up time, as Tuner.tune

    log = closed_loop(gains.controller(allow_unsafe=True), plant, r, initial_position_mm=s.start_mm,
                      load_kg=load_kg, orientation=orientation, run_id=f"tuner-{name}",
                      reset_at_reading=s.start_mm != 0.0)  # as `pneusid simulate`: off rest, start at the reading
    return log, run_step_metrics(log, options=DEFAULT_METRIC_OPTIONS)


def tune(model, settings: TunerSettings = TunerSettings(), *, rig=None, grid: pd.DataFrame | None = None
         ) -> TunerResult:
    """Design, gate and simulate one setting of the tuner.

    Parameters
    ----------
    model : PolynomialModel, ModelFile, ArxResult or control.TransferFunction
        The identified model.
    settings : TunerSettings
    rig : pneusid.rig.Rig, path or None, keyword-only
        The twin (reset for each run); None: the shipped paper twin.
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

    See Also
    --------
    Tuner : the same, keeping what a moved control leaves unchanged (the panel's).

    Examples
    --------
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> r = tune(PAPER_EQ1, TunerSettings(lam=0.95, n1=2, duration_s=2.0))
    >>> r.safe, r.paper_choice
    (True, (0.95, 2))
    """
    return Tuner(model, rig=rig, keep=1).tune(settings, grid=grid)


class TunerFigure:
    """The tuner's figure, kept: built once, then only what a moved control changes is redrawn.

    A full draw of the figure (axes, ticks, labels, the λ/n1 heat map and its colour bar)
    is most of the time from a moved control to the updated panel, and almost all of it
    is the same from one λ to the next. So the figure is drawn in full only when what
    it shows behind the curves changes -- the λ/n1 map (new observer poles or step size),
    the time span, the position range -- and kept as a background (Agg's
    ``copy_from_bbox``); a moved λ, n1 or load case restores that background and draws
    only the changing artists on it (the curves and the current point: matplotlib's
    blitting). Matplotlib and not a widget-native plot (bqplot, which would send the
    arrays and let the browser draw): measured by ``benchmarks/bench_tuner.py``, the
    blitted update with its PNG is 10-20 % of a move to a new design (the design,
    its margins and the two runs take the rest), the most another plot could save,
    which does not pay for a second plotting library and a browser-side extension
    that Voilà must serve; and the same code draws the static figure a notebook saves.

    Parameters
    ----------
    dpi : float, keyword-only
        Resolution of the live view (dots per inch; the figure is 11 × 5.5 in).

    Attributes
    ----------
    figure : matplotlib.figure.Figure
        Top left: position (setpoint, twin, linear model); bottom left: command;
        right: IAE over λ and n1 of the designs that pass the gate (blank: refused),
        with the paper's choice (square), the grid's (triangle) and the current
        point (cross).
    full_draws : int
        How many times the whole figure was drawn (the rest were blitted).

    Examples
    --------
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> fig = TunerFigure()
    >>> fig.update(tune(PAPER_EQ1, TunerSettings(duration_s=1.0)))
    >>> fig.png()[:4], fig.full_draws
    (b'\\x89PNG', 1)
    """

    def __init__(self, *, dpi: float = 72.0) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # no pyplot: no backend, no global state
        from matplotlib.figure import Figure  # as above

        self.figure = fig = Figure(figsize=(11, 5.5), dpi=v.positive(dpi, "dpi"))
        self._canvas = FigureCanvasAgg(fig)
        gs = fig.add_gridspec(2, 2, width_ratios=(1.5, 1))
        self._ax_y, self._ax_u = ax_y, ax_u = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0])
        self._ax_g = ax_g = fig.add_subplot(gs[:, 1])
        line = dict(animated=True)
        self._setpoint, = ax_y.plot([], [], color="0.5", ls=":", lw=1.2, label="setpoint", **line)
        self._y_twin, = ax_y.plot([], [], color="k", lw=1.3, label="twin", **line)
        self._y_lin, = ax_y.plot([], [], color="tab:orange", lw=1.1, ls="--", label="linear model", **line)
        self._u_twin, = ax_u.plot([], [], color="k", lw=0.9, label="twin", **line)
        self._u_lin, = ax_u.plot([], [], color="tab:orange", lw=0.9, ls="--", label="linear model", **line)
        ax_y.set(title="position: twin and linear model", ylabel="position (mm)")
        ax_u.set(title="command", xlabel="time (s)", ylabel="u (PWM counts)")
        # one legend for both, below them: inside an axes the curves, drawn after the
        # kept background, would cover it
        fig.legend(handles=[self._setpoint, self._y_twin, self._y_lin], loc="lower left", ncol=3, fontsize=8,
                   bbox_to_anchor=(0.07, 0.0), frameon=False)
        self._image = ax_g.imshow(np.full((1, 1), np.nan), origin="lower", aspect="auto", cmap="viridis",
                                  interpolation="nearest")
        fig.colorbar(self._image, ax=ax_g, label="IAE (mm·s), designs passing the gate")
        mark = dict(ms=9, mfc="none", mec="magenta", mew=1.8, ls="none")
        self._paper, = ax_g.plot([], [], marker="s", label="paper's choice", **mark)
        self._best, = ax_g.plot([], [], marker="^", label="grid's choice (least IAE, no overshoot)", **mark)
        self._current, = ax_g.plot([], [], marker="x", ms=10, color="tab:red", mew=2, ls="none",
                                   label="current", animated=True)
        ax_g.set(title="λ/n1 grid", xlabel="λ (reference-trajectory factor per sample)", ylabel="n1 (samples)")
        ax_g.legend(fontsize=7, loc="upper left")
        # The titles stay: drawing a changed text costs more than all the curves (glyph
        # layout and rendering), so λ, n1, the verdict and the load case go in
        # :meth:`caption`, which the panel shows above the figure as HTML.
        self._animated = ((ax_y, (self._setpoint, self._y_twin, self._y_lin)),
                          (ax_u, (self._u_twin, self._u_lin)), (ax_g, (self._current,)))
        # a fixed layout, not tight_layout: it measures every text and costs more than the drawing
        fig.subplots_adjust(left=0.07, right=0.97, bottom=0.16, top=0.94, wspace=0.25, hspace=0.35)
        self._grid = self._key = self._background = self._y_range = None
        self.full_draws = 0

    def update(self, result: TunerResult) -> None:
        """Show `result`: a full draw when the background changes, else the changing artists only."""
        if self._prepare(result) or self._background is None:
            self._canvas.draw()  # everything but the animated artists
            self._background = self._canvas.copy_from_bbox(self.figure.bbox)
            self.full_draws += 1
        else:
            self._canvas.restore_region(self._background)
        for ax, artists in self._animated:
            for artist in artists:
                ax.draw_artist(artist)

    def _prepare(self, result: TunerResult) -> bool:
        """Set every artist's data, and the grid and limits when they change (then True: the
        background must be drawn again); nothing is drawn here."""
        s = result.settings
        tw, li = result.twin, result.linear
        t = tw.time_s
        self._setpoint.set_data(t, tw.setpoint_mm)
        self._y_twin.set_data(t, tw.position_mm)
        self._y_lin.set_data(li.time_s, li.position_mm)
        self._u_twin.set_data(t, tw.u_pwm)
        self._u_lin.set_data(li.time_s, li.u_pwm)
        self._current.set_data([s.lam], [s.n1])
        y_range = self._position_range(result)
        u_span = 1.08 * float(result.gains.u_limit)  # the command is saturated: its axis never moves
        key = (y_range, float(t[-1]), u_span)
        if key == self._key and result.grid is self._grid:
            return False
        if result.grid is not self._grid:
            self._show_grid(result)
        self._ax_y.set_xlim(0.0, float(t[-1]))
        self._ax_u.set_xlim(0.0, float(t[-1]))
        self._ax_y.set_ylim(*y_range)
        self._ax_u.set_ylim(-u_span, u_span)
        self._key, self._y_range = key, y_range
        return True

    def png(self) -> bytes:
        """The figure as shown, as PNG bytes (unfiltered rows, fast zlib: it is re-sent on every change).

        Written here rather than by Pillow (``Image.save(format="png")``), which tries
        adaptive filters on every row and takes four times as long for the same size
        on this mostly white figure; the bytes are a plain RGBA PNG any viewer reads.
        """
        import struct  # only when a figure is sent
        import zlib  # as above

        rgba = np.asarray(self._canvas.buffer_rgba())
        h, w, _ = rgba.shape
        rows = np.empty((h, 1 + 4 * w), dtype=np.uint8)
        rows[:, 0] = 0  # filter type 0 ("none") before each row
        rows[:, 1:] = rgba.reshape(h, -1)

        def chunk(tag: bytes, data: bytes) -> bytes:
            return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

        return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(rows.tobytes(), 1)) + chunk(b"IEND", b""))

    @staticmethod
    def caption(result: TunerResult) -> str:
        """What the curves show: the design, its verdict and the twin's load case, one line."""
        s = result.settings
        return (f"λ = {s.lam:g}, n1 = {s.n1} ({'safe' if result.safe else 'UNSAFE'}); "
                f"twin {s.orientation}, {s.load_kg:g} kg; step {s.step_mm:g} mm from {s.start_mm:g} mm")

    def _position_range(self, result: TunerResult) -> tuple:
        """The position axis: kept while the curves fit and fill half of it, else fitted anew."""
        s = result.settings
        curves = np.concatenate([result.twin.position_mm, result.linear.position_mm,
                                 [s.start_mm, s.start_mm + s.step_mm]])
        curves = np.clip(curves[np.isfinite(curves)], -STROKE_MM, 2 * STROKE_MM)  # an unstable run: clipped
        lo, hi = float(curves.min()), float(curves.max())
        if self._y_range is not None:
            a, b = self._y_range
            if a <= lo and hi <= b and hi - lo >= 0.5 * (b - a):
                return a, b
        pad = max(0.08 * (hi - lo), 1.0)
        unit = 10.0 ** np.floor(np.log10(hi - lo + 2 * pad)) / 10  # round outward to a tidy value
        return float(np.floor((lo - pad) / unit) * unit), float(np.ceil((hi + pad) / unit) * unit)

    def _show_grid(self, result: TunerResult) -> None:
        g = result.grid
        table = g.pivot(index="n1", columns="lam", values="iae_mm_s")
        passed = g.pivot(index="n1", columns="lam", values="gate_pass").astype(bool)
        z = np.where(passed.to_numpy(), table.to_numpy(dtype=float), np.nan)
        lams, n1s = table.columns.to_numpy(dtype=float), table.index.to_numpy(dtype=float)
        # imshow, not pcolormesh: the grid is regular
        dl, dn = (lams[1] - lams[0] if lams.size > 1 else 0.05), (n1s[1] - n1s[0] if n1s.size > 1 else 1.0)
        self._image.set_data(z)
        self._image.set_extent((lams[0] - dl / 2, lams[-1] + dl / 2, n1s[0] - dn / 2, n1s[-1] + dn / 2))
        finite = z[np.isfinite(z)]
        if finite.size:
            self._image.set_clim(float(finite.min()), float(finite.max()))
        for line, choice in ((self._paper, result.paper_choice), (self._best, result.grid_choice)):
            line.set_data(*(([choice[0]], [choice[1]]) if choice is not None else ([], [])))
        self._ax_g.set_xlim(lams[0] - dl / 2, lams[-1] + dl / 2)
        self._ax_g.set_ylim(n1s[0] - dn / 2, n1s[-1] + dn / 2)
        self._grid = g


def tuner_figure(result: TunerResult):
    """Draw a :class:`TunerResult` in a new :class:`TunerFigure`; return its figure.

    Parameters
    ----------
    result : TunerResult

    Returns
    -------
    matplotlib.figure.Figure
        As :attr:`TunerFigure.figure`, titled with :meth:`TunerFigure.caption`
        (``savefig`` draws every artist).
    """
    fig = TunerFigure()
    fig._prepare(result)  # the artists set, not drawn: whoever saves or shows the figure draws it once
    fig.figure.suptitle(TunerFigure.caption(result), fontsize=10)
    fig.figure.subplots_adjust(top=0.9)
    return fig.figure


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
