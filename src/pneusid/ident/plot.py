"""The figures of identification: MATLAB's ``compare``, ``resid`` and ``pzmap``.

One definition of each plot, used by ``pneusid identify --plot DIR`` and by
notebook 02: every axis titled with its quantity and unit. Matplotlib is
imported only here (and only when a figure is drawn), with the non-interactive
Agg backend unless one was chosen already.

Examples
--------
>>> import numpy as np
>>> from pneusid.ident import arx, simulate
>>> rng = np.random.default_rng(0)
>>> u = rng.standard_normal(400)
>>> m = arx(u, simulate([1, -0.8], [0, 1.0], u) + 0.05 * rng.standard_normal(400), 1, 1, 1, 0.01, split=0.5)
>>> fig = compare_figure(u[200:], simulate([1, -0.8], [0, 1.0], u)[200:], {"ARX [1 1 1]": m})
>>> [ax.get_ylabel() for ax in fig.axes]
['output (mm)', 'error (mm)']
>>> resid_figure(m).axes[1].get_xlabel()
'lag (samples; > 0: past inputs)'
>>> pole_zero_figure(m).axes[0].get_title()
'Poles and zeros in the z-plane (unit circle)'
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from pneusid._files import save_figure
from pneusid.ident.result import IdentifiedModel
from pneusid.ident.validation import fit_percent

__all__ = ["compare_figure", "resid_figure", "pole_zero_figure", "write_plots", "PLOT_FILES"]

#: The files :func:`write_plots` writes into its folder.
PLOT_FILES = {"compare": "compare.png", "resid": "resid.png", "poles_zeros": "poles_zeros.png"}


def _pyplot():
    """matplotlib's pyplot, on the Agg backend unless a notebook has chosen one already."""
    # matplotlib is heavy and only the figures need it (start-up of the CLI and of every estimator)
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")  # no display needed; a notebook has chosen its own backend already
    import matplotlib.pyplot as plt  # after the backend is chosen (importing pyplot fixes it)

    return plt


def _as_results(results: Any) -> dict:
    if isinstance(results, IdentifiedModel):
        return {results.structure: results}
    return dict(results)


