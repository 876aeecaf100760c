"""Measured closed-loop runs beside what the twin and the linear model predict.

A gains file is designed on a model and checked on the twin; what the rig does
with it is the test of both. :func:`check_run` takes a measured closed-loop log
(a raw log with a ``setpoint_mm`` column, read by :func:`pneusid.logs.read_log`),
replays its setpoint sequence with the same controller
(:meth:`pneusid.gains.Gains.controller`) in the one closed-loop simulation
(:func:`pneusid.simulate.closed_loop`) on the twin (:class:`pneusid.rig.Rig`
with the run's load and orientation) and on the linear model
(:class:`pneusid.simulate.LinearPlant`), both from the log's first reading,
and measures all three with the same step metrics
(:func:`pneusid.metrics.multistep_metrics`). :func:`check_figure` draws them.

The linear model carries no load: it predicts the run as identified (load-free),
whatever the run's load; the twin predicts it with the load.

A log produced by the same twin with the same gains is predicted sample for
sample (a round trip; ``tests/test_check_run.py``), so any difference on a real
rig is the rig's, not the replay's.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pneusid import _validate as v
from pneusid._files import save_figure
from pneusid.constants import ORIENTATIONS
from pneusid.errors import PneusidError
from pneusid.logs import RunLog, read_log
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, MetricOptions, multistep_metrics
from pneusid.rig import PAPER_TWIN_FILE, Rig, RigParameters
from pneusid.simulate import LinearPlant, closed_loop

__all__ = ["PREDICTIONS", "METRICS", "RunCheck", "check_run", "check_figure", "write_check_figure"]

#: The predictions of a check, in table order: the twin (with the run's load) and
#: the linear model (load-free).
PREDICTIONS: tuple[str, ...] = ("twin", "linear")

#: The step metrics set side by side (the :class:`pneusid.metrics.StepMetrics` fields
#: that describe the response and the command).
METRICS: tuple[str, ...] = ("overshoot_percent", "rise_time_s", "settling_time_s",
                            "steady_state_error_percent", "iae_mm_s", "peak_abs_u")


@dataclass(frozen=True, eq=False)
class RunCheck:
    """One measured closed-loop run beside its predictions.

    Attributes
    ----------
    measured : pneusid.logs.RunLog
        The measured run.
    predicted : dict of str to pneusid.logs.RunLog
        The replays, by :data:`PREDICTIONS` name ("twin", "linear").
    metrics : pandas.DataFrame
        One row per setpoint step and metric: ``step, r_from_mm, r_to_mm,
        metric, measured``, then per prediction its value and
        ``<prediction>_minus_measured``.
    errors : pandas.DataFrame
        One row per prediction: ``position_rms_mm``, ``position_max_mm``
        (largest |predicted − measured| position) and ``u_rms_pwm``,
        ``u_max_pwm`` (the same for the command).
    load_kg, orientation : float, str
        The run's load case, as replayed on the twin.
    label : str
        The run: its manifest id, else its file name.
    """

    measured: object
    predicted: dict
    metrics: pd.DataFrame
    errors: pd.DataFrame
    load_kg: float
    orientation: str
    label: str

    @property
    def exact(self) -> bool:
        """True when the twin's prediction equals the measured run sample for sample
        (position and command): a log of this twin with these gains."""
        return bool(self.errors.loc["twin", "position_max_mm"] == 0.0
                    and self.errors.loc["twin", "u_max_pwm"] == 0.0)


def _steps(log, options: MetricOptions) -> pd.DataFrame:
    return multistep_metrics(log.time_s, log.position_mm, log.setpoint_mm, u=log.u_pwm, options=options)


def check_run(log, gains, *, twin=None, load_kg: float | None = None, orientation: str | None = None,
              seed: int = 0, allow_unsafe: bool = False,
              options: MetricOptions = DEFAULT_METRIC_OPTIONS) -> RunCheck:
    """Replay a measured closed-loop run's setpoints on the twin and the linear model.

    Parameters
    ----------
    log : pneusid.logs.RunLog or path-like
        The measured run; must have a ``setpoint_mm`` column.
    gains : pneusid.gains.Gains
        The gains the run was made with (its controller and its linear model).
    twin : pneusid.rig.Rig, RigParameters, path-like or None, keyword-only
        The twin to predict with; a path is a rig file (``pneusid rig
        calibrate``); default the shipped twin :data:`pneusid.rig.PAPER_TWIN_FILE`.
    load_kg, orientation : keyword-only, optional
        The run's load case; default the manifest entry's, else 0 kg, horizontal.
        A value given that differs from the manifest's is refused.
    seed : int, keyword-only
        Seed of the twin's pressure-sensor noise (the controller reads the
        position only, so it moves no prediction).
    allow_unsafe : bool, keyword-only
        Replay a design the gate called unsafe (as :meth:`Gains.controller`).
    options : MetricOptions, keyword-only
        The step-metric definitions (default those of the load cases and the report).

    Returns
    -------
    RunCheck

    Raises
    ------
    PneusidError
        The log has no ``setpoint_mm`` column; the twin's sample time is not
        the design's or the log's; a load case disagreeing with the manifest.
    LogFormatError
        The log does not read.
    """
    if not isinstance(log, RunLog):
        log = read_log(log)
    label = log.run_id or Path(log.path).name
    r = log.setpoint_mm
    if r is None:
        raise PneusidError(f"{log.path}: no setpoint_mm column; a closed-loop run to check needs the "
                           "setpoints it followed")
    load_kg, orientation = _load_case(log, load_kg, orientation)
    seed = v.seed(seed)
    if isinstance(twin, Rig):
        rig = twin
    elif isinstance(twin, RigParameters):
        rig = Rig(twin, seed=seed)
    else:
        rig = Rig.from_file(PAPER_TWIN_FILE if twin is None else twin, seed=seed)
    for what, ts in (("the twin", rig.ts_s), (f"{log.path}", log.ts_s)):
        if not np.isclose(ts, gains.design.ts_s, rtol=1e-6, atol=0.0):
            raise PneusidError(f"{what} samples at Ts = {ts:g} s but the gains were designed at "
                               f"Ts = {gains.design.ts_s:g} s; a design runs at the sample time it was "
                               "designed for")
    y0 = float(log.position_mm[0])
    plants = {"twin": (rig, load_kg), "linear": (LinearPlant(gains.model, u_limit=gains.u_limit), 0.0)}
    predicted = {
        name: closed_loop(gains.controller(allow_unsafe=allow_unsafe), plant, r, initial_position_mm=y0,
                          load_kg=load, orientation=orientation, run_id=f"{_run_id(label)}-{name}",
                          seed=seed, reset_at_reading=True)
        for name, (plant, load) in plants.items()
    }
    measured = _steps(log, options)
    keys = ["step", "r_from_mm", "r_to_mm"]
    table = measured.melt(id_vars=keys, value_vars=list(METRICS), var_name="metric", value_name="measured")
    for name, run in predicted.items():
        steps = _steps(run, options)
        if len(steps) != len(measured):  # same setpoints from the same reading: same steps
            raise PneusidError(f"{label}: the {name} prediction has {len(steps)} steps, the run "
                               f"{len(measured)}")
        values = steps.melt(id_vars=keys, value_vars=list(METRICS), var_name="metric")["value"].to_numpy()
        table[name] = values
        table[f"{name}_minus_measured"] = values - table["measured"].to_numpy()
    y, u = log.position_mm, log.u_pwm
    errors = pd.DataFrame({
        name: {"position_rms_mm": float(np.sqrt(np.mean((run.position_mm - y) ** 2))),
               "position_max_mm": float(np.max(np.abs(run.position_mm - y))),
               "u_rms_pwm": float(np.sqrt(np.mean((run.u_pwm - u) ** 2))),
               "u_max_pwm": float(np.max(np.abs(run.u_pwm - u)))}
        for name, run in predicted.items()
    }).T
    return RunCheck(measured=log, predicted=predicted, metrics=table, errors=errors,
                    load_kg=load_kg, orientation=orientation, label=label)


def _run_id(label: str) -> str:
    stem = label[:-4] if label.endswith(".csv") else label
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in stem) or "run"


def _load_case(log, load_kg, orientation) -> tuple[float, str]:
    entry = log.entry
    if load_kg is not None:
        load_kg = v.real(load_kg, "load_kg", minimum=0.0)
        if entry is not None and entry.load_kg != load_kg:
            raise PneusidError(f"{log.path}: load_kg {load_kg:g} given, but its manifest entry "
                               f"{entry.id!r} says {entry.load_kg:g} kg")
    if orientation is not None:
        v.choice(orientation, "orientation", ORIENTATIONS)
        if entry is not None and entry.orientation != orientation:
            raise PneusidError(f"{log.path}: orientation {orientation!r} given, but its manifest entry "
                               f"{entry.id!r} says {entry.orientation!r}")
    if entry is not None:
        return entry.load_kg, entry.orientation
    return (0.0 if load_kg is None else load_kg), (orientation or ORIENTATIONS[0])


def check_figure(check: RunCheck):
    """The measured run and its predictions: position (with the setpoint) and command.

    Parameters
    ----------
    check : RunCheck

    Returns
    -------
    matplotlib.figure.Figure
        Two panels sharing the time axis: position (mm) and command (PWM counts).
    """
    from matplotlib.figure import Figure  # a figure without pyplot: no backend, no global state

    log = check.measured
    t = log.time_s
    fig = Figure(figsize=(8, 5.5))
    ax_y, ax_u = fig.subplots(2, 1, sharex=True)
    ax_y.plot(t, log.setpoint_mm, color="0.6", ls=":", lw=1, label="setpoint")
    ax_y.plot(t, log.position_mm, color="k", lw=1.4, label="measured")
    ax_u.plot(t, log.u_pwm, color="k", lw=1.0, label="measured")
    styles = {"twin": ("tab:blue", "--", f"twin ({check.load_kg:g} kg, {check.orientation})"),
              "linear": ("tab:orange", "-.", "linear model (load-free)")}
    for name, run in check.predicted.items():
        color, ls, text = styles[name]
        ax_y.plot(t, run.position_mm, color=color, ls=ls, lw=1, label=text)
        ax_u.plot(t, run.u_pwm, color=color, ls=ls, lw=0.8, label=text)
    ax_y.set(title=f"{check.label}: measured and predicted position", ylabel="position (mm)")
    ax_u.set(title="command", xlabel="time (s)", ylabel="u (PWM counts)")
    ax_y.legend(fontsize=7, loc="best")
    ax_u.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def write_check_figure(check: RunCheck, folder: str | os.PathLike) -> Path:
    """Write :func:`check_figure` of `check` as ``<label>.check.png`` into `folder` (created
    if needed, the file written atomically); returns its path."""
    target = Path(folder)
    target.mkdir(parents=True, exist_ok=True)
    return save_figure(check_figure(check), target / f"{_run_id(check.label)}.check.png")
