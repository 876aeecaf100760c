"""Identification data from what a DAQ writes: one input, one output, a sample time.

The rig's raw logs (:mod:`pneusid.logs`) are one kind of identification data; a
foreign record -- a hair dryer, a tank, another lab's rig -- is another. This
module is the workbench's MATLAB ``iddata``: :func:`read_data` reads a CSV of
any common dialect (separator sniffed, a header block above the column row
detected), a MATLAB ``.mat`` file (v4-v7 and v7.3) or a LabVIEW ``.tdms`` file,
takes the input and output from the columns/variables/channels named, the
sample time from ``ts_s`` or a time column (s, ms or µs), and scales positions
to mm (:data:`UNITS`). The input is not
limited to the rig's ±255 PWM counts and no valve or pressure column is needed.
Every identification function of :mod:`pneusid.ident.regression` (and ``oe``,
``hammerstein``, ``narx``) accepts an :class:`IdData` where it accepts a RunLog.

Decoding and the cell checks are the raw-log reader's own (one definition of
"a readable CSV"): a non-UTF-8 file, a blank or non-numeric cell is named by
file, column and row.
"""

from __future__ import annotations

import csv
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pneusid import _validate as v
from pneusid.errors import LogFormatError, ParameterError
from pneusid.logs import decode_text, parse_numeric, read_csv_cells  # the raw-log reader's own checks

__all__ = ["IdData", "UNITS", "TIME_UNITS", "read_data", "read_csv_data", "read_mat_data", "read_tdms_data", "from_log"]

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


#: Units a column may be given in (``--input-unit``/``--output-unit``): each maps to the unit it is
#: stored in and the factor that converts it. Positions are stored in mm, the rig's unit, so a model
#: fitted on a record in µm or m is in the unit design, the twin and the C header work in.
UNITS: dict[str, tuple[str, float]] = {
    "um": ("mm", 1e-3), "mm": ("mm", 1.0), "m": ("mm", 1e3),
    "rad": ("rad", 1.0), "V": ("V", 1.0), "PWM": ("PWM counts", 1.0),
}
#: Units of a time column (``--time-unit``) and their factor to s.
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
# Names of a time column looked for when neither --ts nor --time-col is given.
_TIME_NAMES = ("time_s", "time", "t", "Time")
# Separators csv.Sniffer may choose between (a DAQ writes one of these).
_SEPARATORS = ",;\t| "
# A column of a 2-D variable: NAME[:,k] (0-based, numpy) or NAME(:,k) (1-based, MATLAB).
_COLUMN_OF = re.compile(r"^\s*(?P<name>[^\[\(]+?)\s*(?:\[\s*:\s*,\s*(?P<py>\d+)\s*\]|\(\s*:\s*,\s*(?P<ml>\d+)\s*\))\s*$")


def _unit(unit: str | None, option: str, column: str, what: str) -> tuple[str, float]:
    """(stored unit, factor) of `unit`; without one, the column's own unnamed unit."""
    if unit is None:
        return f"units of {what} {column}", 1.0
    if unit == "µm":
        unit = "um"
    if unit not in UNITS:
        raise ParameterError(f"{option} {unit!r}: expected one of {', '.join(UNITS)}")
    return UNITS[unit]


def _time_factor(time_unit: str) -> float:
    if time_unit == "µs":
        time_unit = "us"
    if time_unit not in TIME_UNITS:
        raise ParameterError(f"--time-unit {time_unit!r}: expected one of {', '.join(TIME_UNITS)}")
    return TIME_UNITS[time_unit]