def compare_figure(u: np.ndarray, y: np.ndarray, results: Any, *, ts_s: float | None = None,
                   title: str = "Measured and simulated output", initial: str = "estimate"):
    """Measured output and each model's free run on the same data (MATLAB ``compare``).

    Parameters
    ----------
    u, y : ndarray, shape (N,)
        Input and measured output in their measured units.
    results : IdentifiedModel or mapping of label to IdentifiedModel
        The models (their own trends and offsets bring the data to their
        deviations; the simulation is put back in the measured units).
    ts_s : float, keyword-only, optional
        Sample time for the time axis (default the first model's).
    title : str, keyword-only
    initial : str, keyword-only
        Initial conditions of the free runs (MATLAB's default: estimated).

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _pyplot()
    models = _as_results(results)
    first = next(iter(models.values()))
    ts = first.ts_s if ts_s is None else ts_s
    t = np.arange(np.asarray(y).shape[0]) * ts
    fig, (ax, ax_err) = plt.subplots(2, 1, figsize=(11, 6), sharex=True, height_ratios=(3, 1))
    ax.plot(t, y, color="0.2", lw=1.2, label="measured")
    for label, res in models.items():
        ud, yd = res.deviations(np.asarray(u, dtype=float), np.asarray(y, dtype=float))
        sim_dev = res.simulate_deviations(ud, yd, initial=initial)
        y_sim = np.asarray(y, dtype=float) - yd + sim_dev  # back in the measured units
        fit = fit_percent(yd, sim_dev)
        ax.plot(t, y_sim, lw=0.9, label=f"{label}: fit {fit:.1f} %")
        ax_err.plot(t, y - y_sim, lw=0.7, label=label)
    unit = first.output_unit
    ax.set(title=title, ylabel=f"output ({unit})")
    ax.legend(loc="best", fontsize=8)
    ax_err.set(title="Simulation error (measured - model)", xlabel="time (s)", ylabel=f"error ({unit})")
    fig.tight_layout()
    return fig


def resid_figure(result: Any, *, title: str | None = None):
    """Residual auto-correlation and input-residual cross-correlation with their
    99 % bands (MATLAB ``resid``), on the data the result's figures are on.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _pyplot()
    r = result.figures.residual_test
    data = result.figures_data
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.8))
    pos = r.lags >= 0
    ax1.stem(r.lags[pos], r.auto[pos], basefmt=" ")
    ax1.axhspan(-r.auto_bound, r.auto_bound, color="tab:blue", alpha=0.15, label=f"{r.confidence:.0%} band")
    ax1.set(title=f"Residual auto-correlation ({data} data)", xlabel="lag (samples)", ylabel="correlation (-)")
    ax1.legend(fontsize=8)
    ax2.stem(r.lags, r.cross, basefmt=" ")
    ax2.axhspan(-r.cross_bound, r.cross_bound, color="tab:blue", alpha=0.15, label=f"{r.confidence:.0%} band")
    ax2.axvline(-0.5, color="0.6", lw=0.8, ls=":")
    ax2.set(title=f"Input-residual cross-correlation ({data} data)", xlabel="lag (samples; > 0: past inputs)",
            ylabel="correlation (-)")
    ax2.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def pole_zero_figure(results: Any, *, title: str = "Poles and zeros in the z-plane (unit circle)"):
    """Poles (x) and zeros (o) of each model on the unit circle (MATLAB ``pzmap``);
    an imposed integrator's pole at z = 1 is marked as such.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _pyplot()
    models = _as_results(results)
    fig, ax = plt.subplots(figsize=(5.8, 5.8))
    theta = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(theta), np.sin(theta), color="0.5", lw=0.8)
    for (label, res), color in zip(models.items(), plt.rcParams["axes.prop_cycle"].by_key()["color"] * 3):
        poles = np.asarray(res.free_poles)
        zeros = np.asarray(res.zeros)
        ax.plot(poles.real, poles.imag, "x", ms=9, mew=2, color=color, label=f"{label}: poles")
        ax.plot(zeros.real, zeros.imag, "o", ms=7, mfc="none", mew=1.5, color=color, label=f"{label}: zeros")
        if res.integrator:
            ax.plot([1.0], [0.0], "s", ms=9, mfc="none", mew=1.5, color=color,
                    label=f"{label}: imposed integrator z = 1")
    ax.axhline(0, color="0.8", lw=0.5)
    ax.axvline(0, color="0.8", lw=0.5)
    ax.set_aspect("equal")
    ax.set(title=title, xlabel="real part (-)", ylabel="imaginary part (-)")
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig


def write_plots(result: Any, folder: str | os.PathLike, *, u: np.ndarray, y: np.ndarray,
                label: str | None = None) -> Mapping[str, Path]:
    """Write the compare, resid and pole-zero figures of `result` as PNG into `folder`.

    Parameters
    ----------
    result : IdentifiedModel
    folder : path-like
        Created if needed; each file is written atomically
        (:func:`pneusid._files.save_figure`).
    u, y : ndarray, keyword-only
        The data of the compare plot (the validation data when there are some).
    label : str, keyword-only, optional
        The model's name in legends (default its structure).

    Returns
    -------
    dict of str to Path
        The files written, by :data:`PLOT_FILES` key.
    """
    plt = _pyplot()
    target = Path(folder)
    name = label or result.structure
    data = result.figures_data
    figures = {
        "compare": compare_figure(u, y, {name: result}, title=f"{name}: measured and simulated output ({data} data)"),
        "resid": resid_figure(result, title=f"{name}: residual tests"),
        "poles_zeros": pole_zero_figure({name: result}, title=f"{name}: poles and zeros (z-plane)"),
    }
    written = {}
    for key, fig in figures.items():
        written[key] = save_figure(fig, target / PLOT_FILES[key])
        plt.close(fig)
    return written
