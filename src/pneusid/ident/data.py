"""The data an estimator is given, and the estimation data's trend.

Every structure (:func:`~pneusid.ident.regression.arx`,
:func:`~pneusid.ident.output_error.oe`,
:func:`~pneusid.ident.block_oriented.hammerstein`,
:func:`~pneusid.ident.polynomial_narx.narx`) and every figure takes its data the
same ways: a :class:`pneusid.logs.RunLog` (its ``u_pwm`` and ``position_mm``
columns), an :class:`~pneusid.ident.iddata.IdData` (any CSV), or ``(u, y)``
arrays, with validation data given as one of those or as a ``split`` of the
estimation record. The helpers here turn each into checked float arrays, once,
so that the estimators read as their mathematics.

Trends (MATLAB ``detrend``/``getTrend``/``retrend``) are estimated on the
estimation data and *applied* to the validation data: removing the validation
set's own mean would hand the model information about the data it is judged on.

Only :class:`Trend` is this module's API (``__all__``); the other names without
a leading underscore are the identification stage's shared core, used by its
estimators.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterError, ParameterTypeError
from pneusid.ident.iddata import IdData

__all__ = ["Trend"]

#: The trends an estimator removes (``detrend=``): none, the mean, a straight line.
DETREND_KINDS = (None, "none", "mean", "linear")


@dataclass(frozen=True)
class Trend:
    """Offsets (and slopes) removed from the data before estimation.

    The trend of a signal ``s`` is ``offset + slope * k`` at sample ``k`` (slope in
    units per sample; zero for ``kind="mean"``; both zero for ``kind="none"``), as
    MATLAB's ``detrend``/``getTrend`` keeps it so models can be retrended, and as
    ``detrend(zv, T)`` applies it to other data (:meth:`remove`).

    Examples
    --------
    >>> t = Trend("mean", u_offset=1.0, u_slope=0.0, y_offset=2.0, y_slope=0.0)
    >>> t.retrend_output(np.zeros(3))
    array([2., 2., 2.])
    >>> t.remove(np.array([1.0, 2.0]), np.array([2.0, 2.5]))
    (array([0., 1.]), array([0. , 0.5]))
    """

    kind: str
    u_offset: float
    u_slope: float
    y_offset: float
    y_slope: float

    def u_trend(self, n_samples: int, *, start: int = 0) -> np.ndarray:
        """The input trend at samples ``start .. start + n_samples - 1``."""
        k = np.arange(start, start + n_samples, dtype=float)
        return self.u_offset + self.u_slope * k

    def y_trend(self, n_samples: int, *, start: int = 0) -> np.ndarray:
        """The output trend at samples ``start .. start + n_samples - 1``."""
        k = np.arange(start, start + n_samples, dtype=float)
        return self.y_offset + self.y_slope * k

    def remove(self, u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(u, y)`` less this trend (MATLAB ``detrend(data, T)``), sample k of each from k = 0."""
        if self.kind == "none":
            return u, y
        return u - self.u_trend(u.shape[0]), y - self.y_trend(y.shape[0])

    def retrend_output(self, y_detrended: np.ndarray, *, start: int = 0) -> np.ndarray:
        """Add the output trend back to a detrended output (e.g. a simulation)."""
        y_detrended = np.asarray(y_detrended, dtype=float)
        return y_detrended + self.y_trend(y_detrended.shape[0], start=start)


class Data(NamedTuple):
    """Checked estimation data: float arrays u and y, the sample time (None for
    bare arrays) and the units the data carry (None: the rig's)."""

    u: np.ndarray
    y: np.ndarray
    ts_s: float | None
    input_unit: str | None
    output_unit: str | None


def is_runlog(obj: Any) -> bool:
    """Whether `obj` is a raw rig log (a :class:`pneusid.logs.RunLog`: a DataFrame and ``ts_s``)."""
    return hasattr(obj, "data") and hasattr(obj, "ts_s") and isinstance(
        getattr(obj, "data"), pd.DataFrame
    )