def sample_time_of_stamps(label: str, time_name: str, t_s: np.ndarray) -> float:
    """The one sample time of a time column: the mean interval, first to last stamp.

    Parameters
    ----------
    label : str
        What the column is read from (the file), for the message.
    time_name : str
        The column's name.
    t_s : ndarray, shape (N,)
        The stamps in s.

    Returns
    -------
    float
        In s.

    Raises
    ------
    LogFormatError
        Fewer than two stamps, or an interval more than 5 % from the mean (named by its row).
    """
    if t_s.size < 2:
        raise LogFormatError(f"{label}: time {time_name!r} has {t_s.size} sample(s); expected at least 2")
    dt = np.diff(t_s)
    # The mean interval, not the median: time stamps are rounded (a float32 clock, a fixed number
    # of digits), so single intervals scatter by the rounding while the span over the whole record
    # does not. Two files of the same 1 kHz DAQ then agree to the last digits (the EMPS records'
    # medians of diff(t) are 0.99998 and 1.00001 ms; their spans give 1 ms for both).
    ts_s = float((t_s[-1] - t_s[0]) / (t_s.size - 1))
    if ts_s <= 0 or np.any(np.abs(dt - ts_s) > _TIME_JITTER * ts_s):
        row = int(np.argmax(np.abs(dt - ts_s))) + 2
        raise LogFormatError(
            f"{label}: column {time_name!r} is not sampled at one rate (interval at data row {row} is "
            f"{float(dt[row - 2])!r} s against the mean interval {ts_s!r} s); give --ts or resample the record "
            "(or --time-unit if the column is not in s)"
        )
    return ts_s


def _assemble(label: str, p: Path, u: np.ndarray, y: np.ndarray, *, ts_s: float | None,
              time: tuple[str, np.ndarray] | None, time_col: str | None, found: str, what: str,
              input_col: str, output_col: str, input_unit: str | None, output_unit: str | None) -> IdData:
    """IdData from the parsed columns: units applied, the sample time given or measured."""
    in_unit, in_scale = _unit(input_unit, "--input-unit", input_col, what)
    out_unit, out_scale = _unit(output_unit, "--output-unit", output_col, what)
    if u.size != y.size:
        raise LogFormatError(f"{label}: {what} {input_col!r} has {u.size} samples and {output_col!r} "
                             f"{y.size}; expected the same number")
    if u.size < 2:
        raise LogFormatError(f"{label}: {u.size} data row(s); identification needs at least 2")
    if ts_s is None:
        if time is None:
            raise LogFormatError(
                f"{label}: no sample time: give --ts (seconds) or a time {what} (--time-col)"
                + (f" (no {what} {time_col!r}; {found})" if time_col else f" ({found})"))
        ts_s = sample_time_of_stamps(label, *time)
    return IdData(u=u * in_scale, y=y * out_scale, ts_s=ts_s, path=p, input_name=input_col,
                  output_name=output_col, input_unit=in_unit, output_unit=out_unit)


def _check_path(path: str | os.PathLike) -> Path:
    p = Path(path)
    if not p.is_file():
        raise LogFormatError(f"{p}: {'not a regular file' if p.exists() else 'file not found'}")
    return p


#: The options that name the input and output columns, as the readers' messages name them.
COLUMN_OPTIONS = ("--input-col", "--output-col")


def _check_names(input_col: Any, output_col: Any, options: tuple[str, str]) -> None:
    for value, option in zip((input_col, output_col), options):
        if not isinstance(value, str) or not value:
            raise LogFormatError(f"{option} must name a column; got {value!r}")


