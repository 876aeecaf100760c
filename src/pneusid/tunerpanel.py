"""The tuner as an ipywidgets panel: a notebook cell, or the page ``pneusid app`` serves.

Kept apart from :mod:`pneusid.tuner` so that the computation (and the core library)
needs no ipywidgets: the controls only build a :class:`pneusid.tuner.TunerSettings`
and show what :func:`pneusid.tuner.tune` returns.
"""

from __future__ import annotations

import asyncio
import dataclasses
import html
from pathlib import Path

from pneusid.constants import ORIENTATIONS, STROKE_MM
from pneusid.errors import PneusidError
from pneusid.metrics import format_metric
from pneusid.cases import LOADS_KG
from pneusid.tuner import Tuner, TunerFigure, TunerSettings, write_tuned_gains, write_tuned_header

__all__ = ["APP_NOTEBOOK", "APP_ENV", "TunerPanel", "tuner_panel", "app_panel"]

#: The notebook ``pneusid app`` serves through Voilà (package data).
APP_NOTEBOOK = Path(__file__).parent / "templates" / "tuner_app.ipynb"

#: Idle time after an update before the panel computes the designs a next move likely reaches (s).
PREFETCH_DELAY_S = 0.05
#: Pause between two pieces of that idle work (s), in which a moved control is taken first.
PREFETCH_GAP_S = 0.02

#: Environment variables through which ``pneusid app`` hands its files to the served kernel.
APP_ENV = {"model": "PNEUSID_APP_MODEL", "rig": "PNEUSID_APP_RIG", "output_dir": "PNEUSID_APP_OUTPUT_DIR"}