def is_iddata(obj: Any) -> bool:
    """Whether `obj` is an :class:`~pneusid.ident.iddata.IdData`."""
    return isinstance(obj, IdData)


def as_signal(x: Any, name: str) -> np.ndarray:
    """`x` as a finite 1-D float array of at least one sample (:func:`pneusid._validate.signal`)."""
    return v.signal(x, name, min_samples=1)


def as_data(u: Any, y: Any, name: str) -> Data:
    """(u, y, ts or None, units or None) from a RunLog, an IdData or two arrays; lengths checked."""
    if is_runlog(u) or is_iddata(u):
        if y is not None:
            raise ParameterTypeError(f"{name}: pass either a RunLog/IdData or (u, y), not both")
        if is_iddata(u):
            return Data(np.asarray(u.u, dtype=float), np.asarray(u.y, dtype=float), float(u.ts_s),
                         u.input_unit, u.output_unit)
        data = u.data
        for col in ("u_pwm", "position_mm"):
            if col not in data.columns:
                raise ParameterError(f"{name}: log {getattr(u, 'path', '')} has no column {col!r}")
        uu = as_signal(data["u_pwm"].to_numpy(dtype=float), f"{name} u_pwm")
        yy = as_signal(data["position_mm"].to_numpy(dtype=float), f"{name} position_mm")
        return Data(uu, yy, float(u.ts_s), None, None)
    if y is None:
        raise ParameterTypeError(f"{name}: y is missing (give u and y arrays, a RunLog or an IdData)")
    uu = as_signal(u, "u" if name == "data" else f"{name} u")
    yy = as_signal(y, "y" if name == "data" else f"{name} y")
    if uu.shape[0] != yy.shape[0]:
        raise ParameterError(
            f"{name}: u and y must have the same length; got len(u)={uu.shape[0]}, len(y)={yy.shape[0]}"
        )
    return Data(uu, yy, None, None, None)


def as_pair(u: Any, y: Any, name: str) -> tuple[np.ndarray, np.ndarray, float | None]:
    """(u, y, ts or None) from a RunLog, an IdData or two arrays (see :func:`as_data`)."""
    d = as_data(u, y, name)
    return d.u, d.y, d.ts_s