def read_data(path: str | os.PathLike, *, input_col: str, output_col: str, ts_s: float | None = None,
              time_col: str | None = None, time_unit: str = "s", input_unit: str | None = None,
              output_unit: str | None = None, sep: str | None = None, skip_rows: int | None = None,
              group: str | None = None, column_options: tuple[str, str] = COLUMN_OPTIONS) -> IdData:
    """Identification data from what a DAQ writes: a CSV, a MATLAB ``.mat`` or a LabVIEW ``.tdms`` file.

    The reader is chosen by the suffix: ``.mat`` (:func:`read_mat_data`), ``.tdms``
    (:func:`read_tdms_data`), anything else a CSV (:func:`read_csv_data`).

    Parameters
    ----------
    path : path-like
    input_col, output_col : str, keyword-only
        The input and output as named in the file (a CSV column, a MATLAB variable -- a
        column of a matrix as ``NAME[:,k]``, 0-based, or ``NAME(:,k)``, 1-based -- or a TDMS channel).
    ts_s : float, keyword-only, optional
        Sample time in s; else measured from `time_col` (or a TDMS channel's ``wf_increment``).
    time_col : str, keyword-only, optional
        The time column/variable/channel; default the first of ``time_s``, ``time``, ``t``, ``Time``.
    time_unit : {"s", "ms", "us"}, keyword-only
        Unit of the time column (default s).
    input_unit, output_unit : str, keyword-only, optional
        A key of :data:`UNITS`: positions (um, mm, m) are stored in mm, the others as they are.
    sep : str, keyword-only, optional
        CSV only: the separator (default sniffed).
    skip_rows : int, keyword-only, optional
        CSV only: lines before the column row (default detected).
    group : str, keyword-only, optional
        TDMS only: the group holding the channels (needed when several have them).
    column_options : (str, str), keyword-only
        The options that named the input and output, for the messages (default
        :data:`COLUMN_OPTIONS`; the validation data's own when they name theirs otherwise).

    Returns
    -------
    IdData

    Raises
    ------
    LogFormatError
        A file that cannot be read, a missing or ill-shaped variable/column (those found are
        listed), a bad cell, no or irregular sample time.
    ParameterError
        An unknown unit, a bad `ts_s` or `skip_rows`, an option that does not apply to the format.
    """
    suffix = Path(path).suffix.lower()
    if suffix in (".mat", ".tdms"):
        for value, option in ((sep, "--sep"), (skip_rows, "--skip-rows")):
            if value is not None:
                raise ParameterError(f"{option} applies to a CSV; {path} is a {suffix} file")
        if suffix == ".mat":
            if group is not None:
                raise ParameterError(f"--group applies to a .tdms file; {path} is a .mat file")
            return read_mat_data(path, input_col=input_col, output_col=output_col, ts_s=ts_s,
                                 time_col=time_col, time_unit=time_unit, input_unit=input_unit,
                                 output_unit=output_unit, column_options=column_options)
        return read_tdms_data(path, input_col=input_col, output_col=output_col, ts_s=ts_s, time_col=time_col,
                              time_unit=time_unit, input_unit=input_unit, output_unit=output_unit, group=group,
                              column_options=column_options)
    if group is not None:
        raise ParameterError(f"--group applies to a .tdms file; {path} is read as a CSV")
    return read_csv_data(path, input_col=input_col, output_col=output_col, ts_s=ts_s, time_col=time_col,
                         time_unit=time_unit, input_unit=input_unit, output_unit=output_unit, sep=sep,
                         skip_rows=skip_rows, column_options=column_options)


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _sniff(label: str, lines: list[str]) -> str:
    """The separator of the data rows (the last lines: a header block above may differ)."""
    sample = "\n".join(lines[-50:])
    try:
        return csv.Sniffer().sniff(sample, delimiters=_SEPARATORS).delimiter
    except csv.Error:
        return ","  # one column, or nothing to tell: the CSV default


def _split(line: str, sep: str) -> list[str]:
    return line.split() if sep == " " else [c.strip().strip('"') for c in line.split(sep)]


def _column_row(lines: list[str], sep: str, names: tuple[str, ...]) -> int:
    """Index of the column row: the first line naming the columns asked for, else the line after
    which every line parses as numbers (the header block of a DAQ above it)."""
    for i, line in enumerate(lines):
        if set(names) <= set(_split(line, sep)):
            return i
    numeric = np.array([bool(line.strip()) and all(_is_number(c) for c in _split(line, sep) if c)
                        for line in lines] + [True])
    text_rows = np.flatnonzero(~numeric[:-1] & np.array([bool(line.strip()) for line in lines]))
    return int(text_rows[-1]) if text_rows.size else 0


# Compressed CSVs as DAQs and ROS bag exports write them: the stdlib decompressors, chosen by the
# file's first bytes (not its name), so a renamed file reads too.
_COMPRESSED = ((b"\x1f\x8b", "gzip"), (b"BZh", "bz2"), (b"\xfd7zXZ\x00", "xz"))


def _csv_bytes(label: str, p: Path) -> bytes:
    """The bytes of a CSV file, decompressed when it is gzip, bzip2 or xz."""
    raw = p.read_bytes()
    if raw.startswith(b"PK\x03\x04"):
        raise LogFormatError(f"{label}: a zip archive (it may hold several files); extract the CSV and read that")
    for magic, kind in _COMPRESSED:
        if raw.startswith(magic):
            # the decompressors: loaded for a compressed file only (start-up of the CLI)
            import bz2
            import gzip
            import lzma

            try:
                return {"gzip": gzip.decompress, "bz2": bz2.decompress, "xz": lzma.decompress}[kind](raw)
            except (OSError, EOFError, lzma.LZMAError, ValueError) as exc:
                raise LogFormatError(f"{label}: a {kind}-compressed file that does not decompress ({exc}); "
                                     "expected a complete compressed CSV") from None
    return raw