class TunerPanel:
    """Controls, figure and texts of the tuner; see :func:`tuner_panel`."""

    def __init__(self, model, *, rig=None, model_file=None, output_dir: Path = Path("."),
                 start: TunerSettings | None = None):
        import ipywidgets as w  # a heavy optional dependency (the notebook extra)

        self.model, self.model_file = model, model_file
        self.tuner = Tuner(model, rig=rig)
        d = self.start = _start(self.tuner) if start is None else start
        lay = {"style": {"description_width": "150px"}, "layout": w.Layout(width="420px")}
        c = self.controls = {
            "lam": w.FloatSlider(value=d.lam, min=0.05, max=0.99, step=0.05, readout_format=".2f",
                                 description="λ (grid steps)", continuous_update=False, **lay),
            "lam_free": w.BoundedFloatText(value=d.lam, min=0.001, max=0.999, step=0.001, description="λ (free)", **lay),
            "n1": w.IntSlider(value=d.n1, min=1, max=30, description="n1 (samples)", continuous_update=False, **lay),
            "observer_poles": w.Text(value=", ".join(f"{p:g}" for p in d.observer_poles),
                                     description="observer poles", continuous_update=False, **lay),
            "offset_free": w.Checkbox(value=d.offset_free, description="offset-free (disturbance observer)", **lay),
            "disturbance_pole": w.BoundedFloatText(value=d.disturbance_pole, min=0.0, max=0.999, step=0.01,
                                                   description="disturbance pole", **lay),
            "hold_band_mm": w.BoundedFloatText(value=d.hold_band_mm, min=0.0, max=5.0, step=0.05,
                                               description="hold band (mm)", **lay),
            "input_compensation": w.Checkbox(value=d.input_compensation, description="input compensation", **lay),
            "load_kg": w.Dropdown(options=list(LOADS_KG), value=d.load_kg,
                                  description="load (kg)", **lay),
            "orientation": w.Dropdown(options=list(ORIENTATIONS), value=d.orientation, description="orientation", **lay),
            "step_mm": w.BoundedFloatText(value=d.step_mm, min=-STROKE_MM, max=STROKE_MM, step=5.0,
                                          description="step (mm)", **lay),
            "start_mm": w.BoundedFloatText(value=d.start_mm, min=0.0, max=STROKE_MM, step=5.0,
                                           description="start (mm)", **lay),
        }
        for widget in c.values():
            widget.add_class("pneusid-tuner-control")
        self.verdict = w.HTML(layout=w.Layout(width="100%"))
        self.verdict.add_class("pneusid-tuner-verdict")
        # A kept figure sent as PNG bytes to an Image widget (see TunerFigure for why not ipympl
        # or bqplot): the same in JupyterLab and Voilà, no front-end extension to serve.
        self._figure = TunerFigure()
        self.caption = w.HTML()
        self.caption.add_class("pneusid-tuner-caption")
        self.figure = w.Image(format="png", layout=w.Layout(width="100%", max_width="1100px"))
        self.figure.add_class("pneusid-tuner-figure")
        self.path = w.Text(value=str(Path(output_dir) / "gains.json"), description="gains file", **lay)
        self.force = w.Checkbox(value=False, description="force: write an unsafe design, marked unsafe", **lay)
        self.write_button = w.Button(description="write gains.json", button_style="primary")
        self.header_button = w.Button(description="write C header")
        self.message = w.HTML()
        self.message.add_class("pneusid-tuner-message")
        self.write_button.on_click(lambda _: self.write_gains())
        self.header_button.on_click(lambda _: self.write_header())
        self.result = self.today = None
        self._syncing = False
        self._prefetching = 0  # the generation of the idle work queued (a newer update drops older work)
        c["lam"].observe(self._on_grid_lam, names="value")
        c["lam_free"].observe(self._on_change, names="value")
        for name, widget in c.items():
            if name not in ("lam", "lam_free"):
                widget.observe(self._on_change, names="value")
        actions = w.VBox([self.path, self.force, w.HBox([self.write_button, self.header_button]), self.message])
        self.widget = w.VBox([w.HBox([w.VBox(list(c.values())), w.VBox([self.verdict, actions])]),
                              self.caption, self.figure])
        self.widget.add_class("pneusid-tuner")
        self.update()

    # ------------------------------------------------------------------ state
    def settings(self) -> TunerSettings:
        """The :class:`TunerSettings` the controls show (ParameterError when one is bad)."""
        c = self.controls
        text = c["observer_poles"].value.replace(";", ",")
        try:
            poles = tuple(float(p) for p in text.split(",") if p.strip())
        except ValueError:
            raise PneusidError(f"observer poles must be numbers separated by commas; got {text!r}") from None
        return TunerSettings(lam=c["lam_free"].value, n1=c["n1"].value, observer_poles=poles,
                             offset_free=c["offset_free"].value, disturbance_pole=c["disturbance_pole"].value,
                             hold_band_mm=c["hold_band_mm"].value, input_compensation=c["input_compensation"].value,
                             load_kg=float(c["load_kg"].value), orientation=c["orientation"].value,
                             step_mm=c["step_mm"].value, start_mm=c["start_mm"].value,
                             duration_s=self.start.duration_s)  # no control: as the panel started

    def _on_grid_lam(self, change) -> None:
        if not self._syncing:  # the grid slider sets the free λ, which updates
            self.controls["lam_free"].value = round(float(change["new"]), 2)

    def _on_change(self, _change) -> None:
        self.update()

    def update(self) -> None:
        """Recompute from the controls and redraw the figure and texts.

        The figure goes first (a widget sends its new value as it is set), then the verdict,
        margins and metrics; today's design put to a new test -- a new load case -- is
        computed last, its column shown as pending until then.
        """
        try:
            s = self.settings()
            drawn = self.tuner.tune(s, margins=False)  # all the figure needs
        except (PneusidError, ValueError) as exc:
            self.result = None
            self.verdict.value = f'<b class="pneusid-tuner-error">not computed: {html.escape(str(exc))}</b>'
            return
        self._syncing = True
        try:
            grid_lam = min(max(round(s.lam / 0.05) * 0.05, 0.05), 0.95)
            if abs(self.controls["lam"].value - s.lam) > 1e-9:
                self.controls["lam"].value = grid_lam
        finally:
            self._syncing = False
        self._figure.update(drawn)
        self.figure.value = self._figure.png()
        self.caption.value = f"<b>{html.escape(TunerFigure.caption(drawn))}</b>"
        self.result = self.tuner.tune(s)  # the margins too, for the texts
        # today's design -- where the panel started -- put to the same test, for its metrics
        today = s.with_design_of(self.start)
        self.today = self.tuner.tune(today) if self.tuner.kept(today) else None
        self.verdict.value = self._texts()
        if self.today is None:
            try:
                self.today = self.tuner.tune(today)
            except (PneusidError, ValueError):  # a start the panel could not compute: its column stays empty
                pass
            else:
                self.verdict.value = self._texts()
        self._prefetch(s)

    def neighbours(self, s: TunerSettings) -> list:
        """The settings one move reaches from `s`: the λ slider one 0.05 step, n1 one step (a new
        design each), then the other load cases and the other mounting (the twin's run only)."""
        out = []
        other = [o for o in ORIENTATIONS if o != s.orientation]
        for change in ({"lam": round(s.lam - 0.05, 2)}, {"lam": round(s.lam + 0.05, 2)},
                       {"n1": s.n1 + 1}, {"n1": s.n1 - 1},
                       *({"load_kg": float(m)} for m in LOADS_KG if float(m) != s.load_kg),
                       *({"orientation": o} for o in other)):
            try:
                n = dataclasses.replace(s, **change)
            except PneusidError:  # beyond the range of λ or n1
                continue
            out.append(n)
            if "lam" not in change and "n1" not in change:  # a new test: today's design put to it too
                out.append(n.with_design_of(self.start))
        return list(dict.fromkeys(out))  # today's design may be the current one

    def _prefetch(self, s: TunerSettings) -> None:
        """While the kernel is idle, compute the designs and runs of :meth:`neighbours`, one piece per turn.

        A moved slider mostly goes one step: its design and runs are then kept already and
        the move costs only the figure. The pieces (:meth:`pneusid.tuner.Tuner.pieces`) run
        as callbacks of the kernel's event loop, one at a time, so a control moved meanwhile
        waits for one piece at most, and its update drops the rest. Without a running event
        loop (a script, a test) nothing is idle and nothing is queued.
        """
        self._prefetching += 1
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return
        generation = self._prefetching
        queue = [piece for n in self.neighbours(s) for piece in self.tuner.pieces(n)]

        def next_piece() -> None:
            if generation != self._prefetching or not queue:
                return
            try:
                queue.pop(0)()
            except (PneusidError, ValueError):  # refused here, so shown as refused when moved to
                pass
            # a pause, not call_soon: the kernel takes a few turns of the loop to read and
            # dispatch a message that arrived meanwhile, and it must come first
            loop.call_later(PREFETCH_GAP_S, next_piece)

        loop.call_later(PREFETCH_DELAY_S, next_piece)

    def _texts(self) -> str:
        r = self.result
        status = "SAFE" if r.safe else "UNSAFE"
        verdict = html.escape(r.verdict_text())
        today = ([None] * len(r.metric_rows()) if self.today is None
                 else [row[2] for row in self.today.metric_rows()])
        rows = "".join(
            f"<tr><td>{html.escape(label)}</td>"
            f"<td>{html.escape(format_metric(key, twin, definition=False))}</td>"
            f"<td>{html.escape(format_metric(key, linear, definition=False))}</td>"
            f"<td>{'…' if was is None else html.escape(format_metric(key, was, definition=False))}</td>"
            f"<td><i>{html.escape(definition)}</i></td></tr>"
            for (key, label, twin, linear, definition), was in zip(r.metric_rows(), today))
        t = self.start
        choices = (f"paper's choice λ = {r.paper_choice[0]:g}, n1 = {r.paper_choice[1]}" if r.paper_choice
                   else "paper's rule: no design passes")
        choices += ("; grid's choice (least IAE, no overshoot) "
                    f"λ = {r.grid_choice[0]:g}, n1 = {r.grid_choice[1]}" if r.grid_choice else "")
        return (f'<div><b class="pneusid-tuner-status" data-safe="{str(r.safe).lower()}">{status}</b> '
                f'<span class="pneusid-tuner-reasons">{verdict}</span><br>'
                f'<span class="pneusid-tuner-margins">{html.escape(r.margins_text())}</span><br>'
                f'<span>{html.escape(choices)}</span>'
                f'<table class="pneusid-tuner-metrics"><tr><th></th><th>twin</th><th>linear model</th>'
                f'<th>today\'s design (λ = {t.lam:g}, n1 = {t.n1}), twin</th>'
                f'<th>definition</th></tr>{rows}</table></div>')

    # ---------------------------------------------------------------- actions
    def write_gains(self):
        """Write the gains JSON (gated as ``pneusid design``; unsafe only with force); return the path or None."""
        try:
            path = write_tuned_gains(self.model, self.settings(), Path(self.path.value), force=self.force.value,
                                     model_file=self.model_file)
        except (PneusidError, OSError, ValueError) as exc:
            self.message.value = f'<span class="pneusid-tuner-refused">refused: {html.escape(str(exc))}</span>'
            return None
        self.message.value = f'<span class="pneusid-tuner-written">gains written to {html.escape(str(path))}</span>'
        return path

    def write_header(self):
        """Write the C header of the gains file (written first); return its path or None."""
        gains_path = self.write_gains()
        if gains_path is None:
            return None
        try:
            path = write_tuned_header(gains_path, Path(gains_path).with_suffix(".h"))
        except (PneusidError, OSError, ValueError) as exc:
            self.message.value = f'<span class="pneusid-tuner-refused">refused: {html.escape(str(exc))}</span>'
            return None
        self.message.value = f'<span class="pneusid-tuner-written">C header written to {html.escape(str(path))}</span>'
        return path


