"""The figure of one closed-loop run: position with its setpoint, the command, chamber pressure.

``pneusid simulate --plot FILE.png`` and the tuner draw a run through
:func:`closed_loop_figure`, so a run looks the same wherever it is shown.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pneusid._files import save_figure
from pneusid.constants import PWM_LIMIT

__all__ = ["closed_loop_figure", "write_closed_loop_figure"]


def closed_loop_figure(log, *, title: str | None = None):
    """Position (with the setpoint), command and chamber-1 pressure of a closed-loop run.

    Parameters
    ----------
    log : pneusid.logs.RunLog
        A closed-loop run (e.g. :func:`pneusid.simulate.closed_loop`): columns
        ``time_s, position_mm, setpoint_mm, u_pwm`` and, where the plant or the
        rig measures it, ``p1_mpa``.
    title : str, optional
        Title of the top panel; default the run id.

    Returns
    -------
    matplotlib.figure.Figure
        Three panels sharing the time axis (two when the run has no finite
        pressure, as the linear model has none).
    """
    from matplotlib.figure import Figure  # a figure without pyplot: no backend, no global state

    t = log.time_s
    p1 = log.data["p1_mpa"].to_numpy(dtype=float) if "p1_mpa" in log.data else None
    has_p1 = p1 is not None and bool(np.isfinite(p1).any())
    fig = Figure(figsize=(8, 7.0 if has_p1 else 5.2))
    axes = fig.subplots(3 if has_p1 else 2, 1, sharex=True)
    ax_y, ax_u = axes[0], axes[1]
    if log.setpoint_mm is not None:
        ax_y.plot(t, log.setpoint_mm, color="0.5", ls=":", lw=1.2, label="setpoint")
    ax_y.plot(t, log.position_mm, color="k", lw=1.3, label="position")
    ax_y.set(title=title or f"{log.entry.id if log.entry is not None else log.path}: position",
             ylabel="position (mm)")
    ax_y.legend(fontsize=8, loc="best")
    ax_u.plot(t, log.u_pwm, color="tab:blue", lw=0.9)
    ax_u.axhline(PWM_LIMIT, color="0.7", lw=0.6, ls="--")
    ax_u.axhline(-PWM_LIMIT, color="0.7", lw=0.6, ls="--")
    ax_u.set(title="command (dashed: the 8-bit PWM limits)", ylabel="u (PWM counts)")
    if has_p1:
        axes[2].plot(t, p1, color="tab:red", lw=0.9)
        axes[2].set(title="chamber 1 pressure", ylabel="P1 (MPa)")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def write_closed_loop_figure(log, path: str | os.PathLike, *, title: str | None = None) -> Path:
    """Write :func:`closed_loop_figure` of `log` as a PNG at `path` (atomically); return the path."""
    return save_figure(closed_loop_figure(log, title=title), Path(path))