def read_csv_data(path: str | os.PathLike, *, input_col: str, output_col: str, ts_s: float | None = None,
                  time_col: str | None = None, time_unit: str = "s", input_unit: str | None = None,
                  output_unit: str | None = None, sep: str | None = None, skip_rows: int | None = None,
                  ts: float | None = None, column_options: tuple[str, str] = COLUMN_OPTIONS) -> IdData:
    """Read identification data from any UTF-8 CSV (MATLAB ``iddata(y, u, Ts)``); without a column row
    (numbers only) its columns are named 1, 2, ... (1-based, as MATLAB's ``data(:, k)``).

    Parameters
    ----------
    path : path-like
        The CSV file; gzip, bzip2 or xz compressed (``.csv.gz`` ...) is decompressed on reading.
    input_col, output_col : str, keyword-only
        Columns of the input u and the output y.
    column_options : (str, str), keyword-only
        The options that named the columns, for the messages (as :func:`read_data`).
    ts_s : float, keyword-only, optional
        Sample time in s. When not given, it is measured from `time_col`
        (the mean interval, first to last stamp; every interval must agree with it within 5 %).
        ``ts=``, its old name, is still accepted (with a DeprecationWarning).
    time_col : str, keyword-only, optional
        The time column used when `ts_s` is not given; default the first of
        ``time_s``, ``time``, ``t``, ``Time`` the file has.
    time_unit : {"s", "ms", "us"}, keyword-only
        Unit of the time column (default s).
    input_unit, output_unit : str, keyword-only, optional
        Units of u and y, a key of :data:`UNITS` (um, mm, m are stored in mm);
        default the column names ("units of column U"), unscaled.
    sep : str, keyword-only, optional
        The separator; default sniffed from the data rows (``csv.Sniffer`` among
        ``, ; tab | space``). A space means any run of whitespace; ``"tab"`` or
        ``"\\t"`` (as a shell passes it) a tab.
    skip_rows : int, keyword-only, optional
        Lines above the column row (a DAQ's header block); default detected: the
        first line naming `input_col` and `output_col`, else the line after which
        every line parses as numbers.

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
        `ts_s` not a finite number > 0, `skip_rows` not an integer >= 0, an unknown unit.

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
    p = _check_path(path)
    label = str(p)
    _check_names(input_col, output_col, column_options)
    ts_s = v.renamed(ts_s, "ts_s", ts, "ts")
    ts_s = None if ts_s is None else v.positive(ts_s, "--ts")
    t_scale = _time_factor(time_unit)
    # a shell passes a tab typed as \t or the word: both mean the tab character
    sep = "\t" if sep in ("\\t", "tab") else sep
    if sep is not None and (not isinstance(sep, str) or len(sep) != 1):
        raise ParameterError(f"--sep {sep!r}: expected one character (',', ';', a tab, '|' or ' ')")
    text = decode_text(label, _csv_bytes(label, p))
    if not text.strip():
        raise LogFormatError(f"{label}: empty file (expected a header row and data rows)")
    lines = text.splitlines()
    sep = sep if sep is not None else _sniff(label, [line for line in lines if line.strip()])
    if skip_rows is None:
        skip_rows = _column_row(lines, sep, (input_col, output_col))
    else:
        skip_rows = v.integer(skip_rows, "--skip-rows", minimum=0)
        if skip_rows >= len(lines):
            raise ParameterError(f"--skip-rows {skip_rows}: {label} has {len(lines)} lines; expected fewer "
                                 "lines skipped than the file has")
    written = _split(lines[skip_rows], sep)
    headerless = bool(lines[skip_rows].strip()) and all(_is_number(c) for c in written if c)
    if headerless:
        # no column row (DaISy records, MATLAB's save -ascii): the columns are named by their
        # number, 1-based as MATLAB's data(:, k)
        while written and not written[-1]:
            written = written[:-1]  # a separator at the end of the row names no column
        written = [str(k) for k in range(1, len(written) + 1)]
        column_row = (" " if sep == " " else sep).join(written)
        body = "\n".join([column_row, *lines[skip_rows:]])
    else:
        body = "\n".join(lines[skip_rows:])
    frame = read_csv_cells(label, body, as_text=True, sep=r"\s+" if sep == " " else sep)
    header = [str(c).strip() for c in frame.columns]
    frame.columns = header
    listed = ", ".join(repr(c) for c in header)
    where_header = f" (column row at line {skip_rows + 1})" if skip_rows else ""
    # pandas renames a repeated name ('y', 'y.1'); the header row as written tells them apart
    for col, option in zip((input_col, output_col), column_options):
        if col not in header and headerless:
            raise LogFormatError(f"{label}: no column {col!r} ({option}); the file has no column row, so its "
                                 f"{len(header)} columns are named by number: {listed} (1-based)")
        if col not in header:
            raise LogFormatError(f"{label}: no column {col!r} ({option}); the header{where_header} has {listed}")
        where = [i + 1 for i, name in enumerate(written) if name.strip() == col]
        if len(where) > 1:
            raise LogFormatError(
                f"{label}: {len(where)} columns are named {col!r} ({option}; columns "
                f"{', '.join(map(str, where))} of the header); expected one: rename the others")
    u = parse_numeric(label, input_col, frame[input_col].to_numpy(dtype=object))
    y = parse_numeric(label, output_col, frame[output_col].to_numpy(dtype=object))
    time = None
    if ts_s is None:
        name = time_col if time_col is not None else next((c for c in _TIME_NAMES if c in header), None)
        if name is not None and name in header:
            time = (name, parse_numeric(label, name, frame[name].to_numpy(dtype=object)) * t_scale)
    return _assemble(label, p, u, y, ts_s=ts_s, time=time, time_col=time_col, found=f"the header has {listed}",
                     what="column", input_col=input_col, output_col=output_col, input_unit=input_unit,
                     output_unit=output_unit)


# --------------------------------------------------------------------------- MATLAB .mat


def _mat_variables(label: str, p: Path) -> dict[str, Any]:
    """The numeric variables of a .mat file as arrays in MATLAB's shape (v4-v7 by scipy, v7.3 by h5py)."""
    import h5py  # only a v7.3 (HDF5) .mat file needs it

    if h5py.is_hdf5(p):  # v7.3: an HDF5 file; MATLAB writes column-major, so each dataset is transposed
        try:
            with h5py.File(p, "r") as f:
                return {name: np.asarray(f[name][()]).T for name in f
                        if isinstance(f[name], h5py.Dataset) and not name.startswith("#")}
        except OSError as exc:
            raise LogFormatError(f"{label}: not a readable MATLAB v7.3 (HDF5) file: {exc}") from None
    import scipy.io  # only a .mat file needs it: identify on a CSV stays light

    try:
        content = scipy.io.loadmat(p)
    except (ValueError, TypeError, OSError, NotImplementedError) as exc:
        raise LogFormatError(f"{label}: not a readable MATLAB .mat file (v4-v7.3 expected): {exc}") from None
    return {k: val for k, val in content.items() if not k.startswith("__")}


