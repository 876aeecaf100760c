"""Identification data from any CSV: one input column, one output column, a sample time.

The rig's raw logs (:mod:`pneusid.logs`) are one kind of identification data; a
foreign record -- a hair dryer, a tank, another lab's rig -- is another. This
module is the workbench's MATLAB ``iddata``: :func:`read_csv_data` reads any
UTF-8 CSV, takes the input and output from the columns named, and the sample
time from ``ts_s`` or, when not given, from a time column. The input is not
limited to the rig's ±255 PWM counts and no valve or pressure column is needed.
Every identification function of :mod:`pneusid.ident.regression` (and ``oe``,
``hammerstein``, ``narx``) accepts an :class:`IdData` where it accepts a RunLog.

Decoding and the cell checks are the raw-log reader's own (one definition of
"a readable CSV"): a non-UTF-8 file, a blank or non-numeric cell is named by
file, column and row.
"""

from __future__ import annotations

import csv
import io

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pneusid import _validate as v
from pneusid.errors import LogFormatError
from pneusid.logs import decode_text, parse_numeric, read_csv_cells  # the raw-log reader's own checks

__all__ = ["IdData", "read_csv_data", "from_log"]

# Largest relative spread of the sampling intervals accepted for a time column:
# the estimators assume one sample time (as MATLAB's iddata does).
_TIME_JITTER = 0.05