def _start(tuner: Tuner) -> TunerSettings:
    """Where the panel starts: notebook 03's selected design of the model (the paper's rule at
    :data:`pneusid.reproduction.PAPER_LAM`, :func:`pneusid.tuner.grid_choices`), else the paper's own."""
    default = TunerSettings()
    choice = tuner.choices(default)[0]
    return default if choice is None else TunerSettings(lam=choice[0], n1=choice[1])


def tuner_panel(model=None, *, rig=None, model_file=None, output_dir=".", start=None) -> TunerPanel:
    """The tuner as an ipywidgets panel; display ``.widget``.

    Parameters
    ----------
    model : as :func:`pneusid.tuner.tune`, or None
        None: the paper's eq. (1) model (:data:`pneusid.ident.modelfile.PAPER_EQ1`).
    rig : as :func:`pneusid.tuner.tune`, keyword-only
    model_file : path-like or None, keyword-only
        Recorded in the written gains' provenance.
    output_dir : path-like, keyword-only
        Default folder of the written gains JSON and C header.
    start : pneusid.tuner.TunerSettings or None, keyword-only
        What the controls show first (notebook 03 passes its selected design);
        None: the design notebook 03 selects for `model` by default, the paper's
        rule at λ = :data:`pneusid.reproduction.PAPER_LAM`
        (:func:`pneusid.tuner.grid_choices`).

    Returns
    -------
    TunerPanel
        ``.widget`` to display; ``.controls`` by name; ``.result`` the current
        :class:`pneusid.tuner.TunerResult`; ``.update()`` recomputes;
        ``.write_gains()`` / ``.write_header()`` as the buttons.

    Raises
    ------
    ModuleNotFoundError
        ipywidgets is not installed (``pip install pneusid[notebook]``).
    """
    if model is None:
        from pneusid.ident.modelfile import PAPER_EQ1  # only for the default model

        model = PAPER_EQ1
    return TunerPanel(model, rig=rig, model_file=model_file, output_dir=Path(output_dir), start=start)


def app_panel(environ) -> TunerPanel:
    """The panel of the ``pneusid app`` page, from the files named in `environ` (:data:`APP_ENV`).

    Parameters
    ----------
    environ : mapping of str to str
        ``os.environ`` of the served kernel: the model JSON (none: the paper's
        eq. (1)), the rig JSON (none: the shipped twin) and the output folder.

    Returns
    -------
    TunerPanel
    """
    model_file = environ.get(APP_ENV["model"]) or None
    rig = environ.get(APP_ENV["rig"]) or None
    model = None
    if model_file is not None:
        from pneusid.ident.modelfile import read_model  # only when a model file is named

        model = read_model(model_file)
    return tuner_panel(model, rig=rig, model_file=model_file, output_dir=environ.get(APP_ENV["output_dir"]) or ".")