def _mat_vector(label: str, variables: dict[str, Any], spec: str, option: str) -> np.ndarray:
    """The samples a variable (or ``NAME[:,k]``) names, as a float vector."""
    listed = ", ".join(f"{k!r} ({'x'.join(map(str, np.shape(a)))})" for k, a in variables.items()) or "none"
    m = _COLUMN_OF.match(spec)
    name, column = (m["name"], int(m["py"]) if m["py"] is not None else int(m["ml"]) - 1) if m else (spec, None)
    if name not in variables:
        raise LogFormatError(f"{label}: no variable {name!r} ({option}); the file has {listed}")
    raw = variables[name]
    if not isinstance(raw, np.ndarray) or raw.dtype.kind not in "biuf":
        raise LogFormatError(f"{label}: variable {name!r} ({option}) is a {type(raw).__name__} of "
                             f"{getattr(raw, 'dtype', '?')}; expected a numeric vector or matrix")
    arr = np.atleast_2d(raw.astype(float))
    if arr.ndim != 2:
        raise LogFormatError(f"{label}: variable {name!r} ({option}) has shape {raw.shape}; expected a vector "
                             "or a 2-D matrix")
    if column is not None:
        if not 0 <= column < arr.shape[1]:
            raise LogFormatError(f"{label}: {spec!r} ({option}): variable {name!r} has {arr.shape[1]} column(s); "
                                 f"expected a column index 0..{arr.shape[1] - 1} ([:,k]) or 1..{arr.shape[1]} ((:,k))")
        vec = arr[:, column]
    elif 1 in arr.shape:
        vec = arr.ravel()
    else:
        raise LogFormatError(f"{label}: variable {name!r} ({option}) is a {arr.shape[0]}x{arr.shape[1]} matrix; "
                             f"expected a vector: name one column as {name}[:,k] (0-based) or {name}(:,k)")
    bad = np.flatnonzero(~np.isfinite(vec))
    if bad.size:
        raise LogFormatError(f"{label}: variable {spec!r} ({option}) sample {bad[0] + 1} is {vec[bad[0]]!r}; "
                             "expected a finite number")
    return vec