@dataclass(frozen=True, eq=False)
class IdData:
    """One record of input/output samples at a constant sample time.

    Attributes
    ----------
    u, y : ndarray, shape (N,)
        Input and output samples (read-only).
    ts_s : float
        Sample time in s.
    path : pathlib.Path or None
        The file it was read from (recorded in a model's provenance).
    input_name, output_name : str
        The columns they came from.
    input_unit, output_unit : str
        Their units (the rig: "PWM counts", "mm").

    Examples
    --------
    >>> d = IdData(u=[0.0, 1.0, 1.0], y=[0.0, 0.5, 0.75], ts_s=0.1)
    >>> len(d), d.ts_s, d.y.tolist()
    (3, 0.1, [0.0, 0.5, 0.75])
    """

    u: np.ndarray
    y: np.ndarray
    ts_s: float
    path: Path | None = None
    input_name: str = "u"
    output_name: str = "y"
    input_unit: str = "PWM counts"
    output_unit: str = "mm"

    def __post_init__(self) -> None:
        u = v.signal(self.u, self.input_name, min_samples=2)
        y = v.signal(self.y, self.output_name, min_samples=2)
        if u.size != y.size:
            raise LogFormatError(f"{self._label()}: input and output have {u.size} and {y.size} samples")
        for arr, name in ((u, "u"), (y, "y")):
            arr = np.array(arr, dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "ts_s", v.positive(self.ts_s, "ts"))
        for name in ("input_name", "output_name", "input_unit", "output_unit"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise LogFormatError(f"{name} must be a non-empty string; got {getattr(self, name)!r}")

    def _label(self) -> str:
        return str(self.path) if self.path is not None else "data"

    def __len__(self) -> int:
        return int(self.u.size)


def from_log(log: Any) -> IdData:
    """The identification data of a rig log (:class:`pneusid.logs.RunLog`): ``u_pwm`` -> ``position_mm``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "run.csv"
    >>> _ = p.write_text("time_s,u_pwm,valve_a_duty,valve_b_duty,position_mm,p1_mpa\\n"
    ...                  "0.00,255,255,0,10.0,0.31\\n0.01,0,0,0,11.5,0.33\\n")
    >>> from pneusid.logs import read_log
    >>> d = from_log(read_log(p))
    >>> d.u.tolist(), d.input_unit, d.output_name
    ([255.0, 0.0], 'PWM counts', 'position_mm')
    """
    return IdData(u=log.u_pwm, y=log.position_mm, ts_s=float(log.ts_s), path=Path(log.path),
                  input_name="u_pwm", output_name="position_mm", input_unit="PWM counts", output_unit="mm")


def read_csv_data(path: str | os.PathLike, *, input_col: str, output_col: str, ts_s: float | None = None,
                  time_col: str | None = None, input_unit: str | None = None,
                  output_unit: str | None = None, ts: float | None = None) -> IdData:
    """Read identification data from any UTF-8 CSV with a header row (MATLAB ``iddata(y, u, Ts)``).

    Parameters
    ----------
    path : path-like
        The CSV file (comma-separated, first row the column names).
    input_col, output_col : str, keyword-only
        Columns of the input u and the output y.
    ts_s : float, keyword-only, optional
        Sample time in s. When not given, it is measured from `time_col`
        (the median interval; the intervals must agree within 5 %).
        ``ts=``, its old name, is still accepted (with a DeprecationWarning).
    time_col : str, keyword-only, optional
        The time column (seconds) used when `ts_s` is not given; default
        ``time_s`` or ``time`` if the file has one.
    input_unit, output_unit : str, keyword-only, optional
        Units of u and y; default the column names ("units of column U").

    Returns
    -------
    IdData

    Raises
    ------
    LogFormatError
        Missing file, not UTF-8, no such column (the header is listed), a
        blank, non-numeric or non-finite cell (file, column and row named),
        fewer than 2 rows, no sample time to be had, or irregular time stamps.
    ParameterError
        `ts_s` not a finite number > 0.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "dryer.csv"
    >>> _ = p.write_text("volt,temp\\n3.41,4.76\\n6.41,4.77\\n6.41,4.84\\n")
    >>> d = read_csv_data(p, input_col="volt", output_col="temp", ts_s=0.08)
    >>> d.u.tolist(), d.ts_s, d.output_unit
    ([3.41, 6.41, 6.41], 0.08, 'units of column temp')
    >>> read_csv_data(p, input_col="V", output_col="temp", ts_s=0.08)
    Traceback (most recent call last):
    ...
    pneusid.errors.LogFormatError: ...dryer.csv: no column 'V' (--input-col); the header has 'volt', 'temp'
    """
    p = Path(path)
    label = str(p)
    if not p.is_file():
        raise LogFormatError(f"{label}: {'not a regular file' if p.exists() else 'file not found'}")
    for value, option in ((input_col, "--input-col"), (output_col, "--output-col")):
        if not isinstance(value, str) or not value:
            raise LogFormatError(f"{option} must name a column; got {value!r}")
    ts_s = v.renamed(ts_s, "ts_s", ts, "ts")
    ts_s = None if ts_s is None else v.positive(ts_s, "--ts")
    text = decode_text(label, p.read_bytes())
    if not text.strip():
        raise LogFormatError(f"{label}: empty file (expected a header row and data rows)")
    frame = read_csv_cells(label, text, as_text=True)
    header = [str(c) for c in frame.columns]
    listed = ", ".join(repr(c) for c in header)
    # pandas renames a repeated name ('y', 'y.1'); the header row as written tells them apart
    written = next(csv.reader(io.StringIO(text)), [])
    for col, option in ((input_col, "--input-col"), (output_col, "--output-col")):
        if col not in header:
            raise LogFormatError(f"{label}: no column {col!r} ({option}); the header has {listed}")
        where = [i + 1 for i, name in enumerate(written) if name.strip() == col]
        if len(where) > 1:
            raise LogFormatError(
                f"{label}: {len(where)} columns are named {col!r} ({option}; columns "
                f"{', '.join(map(str, where))} of the header); expected one: rename the others")
    u = parse_numeric(label, input_col, frame[input_col].to_numpy(dtype=object))
    y = parse_numeric(label, output_col, frame[output_col].to_numpy(dtype=object))
    if u.size < 2:
        raise LogFormatError(f"{label}: {u.size} data row(s); identification needs at least 2")
    if ts_s is None:
        candidates = [time_col] if time_col is not None else [c for c in ("time_s", "time") if c in header]
        if not candidates or candidates[0] not in header:
            raise LogFormatError(
                f"{label}: no sample time: give --ts (seconds) or a time column"
                + (f" (no column {time_col!r}; the header has {listed})" if time_col else "")
            )
        t = parse_numeric(label, candidates[0], frame[candidates[0]].to_numpy(dtype=object))
        dt = np.diff(t)
        ts_s = float(np.median(dt))
        if ts_s <= 0 or np.any(np.abs(dt - ts_s) > _TIME_JITTER * ts_s):
            row = int(np.argmax(np.abs(dt - ts_s))) + 2
            raise LogFormatError(
                f"{label}: column {candidates[0]!r} is not sampled at one rate (interval at data row {row} is "
                f"{dt[row - 2]!r} s against the median {ts_s!r} s); give --ts or resample the record"
            )
    return IdData(u=u, y=y, ts_s=ts_s, path=p, input_name=input_col, output_name=output_col,
                  input_unit=input_unit or f"units of column {input_col}",
                  output_unit=output_unit or f"units of column {output_col}")