def validation_pair(validation: Any, ts_s: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The (u, y) of validation data given as a RunLog, an IdData or a (u, y) pair."""
    if is_runlog(validation) or is_iddata(validation):
        d = as_data(validation, None, "validation")
        if ts_s is not None and not math.isclose(d.ts_s, ts_s, rel_tol=1e-6):
            raise ParameterError(
                f"validation data sample time {d.ts_s} s differs from the estimation ts {ts_s} s"
            )
        return d.u, d.y
    if isinstance(validation, (tuple, list)) and len(validation) == 2:
        d = as_data(validation[0], validation[1], "validation")
        return d.u, d.y
    raise ParameterTypeError(
        f"validation must be a RunLog, an IdData or a (u, y) pair; got {v.describe(validation)}"
    )


def estimation_and_validation(u: Any, y: Any, ts_s: Any, validation: Any, split: Any):
    """The estimation data (a :class:`Data`, ts_s checked) and the validation pair or None."""
    data = as_data(u, y, "data")
    if ts_s is None:
        if data.ts_s is None:
            raise ParameterTypeError("ts_s (sample time in seconds) is needed with array data")
        ts_s = data.ts_s
    else:
        ts_s = v.positive(ts_s, "ts_s")
        if data.ts_s is not None and not math.isclose(ts_s, data.ts_s, rel_tol=1e-9):
            raise ParameterError(f"ts_s={ts_s} disagrees with the log's sample time {data.ts_s}")
    if validation is not None and split is not None:
        raise ParameterTypeError("give either validation= or split=, not both")
    uu, yy, val_pair = data.u, data.y, None
    if split is not None:
        split = v.real(split, "split", minimum=0.0, maximum=1.0, include_minimum=False,
                       include_maximum=False)
        cut = int(round(split * uu.shape[0]))
        val_pair = (uu[cut:], yy[cut:])
        uu, yy = uu[:cut], yy[:cut]
    elif validation is not None:
        val_pair = validation_pair(validation, data.ts_s)
    return data._replace(u=uu, y=yy, ts_s=ts_s), val_pair


def model_units(data: Data) -> dict:
    """Keyword arguments of PolynomialModel for the units the data carry (the rig's by default)."""
    out = {}
    if data.input_unit is not None:
        out["input_unit"] = data.input_unit
    if data.output_unit is not None:
        out["output_unit"] = data.output_unit
    return out


#: The free run's initial conditions (:func:`pneusid.ident.simulation.simulate`'s ``initial``).
INITIAL_CONDITIONS = ("estimate", "zero", "data")


def check_figure_options(prediction_horizon: Any, initial: Any, max_lag: Any) -> tuple[int, int]:
    """The figures' options every estimator takes, checked once at its edge.

    Parameters
    ----------
    prediction_horizon : int
        k of the k-step prediction fit (>= 1).
    initial : str or None
        The free run's initial conditions, one of :data:`INITIAL_CONDITIONS`; None for a
        structure whose free run has no such choice (a NARX starts from measured outputs).
    max_lag : int
        Lags of the residual tests (>= 1).

    Returns
    -------
    (prediction_horizon, max_lag) : tuple of int

    Raises
    ------
    ParameterError, ParameterTypeError
        Naming the option.
    """
    horizon = v.integer(prediction_horizon, "prediction_horizon", minimum=1)
    if initial is not None:
        v.choice(initial, "initial", INITIAL_CONDITIONS)
    return horizon, v.integer(max_lag, "max_lag", minimum=1)


def check_records(data: Any, val_pair: tuple[np.ndarray, np.ndarray] | None) -> None:
    """:func:`check_excitation` of the estimation data and, when given, the validation pair."""
    check_excitation(data.u, data.y, "data")
    if val_pair is not None:
        check_excitation(*val_pair, "validation")


def check_excitation(u: np.ndarray, y: np.ndarray, name: str) -> None:
    """Refuse a constant input (not persistently exciting) or a constant output (nothing to fit).

    Raises
    ------
    IdentificationError
        Naming the data set `name` and the constant value.
    """
    if np.ptp(u) == 0.0:
        raise IdentificationError(
            f"{name}: input u is constant (value {u[0]!r}): it is not persistently exciting"
        )
    if np.ptp(y) == 0.0:
        raise IdentificationError(f"{name}: output y is constant (value {y[0]!r}): nothing to fit")


def trend_of(u: np.ndarray, y: np.ndarray, kind: str | None) -> Trend:
    """The trend of kind `kind` of the estimation data (MATLAB ``getTrend`` after ``detrend``)."""
    v.choice(kind, "detrend", DETREND_KINDS)
    if kind in (None, "none"):
        return Trend("none", 0.0, 0.0, 0.0, 0.0)
    if kind == "mean":
        return Trend("mean", float(u.mean()), 0.0, float(y.mean()), 0.0)
    k = np.arange(u.shape[0], dtype=float)
    (us, uo), (ys, yo) = np.polyfit(k, np.column_stack([u, y]), 1).T
    return Trend("linear", float(uo), float(us), float(yo), float(ys))


def remove_trend(u: np.ndarray, y: np.ndarray, kind: str | None) -> tuple[np.ndarray, np.ndarray, Trend]:
    """Remove a data set's own trend (MATLAB ``detrend``); returns the trend too."""
    trend = trend_of(u, y, kind)
    ud, yd = trend.remove(u, y)
    return ud, yd, trend