def read_mat_data(path: str | os.PathLike, *, input_col: str, output_col: str, ts_s: float | None = None,
                  time_col: str | None = None, time_unit: str = "s", input_unit: str | None = None,
                  output_unit: str | None = None, column_options: tuple[str, str] = COLUMN_OPTIONS) -> IdData:
    """Identification data from a MATLAB ``.mat`` file (v4-v7 by ``scipy.io.loadmat``, v7.3 by ``h5py``).

    Parameters
    ----------
    path : path-like
    input_col, output_col : str, keyword-only
        Variables of the input and output: a vector, or a column of a matrix as
        ``NAME[:,k]`` (0-based) or ``NAME(:,k)`` (1-based, as MATLAB writes it).
    column_options : (str, str), keyword-only
        The options that named the columns, for the messages (as :func:`read_data`).
    ts_s : float, keyword-only, optional
        Sample time in s; else measured from the time variable.
    time_col : str, keyword-only, optional
        The time variable; default the first of ``time_s``, ``time``, ``t``, ``Time``.
    time_unit : {"s", "ms", "us"}, keyword-only
    input_unit, output_unit : str, keyword-only, optional
        As :func:`read_csv_data`.

    Returns
    -------
    IdData

    Raises
    ------
    LogFormatError
        Not a .mat file, no such variable (those in the file listed with their shapes),
        a matrix without a column named, a non-finite sample, no or irregular sample time.
    ParameterError
        A bad `ts_s` or unit.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, scipy.io
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "run.mat"
    >>> scipy.io.savemat(p, {"u": np.ones((4, 1)), "y": np.c_[np.arange(4.0), -np.arange(4.0)],
    ...                      "t": np.arange(4) * 0.01})
    >>> d = read_mat_data(p, input_col="u", output_col="y[:,1]")
    >>> d.y.tolist(), d.ts_s
    ([-0.0, -1.0, -2.0, -3.0], 0.01)
    """
    p = _check_path(path)
    label = str(p)
    _check_names(input_col, output_col, column_options)
    ts_s = None if ts_s is None else v.positive(ts_s, "--ts")
    t_scale = _time_factor(time_unit)
    variables = _mat_variables(label, p)
    u = _mat_vector(label, variables, input_col, column_options[0])
    y = _mat_vector(label, variables, output_col, column_options[1])
    time = None
    if ts_s is None:
        name = time_col if time_col is not None else next((c for c in _TIME_NAMES if c in variables), None)
        if name is not None and (name in variables or _COLUMN_OF.match(name)):
            time = (name, _mat_vector(label, variables, name, "--time-col") * t_scale)
    found = "the file has " + (", ".join(repr(k) for k in variables) or "no variables")
    return _assemble(label, p, u, y, ts_s=ts_s, time=time, time_col=time_col, found=found, what="variable",
                     input_col=input_col, output_col=output_col, input_unit=input_unit, output_unit=output_unit)


# --------------------------------------------------------------------------- LabVIEW .tdms


def read_tdms_data(path: str | os.PathLike, *, input_col: str, output_col: str, ts_s: float | None = None,
                   time_col: str | None = None, time_unit: str = "s", input_unit: str | None = None,
                   output_unit: str | None = None, group: str | None = None,
                   column_options: tuple[str, str] = COLUMN_OPTIONS) -> IdData:
    """Identification data from a LabVIEW ``.tdms`` file (read by npTDMS).

    Parameters
    ----------
    path : path-like
    input_col, output_col : str, keyword-only
        Channels of the input and output.
    column_options : (str, str), keyword-only
        The options that named the columns, for the messages (as :func:`read_data`).
    ts_s : float, keyword-only, optional
        Sample time in s; else the output channel's ``wf_increment`` (a LabVIEW
        waveform), else measured from the time channel.
    time_col : str, keyword-only, optional
        The time channel; default the first of ``time_s``, ``time``, ``t``, ``Time``.
    time_unit : {"s", "ms", "us"}, keyword-only
        Unit of the time channel (``wf_increment`` is in s).
    input_unit, output_unit : str, keyword-only, optional
        As :func:`read_csv_data`.
    group : str, keyword-only, optional
        The group of the channels; needed only when several groups hold them.

    Returns
    -------
    IdData

    Raises
    ------
    LogFormatError
        Not a TDMS file, no such group or channel (those found listed), channels in
        several groups without `group`, a non-finite sample, no or irregular sample time.
    ParameterError
        A bad `ts_s` or unit.
    """
    from nptdms import TdmsFile  # only a LabVIEW .tdms file needs it

    p = _check_path(path)
    label = str(p)
    _check_names(input_col, output_col, column_options)
    ts_s = None if ts_s is None else v.positive(ts_s, "--ts")
    t_scale = _time_factor(time_unit)
    try:
        tdms = TdmsFile.read(p)
    except Exception as exc:  # npTDMS raises ValueError, KeyError, struct.error... on a bad file
        raise LogFormatError(f"{label}: not a readable LabVIEW TDMS file: {type(exc).__name__}: {exc}") from None
    groups = {g.name: {c.name: c for c in g.channels()} for g in tdms.groups()}
    listed = "; ".join(f"group {g!r}: " + (", ".join(repr(c) for c in chans) or "no channels")
                       for g, chans in groups.items()) or "no groups"
    if group is not None:
        if group not in groups:
            raise LogFormatError(f"{label}: no group {group!r} (--group); the file has {listed}")
        chosen = group
    else:
        holding = [g for g, chans in groups.items() if input_col in chans and output_col in chans]
        if len(holding) > 1:
            raise LogFormatError(f"{label}: groups {', '.join(map(repr, holding))} all have channels "
                                 f"{input_col!r} and {output_col!r}; give --group (the file has {listed})")
        chosen = holding[0] if holding else next((g for g, ch in groups.items() if input_col in ch or output_col in ch),
                                                 next(iter(groups), None))
    channels = groups.get(chosen, {})

    def vector(name: str, option: str) -> np.ndarray:
        if name not in channels:
            where = f"group {chosen!r}" if chosen is not None else "the file"
            raise LogFormatError(f"{label}: no channel {name!r} ({option}) in {where}; the file has {listed}")
        try:
            vec = np.asarray(channels[name][:], dtype=float)
        except (TypeError, ValueError):
            raise LogFormatError(f"{label}: channel {name!r} ({option}) holds {channels[name].dtype}; expected "
                                 "numbers") from None
        bad = np.flatnonzero(~np.isfinite(vec))
        if bad.size:
            raise LogFormatError(f"{label}: channel {name!r} ({option}) sample {bad[0] + 1} is {vec[bad[0]]!r}; "
                                 "expected a finite number")
        return vec

    u = vector(input_col, column_options[0])
    y = vector(output_col, column_options[1])
    time = None
    if ts_s is None:
        name = time_col if time_col is not None else next((c for c in _TIME_NAMES if c in channels), None)
        increment = channels[output_col].properties.get("wf_increment")
        if name is not None and name in channels:
            time = (name, vector(name, "--time-col") * t_scale)
        elif time_col is None and increment is not None and float(increment) > 0:
            ts_s = float(increment)
    return _assemble(label, p, u, y, ts_s=ts_s, time=time, time_col=time_col, found=f"the file has {listed}", what="channel",
                     input_col=input_col, output_col=output_col, input_unit=input_unit, output_unit=output_unit)
