"""Raw experiment logs: read, validate and write them, with their manifest.

A run of the rig (Osman et al. 2015, section 2) is one CSV file with
units in its column names::

    time_s,u_pwm,valve_a_duty,valve_b_duty,position_mm,p1_mpa[,setpoint_mm][,extra...]

``u_pwm`` is the commanded signal (-255..255 PWM counts), ``valve_a_duty`` and
``valve_b_duty`` the 8-bit duties the appendix comparator made of it (0..255,
never both open), ``position_mm`` the encoder reading, ``p1_mpa`` the chamber-1
pressure. Closed-loop runs add ``setpoint_mm``. Extra columns (``xhat_1``,
``force_n``, ...) are allowed and kept.

Beside the logs, ``manifest.json`` names each run: id, file, kind, sample time,
load, orientation, controller and provenance (measured on a rig, or simulated
with the simulator's version and seed). Its format is fixed by the JSON Schema
``pneusid/schemas/manifest.schema.json``::

    {"format": "pneusid-manifest", "version": 1, "runs": [{...}, ...]}

Raw logs are append-only: :func:`write_log` refuses to overwrite a log, and
nothing here modifies or deletes one. Every check on a log raises
:class:`~pneusid.errors.LogFormatError` (or
:class:`~pneusid.errors.ManifestError` for the manifest) naming the file, the
column and the 1-based data row (data row 1 is the line after the header).
"""

from __future__ import annotations

import codecs
import csv
import dataclasses
import difflib
import io
import math
import os
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pneusid._files import atomic_path, packaged_schema, read_json_document, write_json_document
from pneusid._jsonschema import first_error, jsonschema, validator
from pneusid.constants import (  # the log format's names, read here and by the file guard
    CLOSED_LOOP_COLUMNS,
    MEASURED_COLUMNS,
    DUTY_MAX,
    MANIFEST_FORMAT,
    MANIFEST_NAME,
    MANIFEST_VERSION,
    PWM_LIMIT,
    REQUIRED_COLUMNS,
    STROKE_MM,
)
from pneusid.errors import LogFormatError, ManifestError, ParameterError

__all__ = [
    "REQUIRED_COLUMNS",
    "CLOSED_LOOP_COLUMNS",
    "MANIFEST_NAME",
    "MANIFEST_FORMAT",
    "MANIFEST_VERSION",
    "KINDS",
    "SOURCES",
    "PLAUSIBLE_RANGES",
    "Provenance",
    "ManifestEntry",
    "RunLog",
    "make_frame",
    "read_log",
    "write_log",
    "read_manifest",
    "find_run",
    "check_run_id",
    "entry_to_dict",
    "entry_from_dict",
]

KINDS: tuple[str, ...] = ("identification", "validation", "closed-loop")
SOURCES: tuple[str, ...] = ("measured", "simulated")

#: Plausibility bounds of the unbounded columns: (low, high, unit, why). A cell
#: outside them is a corrupt or mis-scaled log (e.g. 1e308), named by column
#: and row before it can reach the identification as a numerical failure. The
#: bounds are wide on purpose: a longer rig or a pre-trigger offset still reads.
#: (u_pwm and the duties have exact bounds, checked as such.)
PLAUSIBLE_RANGES: dict[str, tuple[float, float, str, str]] = {
    "time_s": (-1e6, 1e6, "s", "about 11.6 days either side of 0"),
    "position_mm": (-50 * STROKE_MM, 50 * STROKE_MM, "mm", f"50 times the paper's {STROKE_MM:g} mm stroke"),
    "setpoint_mm": (-50 * STROKE_MM, 50 * STROKE_MM, "mm", f"50 times the paper's {STROKE_MM:g} mm stroke"),
    "p1_mpa": (-100.0, 100.0, "MPa", "100 times a pneumatic supply of 1 MPa"),
}

# Cell texts pandas would read as missing; we report them as NaN cells rather
# than as non-numeric text.
_NAN_TOKENS = frozenset({"nan", "-nan", "+nan", "na", "n/a", "#n/a", "null", "none", "<na>"})


# --------------------------------------------------------------------------
# Manifest records
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Provenance:
    """Where a run came from.

    Parameters
    ----------
    source : {"measured", "simulated"}
        A run on a real rig, or one produced by a simulator.
    simulator_version : str or None
        Version of the simulator; required when `source` is "simulated".
    seed : int or None
        Seed of the simulator's random generator; required when simulated.
    parameters_hash : str or None
        Optional hash of the simulator parameters (e.g. SHA-256 hex).

    Raises
    ------
    ManifestError
        Unknown source, or a simulated run without version and seed.

    Examples
    --------
    >>> Provenance("simulated", simulator_version="0.1.0", seed=3).source
    'simulated'
    """

    source: str
    simulator_version: str | None = None
    seed: int | None = None
    parameters_hash: str | None = None

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise ManifestError(
                f"provenance source must be one of {SOURCES}; got {self.source!r}"
            )
        if self.source == "simulated":
            if not isinstance(self.simulator_version, str) or not self.simulator_version:
                raise ManifestError(
                    "a simulated run needs provenance simulator_version (a non-empty "
                    f"string); got {self.simulator_version!r}"
                )
            if not _is_int(self.seed):
                raise ManifestError(
                    f"a simulated run needs provenance seed (an integer); got {self.seed!r}"
                )
        if self.seed is not None and not _is_int(self.seed):
            raise ManifestError(f"provenance seed must be an integer or None; got {self.seed!r}")
        if self.seed is not None:
            object.__setattr__(self, "seed", int(self.seed))


@dataclass(frozen=True)
class ManifestEntry:
    """One run named in ``manifest.json``.

    Parameters
    ----------
    id : str
        Run id, unique in its manifest (letters, digits, ``._-``).
    file : str
        File name of the CSV log, in the manifest's directory (no path).
    kind : {"identification", "validation", "closed-loop"}
        What the run was for. Closed-loop logs must carry ``setpoint_mm``.
    ts_s : float
        Nominal sample time in s (> 0); checked against the data on read.
    load_kg : float
        Load mass on the rod in kg (>= 0).
    orientation : {"horizontal", "vertical"}
        Mounting of the cylinder.
    controller : str
        E.g. "open-loop", "PFC-O", "PI".
    provenance : Provenance
        Measured or simulated (with version and seed).
    description : str, optional
        Free text.

    Raises
    ------
    ManifestError
        Any field out of its domain, naming the field.

    Examples
    --------
    >>> e = ManifestEntry("id01", "id01.csv", "identification", 0.01, 0.0,
    ...                   "horizontal", "open-loop", Provenance("measured"))
    >>> e.kind, e.ts_s
    ('identification', 0.01)
    """

    id: str
    file: str
    kind: str
    ts_s: float
    load_kg: float
    orientation: str
    controller: str
    provenance: Provenance
    description: str = ""

    def __post_init__(self) -> None:
        # The JSON Schema says the same; checking here too gives the error at
        # construction time, naming the field, for entries built in Python.
        try:
            validator("manifest.schema.json", "run").validate(entry_to_dict(self))
        except jsonschema.ValidationError as exc:
            raise ManifestError(f"manifest entry {self.id!r}: {_schema_message(exc)}") from None
        object.__setattr__(self, "ts_s", float(self.ts_s))
        object.__setattr__(self, "load_kg", float(self.load_kg))
        if not math.isfinite(self.ts_s) or not math.isfinite(self.load_kg):
            raise ManifestError(
                f"manifest entry {self.id!r}: ts_s and load_kg must be finite; "
                f"got ts_s={self.ts_s!r}, load_kg={self.load_kg!r}"
            )

    @property
    def required_columns(self) -> tuple[str, ...]:
        """Columns a log of this kind and provenance must have: a measured log only
        :data:`~pneusid.constants.MEASURED_COLUMNS` (a rig may have no pressure sensor),
        a simulated one every raw-log column; a closed-loop run adds ``setpoint_mm``."""
        base = MEASURED_COLUMNS if self.provenance.source == "measured" else REQUIRED_COLUMNS
        return base + ("setpoint_mm",) if self.kind == "closed-loop" else base


def entry_to_dict(entry: ManifestEntry) -> dict[str, Any]:
    """The JSON form of a manifest entry (one item of ``"runs"``).

    Parameters
    ----------
    entry : ManifestEntry

    Returns
    -------
    dict
        Plain JSON types; ``provenance`` is a nested dict.

    Examples
    --------
    >>> e = ManifestEntry("r1", "r1.csv", "validation", 0.01, 5.0, "vertical",
    ...                   "open-loop", Provenance("simulated", "0.1.0", 7))
    >>> entry_from_dict(entry_to_dict(e)) == e
    True
    """
    if not isinstance(entry, ManifestEntry):
        raise TypeError(f"entry must be a ManifestEntry; got {type(entry).__name__}")
    prov = entry.provenance
    if not isinstance(prov, Provenance):
        raise TypeError(f"provenance must be a Provenance; got {type(prov).__name__}")
    return {
        "id": entry.id,
        "file": entry.file,
        "kind": entry.kind,
        "ts_s": entry.ts_s,
        "load_kg": entry.load_kg,
        "orientation": entry.orientation,
        "controller": entry.controller,
        "provenance": dataclasses.asdict(prov),
        "description": entry.description,
    }


def entry_from_dict(d: Mapping[str, Any]) -> ManifestEntry:
    """Build a :class:`ManifestEntry` from its JSON form, validated by the schema.

    Parameters
    ----------
    d : mapping
        One item of the manifest's ``"runs"`` list.

    Returns
    -------
    ManifestEntry

    Raises
    ------
    ManifestError
        The mapping fails the run schema (the message names the field).

    Examples
    --------
    >>> entry_from_dict({"id": "a", "file": "a.csv", "kind": "identification",
    ...     "ts_s": 0.01, "load_kg": 0, "orientation": "horizontal",
    ...     "controller": "open-loop", "provenance": {"source": "measured"}}).load_kg
    0.0
    """
    if not isinstance(d, Mapping):
        raise TypeError(f"a manifest run must be a mapping; got {type(d).__name__}")
    try:
        validator("manifest.schema.json", "run").validate(dict(d))
    except jsonschema.ValidationError as exc:
        raise ManifestError(f"manifest run {d.get('id', '?')!r}: {_schema_message(exc)}") from None
    fields = dict(d)
    fields["provenance"] = Provenance(**fields["provenance"])
    return ManifestEntry(**fields)


# --------------------------------------------------------------------------
# The log itself
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RunLog:
    """A validated raw log: its data, sample time, path and manifest entry.

    Attributes
    ----------
    data : pandas.DataFrame
        All columns of the CSV; the checked columns as float64, in file order.
    ts_s : float
        Sample time in s: the manifest's when there is an entry (checked
        against the data), else the median of ``diff(time_s)``.
    path : pathlib.Path
        The CSV file.
    entry : ManifestEntry or None
        The manifest entry naming this file, or None for a log outside any
        manifest.
    """

    data: pd.DataFrame
    ts_s: float
    path: Path
    entry: ManifestEntry | None

    def _column(self, name: str) -> np.ndarray:
        """Column `name` as a fresh float64 array (a copy: callers may modify it)."""
        return self.data[name].to_numpy(dtype=np.float64, copy=True)

    @property
    def time_s(self) -> np.ndarray:
        """Time stamps in s, shape (N,)."""
        return self._column("time_s")

    @property
    def u_pwm(self) -> np.ndarray:
        """Commanded signal in PWM counts (-255..255), shape (N,)."""
        return self._column("u_pwm")

    @property
    def position_mm(self) -> np.ndarray:
        """Rod position in mm, shape (N,)."""
        return self._column("position_mm")

    @property
    def p1_mpa(self) -> np.ndarray:
        """Chamber-1 pressure in MPa, shape (N,).

        Raises
        ------
        LogFormatError
            The log has no ``p1_mpa`` column (a measured log of a rig without a
            pressure sensor); :meth:`has` tells beforehand.
        """
        if "p1_mpa" not in self.data.columns:
            raise LogFormatError(f"{self.path}: no p1_mpa column (the rig that recorded it has no pressure "
                                 "sensor); this use needs the chamber-1 pressure")
        return self._column("p1_mpa")

    def has(self, column: str) -> bool:
        """True when the log holds `column` (a measured log may lack ``p1_mpa`` and the
        valve duties: :data:`~pneusid.constants.OPTIONAL_MEASURED_COLUMNS`)."""
        return column in self.data.columns

    @property
    def setpoint_mm(self) -> np.ndarray | None:
        """Setpoint in mm, shape (N,), or None when the log has none."""
        if "setpoint_mm" not in self.data.columns:
            return None
        return self._column("setpoint_mm")

    @property
    def run_id(self) -> str | None:
        """The manifest id, or None outside any manifest."""
        return None if self.entry is None else self.entry.id

    @property
    def is_simulated(self) -> bool:
        """True when the manifest says the run came from a simulator."""
        return self.entry is not None and self.entry.provenance.source == "simulated"

    def __len__(self) -> int:
        return len(self.data)


def make_frame(
    *,
    time_s: Any,
    u_pwm: Any,
    valve_a_duty: Any,
    valve_b_duty: Any,
    position_mm: Any,
    p1_mpa: Any,
    setpoint_mm: Any = None,
    extra: Mapping[str, Any] | None = None,
) -> pd.DataFrame:
    """Assemble a log DataFrame in the canonical column order.

    Parameters
    ----------
    time_s, u_pwm, valve_a_duty, valve_b_duty, position_mm, p1_mpa : array_like, shape (N,)
        The required columns (units as in their names).
    setpoint_mm : array_like, shape (N,), optional
        For closed-loop runs.
    extra : mapping of str to array_like, optional
        Further columns, kept after the required ones in mapping order.

    Returns
    -------
    pandas.DataFrame
        Columns ``REQUIRED_COLUMNS`` (+ ``setpoint_mm``) (+ extras). Values are
        not checked here; :func:`write_log` checks them.

    Raises
    ------
    LogFormatError
        Columns of different lengths, or not one-dimensional.

    Examples
    --------
    >>> f = make_frame(time_s=[0, 0.01], u_pwm=[255, 0], valve_a_duty=[255, 0],
    ...                valve_b_duty=[0, 0], position_mm=[10, 11.5], p1_mpa=[0.3, 0.4])
    >>> list(f.columns) == list(REQUIRED_COLUMNS)
    True
    """
    cols: dict[str, Any] = {
        "time_s": time_s,
        "u_pwm": u_pwm,
        "valve_a_duty": valve_a_duty,
        "valve_b_duty": valve_b_duty,
        "position_mm": position_mm,
        "p1_mpa": p1_mpa,
    }
    if setpoint_mm is not None:
        cols["setpoint_mm"] = setpoint_mm
    for name, values in (extra or {}).items():
        if name in cols:
            raise LogFormatError(f"extra column {name!r} duplicates a standard column")
        cols[name] = values
    arrays = {name: np.asarray(v) for name, v in cols.items()}
    for name, a in arrays.items():
        if a.ndim != 1:
            raise LogFormatError(f"column {name!r} must be one-dimensional; got shape {a.shape}")
    n = len(arrays["time_s"])
    for name, a in arrays.items():
        if len(a) != n:
            raise LogFormatError(
                f"column {name!r} has {len(a)} samples; expected {n} like 'time_s'"
            )
    return pd.DataFrame(arrays)


def read_log(path: str | os.PathLike, *, jitter_tolerance: float = 0.05) -> RunLog:
    """Read and validate one raw log.

    If a ``manifest.json`` sits in the same directory and names this file, its
    entry is attached and checked against the data (sample time, and the
    ``setpoint_mm`` column for closed-loop runs). A CSV outside any manifest,
    or one the manifest does not name, reads with ``entry=None`` and the sample
    time measured from the data.

    Parameters
    ----------
    path : path-like
        The CSV file.
    jitter_tolerance : float, keyword-only
        Largest allowed relative deviation of any sampling interval from the
        median interval, and of the median from the manifest's ``ts_s``
        (0 < tolerance < 1; default 5 %).

    Returns
    -------
    RunLog

    Raises
    ------
    LogFormatError
        Missing or empty file; not UTF-8 text (UTF-8 with a BOM reads; the
        message says what came instead: UTF-16, binary, Latin-1...); missing,
        misspelt or duplicated column; non-numeric, NaN, blank or infinite
        cell; a value outside :data:`PLAUSIBLE_RANGES`; time not strictly increasing
        or duplicated; sampling jitter above the tolerance; ``u_pwm`` outside
        -255..255; valve duties outside 0..255; both valves open in one sample.
        The message names the file, the column and the 1-based data row.
    ManifestError
        The manifest beside the file is malformed, or its ``ts_s`` disagrees
        with the data.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "mine.csv"
    >>> _ = p.write_text("time_s,u_pwm,valve_a_duty,valve_b_duty,position_mm,p1_mpa\\n"
    ...                  "0.00,255,255,0,10.0,0.31\\n0.01,255,255,0,11.5,0.33\\n"
    ...                  "0.02,-255,0,255,12.4,0.30\\n")
    >>> log = read_log(p)
    >>> log.entry is None, round(log.ts_s, 6), log.position_mm.tolist()
    (True, 0.01, [10.0, 11.5, 12.4])
    """
    tol = _check_tolerance(jitter_tolerance)
    path = Path(path)
    label = str(path)
    if not path.exists():
        raise LogFormatError(f"{label}: log file not found")
    if not path.is_file():
        raise LogFormatError(f"{label}: not a regular file")
    entry = _entry_beside(path)
    text = decode_text(label, path.read_bytes())
    if not text.strip():
        raise LogFormatError(f"{label}: empty file (0 bytes of data; expected a header and rows)")
    try:
        header = next(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise LogFormatError(f"{label}: not a readable CSV header line: {exc}") from None
    required = entry.required_columns if entry is not None else REQUIRED_COLUMNS
    _check_columns(label, header, required)
    frame = _read_fast(label, text)
    if frame is None:
        frame = _read_cellwise(label, text)
    ts_s = _check_values(label, frame, entry, tol)
    return RunLog(data=frame, ts_s=ts_s, path=path, entry=entry)


def write_log(
    path: str | os.PathLike,
    data: pd.DataFrame | Mapping[str, Any],
    entry: ManifestEntry | None,
    *,
    manifest: str | os.PathLike | None = None,
    jitter_tolerance: float = 0.05,
    published_by: str | None = None,
) -> Path:
    """Validate a log, write it atomically, and append its entry to the manifest.

    The data pass the same checks as :func:`read_log` (a bad log is never
    written). The CSV is written through :func:`pneusid._files.atomic_path`
    with Python's shortest round-trip float repr, so reading it back gives the
    same float64 values bit for bit. Then ``manifest.json`` is rewritten
    atomically with `entry` appended (created if absent). Raw logs are
    append-only: an existing file is never overwritten.

    Parameters
    ----------
    path : path-like
        The CSV to create. Its name must equal ``entry.file``.
    data : pandas.DataFrame or mapping of str to array_like
        Columns ``REQUIRED_COLUMNS`` (+ ``setpoint_mm`` for closed-loop runs),
        extras allowed; written in the given column order, without index.
    entry : ManifestEntry or None
        The run's manifest entry; None writes the CSV only (a log outside any
        manifest).
    manifest : path-like, keyword-only, optional
        The manifest to update; default ``manifest.json`` beside `path`. It
        must be in the same directory as `path` (entries name bare files) and
        be named ``manifest.json`` (the name :func:`read_log` looks for).
    jitter_tolerance : float, keyword-only
        As in :func:`read_log`.
    published_by : str, keyword-only, optional
        Record in the manifest (``"published_by"``) that its folder is the run
        folder of this publisher, which rebuilds it whole
        (:func:`pneusid.runstore.publish_runs` sets it). An existing manifest
        keeps the mark it has.

    Returns
    -------
    pathlib.Path
        The written log.

    Raises
    ------
    FileExistsError
        `path` exists already (raw logs are never overwritten).
    LogFormatError
        The data fail a check of :func:`read_log`.
    ManifestError
        The manifest is malformed, already has a run with this id or file,
        its directory differs from the log's, or ``entry.file`` is not the
        log's name, or ``entry.ts_s`` disagrees with the data.

    Notes
    -----
    The CSV is written before the manifest: if the manifest write failed, the
    log would exist without an entry and read with ``entry=None`` -- never an
    entry pointing at a missing file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> f = make_frame(time_s=[0, 0.01, 0.02], u_pwm=[255, 0, -255],
    ...                valve_a_duty=[255, 0, 0], valve_b_duty=[0, 0, 255],
    ...                position_mm=[10, 11.5, 11.0], p1_mpa=[0.3, 0.4, 0.2])
    >>> e = ManifestEntry("run1", "run1.csv", "identification", 0.01, 0.0,
    ...                   "horizontal", "open-loop", Provenance("measured"))
    >>> write_log(d / "run1.csv", f, e).name
    'run1.csv'
    >>> find_run("run1", d).entry.id
    'run1'
    """
    tol = _check_tolerance(jitter_tolerance)
    path = Path(path)
    label = str(path)
    if entry is not None and not isinstance(entry, ManifestEntry):
        raise TypeError(f"entry must be a ManifestEntry or None; got {type(entry).__name__}")
    frame = _as_frame(label, data)
    manifest_path = Path(manifest) if manifest is not None else path.parent / MANIFEST_NAME
    runs: list[ManifestEntry] = []
    if entry is not None:
        if entry.file != path.name:
            raise ManifestError(
                f"entry {entry.id!r} names file {entry.file!r}, but the log is written to "
                f"{path.name!r}"
            )
        if manifest_path.resolve().parent != path.resolve().parent:
            raise ManifestError(
                f"manifest {manifest_path} must be in the log's directory {path.parent}"
            )
        if manifest_path.name != MANIFEST_NAME:
            raise ManifestError(
                f"manifest {manifest_path} must be named {MANIFEST_NAME!r} (the name read_log looks for)"
            )
        if manifest_path.exists():
            runs = list(read_manifest(manifest_path, check_files=False))
        for other in runs:
            if other.id == entry.id:
                raise ManifestError(
                    f"{manifest_path}: run id {entry.id!r} is already in the manifest "
                    f"(file {other.file!r}); run ids must be unique"
                )
            if other.file == entry.file:
                raise ManifestError(
                    f"{manifest_path}: file {entry.file!r} is already named by run {other.id!r}"
                )
    if path.exists():
        raise FileExistsError(f"{label}: refusing to overwrite an existing raw log")
    required = entry.required_columns if entry is not None else REQUIRED_COLUMNS
    _check_columns(label, [str(c) for c in frame.columns], required)
    if len(frame) == 0:
        raise LogFormatError(f"{label}: empty log (no data rows)")
    checked = {c: _coerce_numeric(label, c, frame[c]) for c in frame.columns if c in CLOSED_LOOP_COLUMNS}
    _check_values(label, pd.DataFrame(checked), entry, tol)
    # Integer columns (duties) are written as integers; the rest as float64.
    numeric = frame.assign(
        **{c: v for c, v in checked.items() if frame[c].dtype.kind not in "iu"}
    )

    with atomic_path(path, role="raw-log") as tmp:
        # float_format=None: pandas writes repr(float), the shortest string
        # that parses back to the same double -- exact round trip.
        numeric.to_csv(tmp, index=False, lineterminator="\n")
    if entry is not None:
        _write_manifest(manifest_path, [*runs, entry], published_by=published_by)
    return path


# --------------------------------------------------------------------------
# Manifest I/O
# --------------------------------------------------------------------------


def read_manifest(
    path_or_dir: str | os.PathLike, *, check_files: bool = True
) -> tuple[ManifestEntry, ...]:
    """Read and validate ``manifest.json``.

    Parameters
    ----------
    path_or_dir : path-like
        The manifest file, or the directory holding ``manifest.json``.
    check_files : bool, keyword-only
        Also check that every named log exists beside the manifest (default).

    Returns
    -------
    tuple of ManifestEntry
        In file order.

    Raises
    ------
    ManifestError
        Missing file, invalid JSON, wrong format/version, a run failing the
        schema (the message gives its index and field), duplicated ids or
        files, or (with `check_files`) a run whose log file is missing.

    Examples
    --------
    >>> import tempfile, pathlib, json
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "manifest.json").write_text(json.dumps(
    ...     {"format": "pneusid-manifest", "version": 1, "runs": []}))
    >>> read_manifest(d)
    ()
    """
    p = Path(path_or_dir)
    if p.is_dir():
        p = p / MANIFEST_NAME
    if not p.exists():
        raise ManifestError(f"{p}: manifest not found")
    doc = read_json_document(p, format=MANIFEST_FORMAT, version=MANIFEST_VERSION, error=ManifestError,
                             what="manifest format")
    error = first_error(doc, "manifest.schema.json")
    if error is not None:
        raise ManifestError(f"{p}: {_schema_message(error)}")
    entries = tuple(entry_from_dict(run) for run in doc["runs"])
    seen_ids: dict[str, int] = {}
    seen_files: dict[str, int] = {}
    for i, e in enumerate(entries):
        if e.id in seen_ids:
            raise ManifestError(
                f"{p}: runs[{i}] repeats run id {e.id!r} (first at runs[{seen_ids[e.id]}])"
            )
        if e.file in seen_files:
            raise ManifestError(
                f"{p}: runs[{i}] ({e.id!r}) repeats file {e.file!r} "
                f"(first at runs[{seen_files[e.file]}])"
            )
        seen_ids[e.id] = i
        seen_files[e.file] = i
        if check_files and not (p.parent / e.file).is_file():
            raise ManifestError(
                f"{p}: runs[{i}] ({e.id!r}) names file {e.file!r}, which is missing "
                f"from {p.parent}"
            )
    return entries


def find_run(
    run_id: str, directory: str | os.PathLike, *, jitter_tolerance: float = 0.05
) -> RunLog:
    """Read the log of run `run_id` from the manifest in `directory`.

    Parameters
    ----------
    run_id : str
        The manifest id.
    directory : path-like
        Directory holding ``manifest.json`` and the logs.
    jitter_tolerance : float, keyword-only
        As in :func:`read_log`.

    Returns
    -------
    RunLog
        With its manifest entry attached.

    Raises
    ------
    ManifestError
        No such id (the message lists the known ids), or its file is missing.
    LogFormatError
        The log fails a check of :func:`read_log`.

    Examples
    --------
    >>> import tempfile, pathlib, json
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "manifest.json").write_text(json.dumps(
    ...     {"format": "pneusid-manifest", "version": 1, "runs": []}))
    >>> find_run("nope", d)
    Traceback (most recent call last):
    ...
    pneusid.errors.ManifestError: ...: no run 'nope'; known ids: (none)
    """
    directory = Path(directory)
    entries = read_manifest(directory, check_files=False)
    for i, e in enumerate(entries):
        if e.id == run_id:
            log_path = directory / e.file
            if not log_path.is_file():
                raise ManifestError(
                    f"{directory / MANIFEST_NAME}: runs[{i}] ({e.id!r}) names file "
                    f"{e.file!r}, which is missing from {directory}"
                )
            return read_log(log_path, jitter_tolerance=jitter_tolerance)
    known = ", ".join(repr(e.id) for e in entries) or "(none)"
    raise ManifestError(f"{directory / MANIFEST_NAME}: no run {run_id!r}; known ids: {known}")


# --------------------------------------------------------------------------
# Private helpers: one per kind of input
# --------------------------------------------------------------------------


def _is_int(x: Any) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


@lru_cache(maxsize=1)
def _schema() -> dict:
    return packaged_schema("manifest.schema.json")


def _schema_message(error: jsonschema.ValidationError) -> str:
    where = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in error.absolute_path)
    where = where.lstrip(".") or "(top level)"
    return f"{where}: {error.message}"


def _entry_beside(path: Path) -> ManifestEntry | None:
    manifest_path = path.parent / MANIFEST_NAME
    if not manifest_path.is_file():
        return None
    for e in read_manifest(manifest_path, check_files=False):
        if e.file == path.name:
            return e
    return None


def _write_manifest(path: Path, entries: list[ManifestEntry], *, published_by: str | None = None) -> None:
    doc: dict[str, Any] = {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION}
    if published_by is None and path.is_file():
        published_by = read_json_document(path, format=MANIFEST_FORMAT, version=MANIFEST_VERSION,
                                          error=ManifestError, what="manifest format").get("published_by")
    if published_by is not None:
        doc["published_by"] = published_by
    doc["runs"] = [entry_to_dict(e) for e in entries]
    validator("manifest.schema.json").validate(doc)  # our own output must pass our schema
    write_json_document(path, doc, role="manifest")


def decode_text(label: str, raw: bytes) -> str:
    """The bytes of a log as text: UTF-8 (a BOM allowed), else a message naming what came.

    One of the raw-log reader's checks that :func:`pneusid.ident.iddata.read_csv_data`
    applies to any CSV too (with :func:`read_csv_cells` and :func:`parse_numeric`).

    Parameters
    ----------
    label : str
        The file, as messages name it.
    raw : bytes
        The file's content.

    Returns
    -------
    str

    Raises
    ------
    LogFormatError
        UTF-16/32 text, a NUL byte, or bytes that are not UTF-8, with the offset and line.
    """
    for bom, name in ((codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
                      (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16")):
        if raw.startswith(bom):
            raise LogFormatError(
                f"{label}: {name} text (byte-order mark {raw[:len(bom)].hex(' ')}); expected UTF-8 "
                "-- save the log again as UTF-8"
            )
    nul = raw.find(b"\x00")
    if nul >= 0:
        line = raw.count(b"\n", 0, nul) + 1
        raise LogFormatError(
            f"{label}: NUL byte at offset {nul} (line {line}): binary data or "
            "UTF-16/32 text; expected a UTF-8 CSV text file"
        )
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise LogFormatError(
            f"{label}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}, line {line}); "
            "expected a UTF-8 CSV -- if it was saved as Latin-1 or Windows-1252, save it again as UTF-8"
        ) from None


def check_run_id(run_id: Any, name: str = "run_id") -> str:
    """A run id the manifest schema accepts (letters, digits, ``._-``), returned unchanged.

    Parameters
    ----------
    run_id : str
    name : str
        The argument or option in the message (e.g. ``"--run-id"``).

    Raises
    ------
    ParameterError
        Not a string matching the schema's id pattern.

    Examples
    --------
    >>> check_run_id("sim-1")
    'sim-1'
    >>> check_run_id("../x", "--run-id")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: --run-id must be a run id of letters, digits and ._- starting with a letter or digit; got '../x'
    """
    pattern = _schema()["$defs"]["run"]["properties"]["id"]["pattern"]
    if not isinstance(run_id, str) or re.fullmatch(pattern, run_id) is None:
        raise ParameterError(
            f"{name} must be a run id of letters, digits and ._- starting with a letter or digit; "
            f"got {run_id!r}"
        )
    return run_id


def _check_tolerance(tol: Any) -> float:
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating, np.integer)):
        raise TypeError(f"jitter_tolerance must be a number; got {type(tol).__name__}")
    tol = float(tol)
    if not 0.0 < tol < 1.0:
        raise LogFormatError(f"jitter_tolerance must be in (0, 1); got {tol!r}")
    return tol


def _check_columns(label: str, header: list[str], required: tuple[str, ...]) -> None:
    """Every required column present once; suggest the close match for a misspelling."""
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise LogFormatError(f"{label}: column {name!r} appears more than once in the header")
        seen.add(name)
    missing = [c for c in required if c not in seen]
    if not missing:
        return
    unused = [c for c in header if c not in required]
    name = missing[0]
    close = difflib.get_close_matches(name, unused, n=1, cutoff=0.6)
    if close:
        raise LogFormatError(
            f"{label}: required column {name!r} is missing; found column {close[0]!r} "
            f"-- did you mean {name!r}?"
        )
    raise LogFormatError(
        f"{label}: required column {name!r} is missing; expected columns {list(required)}, "
        f"found {header}"
    )


def read_csv_cells(label: str, text: str, *, as_text: bool, sep: str = ",") -> pd.DataFrame:
    """The CSV `text` as a DataFrame (every cell a string with `as_text`, else pandas' own parse).

    Parameters
    ----------
    label : str
        The file, as messages name it.
    text : str
    as_text : bool, keyword-only
        Keep every cell as text (no NA guessing), for :func:`parse_numeric` to name a bad cell.
    sep : str, keyword-only
        The separator (pandas' ``sep``; a regular expression such as ``\\s+`` for whitespace); default a comma.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    LogFormatError
        Not a readable CSV, or a header without data rows.
    """
    options = dict(dtype=str, keep_default_na=False, na_filter=False) if as_text else {}
    try:
        # index_col=False: rows with one field more than the header (a separator at the end of each
        # line, as ROS bag exports and some DAQs write) would otherwise make pandas take the first
        # column for the index and shift every name onto the next column's values, silently
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", pd.errors.ParserWarning)
            raw = pd.read_csv(io.StringIO(text), skip_blank_lines=True, sep=sep, index_col=False, **options)
    except (pd.errors.ParserError, ValueError) as exc:
        raise LogFormatError(f"{label}: not a readable CSV: {exc}") from None
    if any(issubclass(w.category, pd.errors.ParserWarning) for w in caught):
        _refuse_data_beyond_the_header(label, text, sep, len(raw.columns))
    if len(raw) == 0:
        raise LogFormatError(f"{label}: empty file (a header but no data rows)")
    return raw


def _refuse_data_beyond_the_header(label: str, text: str, sep: str, n_names: int) -> None:
    """Fields past the header's names are allowed only empty (a trailing separator); a value there
    would be lost, so the row that holds one is named."""
    lines = [line for line in text.splitlines() if line.strip()][1:]
    rows = ([line.split() for line in lines] if sep == r"\s+" else csv.reader(lines, delimiter=sep))
    for i, fields in enumerate(rows):
        if any(f.strip() for f in fields[n_names:]):
            raise LogFormatError(f"{label}, row {i + 1}: {len(fields)} fields, but the header names {n_names} "
                                 "columns; expected one value per named column (a value past the last name "
                                 "would be lost)")


def _read_fast(label: str, text: str) -> pd.DataFrame | None:
    """pandas' own parser (correctly rounded in pandas >= 3; the bit-exact
    round-trip test guards it); None when a checked column is not all finite
    numbers, so that :func:`_read_cellwise` can name the culprit cell."""
    frame = read_csv_cells(label, text, as_text=False)
    checked = [c for c in frame.columns if c in CLOSED_LOOP_COLUMNS]
    out = {}
    for name in checked:
        col = frame[name]
        if col.dtype.kind not in "iuf":
            return None
        values = col.to_numpy(dtype=np.float64)
        if not np.isfinite(values).all():
            return None
        out[name] = values
    return frame.assign(**out)


def _read_cellwise(label: str, text: str) -> pd.DataFrame:
    """Every cell as text, converted column by column, naming bad cells."""
    raw = read_csv_cells(label, text, as_text=True)
    data = {}
    for name in raw.columns:
        if name in CLOSED_LOOP_COLUMNS:
            data[name] = parse_numeric(label, name, raw[name].to_numpy(dtype=object))
        else:
            data[name] = _parse_extra(raw[name])
    return pd.DataFrame(data, columns=list(raw.columns))


def parse_numeric(label: str, name: str, text: np.ndarray) -> np.ndarray:
    """Cell texts of one checked column -> float64, naming the first bad cell.

    Parameters
    ----------
    label : str
        The file, as messages name it.
    name : str
        The column.
    text : ndarray of object
        Its cells as text (:func:`read_csv_cells` with ``as_text=True``).

    Returns
    -------
    ndarray of float64
        Parsed correctly rounded (an exact round trip of what :func:`write_log` wrote).

    Raises
    ------
    LogFormatError
        A blank, non-numeric, NaN or infinite cell, naming its row and text.
    """
    stripped = np.char.strip(text.astype(str))
    blank = stripped == ""
    lowered = np.char.lower(stripped)
    nan_text = np.isin(lowered, list(_NAN_TOKENS))
    coerced = pd.to_numeric(pd.Series(stripped, dtype=object), errors="coerce").to_numpy(
        dtype=np.float64
    )
    not_a_number = np.isnan(coerced) & ~blank & ~nan_text
    _raise_first(label, name, blank, "expected a number, found a blank cell")
    _raise_first(label, name, not_a_number, "expected a number, found {text!r}", stripped)
    _raise_first(label, name, nan_text, "expected a number, found NaN ({text!r})", stripped)
    _raise_first(label, name, ~np.isfinite(coerced), "expected a finite number, found {text!r}", stripped)
    # Python's float() (via numpy) parses correctly rounded: exact round trip
    # of what write_log wrote; pandas' fast parser is not guaranteed to be.
    return stripped.astype(np.float64)


def _parse_extra(column: pd.Series) -> pd.Series | np.ndarray:
    """Extra columns: float64 when every cell is a number, else kept as text."""
    text = np.char.strip(column.to_numpy(dtype=object).astype(str))
    try:
        return text.astype(np.float64)
    except ValueError:
        return column


def _coerce_numeric(label: str, name: str, column: pd.Series) -> np.ndarray:
    """A DataFrame column to be written -> float64, naming the first bad cell."""
    values = column.to_numpy()
    if values.dtype.kind in "biuf":
        out = values.astype(np.float64)
    else:
        obj = values.astype(object)
        coerced = pd.to_numeric(pd.Series(obj, dtype=object), errors="coerce").to_numpy(dtype=np.float64)
        isnull = pd.isna(pd.Series(obj, dtype=object)).to_numpy()
        bad = np.isnan(coerced) & ~isnull
        _raise_first(label, name, bad, "expected a number, found {text!r}", obj)
        out = coerced
    _raise_first(label, name, np.isnan(out), "expected a number, found NaN")
    _raise_first(label, name, ~np.isfinite(out), "expected a finite number, found {text!r}", out)
    return out


def _as_frame(label: str, data: Any) -> pd.DataFrame:
    if isinstance(data, pd.DataFrame):
        frame = data
    elif isinstance(data, Mapping):
        try:
            frame = pd.DataFrame(dict(data))
        except ValueError as exc:
            raise LogFormatError(f"{label}: cannot make a table of the data: {exc}") from None
    else:
        raise TypeError(f"data must be a pandas DataFrame or a mapping; got {type(data).__name__}")
    bad = [c for c in frame.columns if not isinstance(c, str)]
    if bad:
        raise TypeError(f"{label}: column names must be strings; got {bad[0]!r}")
    return frame.reset_index(drop=True)


def _raise_first(
    label: str, column: str, mask: np.ndarray, what: str, text: np.ndarray | None = None
) -> None:
    """Raise LogFormatError at the first True of `mask` (data rows are 1-based)."""
    if not mask.any():
        return
    i = int(np.argmax(mask))
    count = int(np.count_nonzero(mask))
    more = f" ({count - 1} more such rows)" if count > 1 else ""
    value = text[i] if text is not None else None
    if isinstance(value, np.generic):
        value = value.item()  # repr 300.0, not np.float64(300.0)
    detail = what.format(text=value)
    raise LogFormatError(f"{label}, column {column!r}, row {i + 1}: {detail}{more}")


def _check_values(
    label: str, frame: pd.DataFrame, entry: ManifestEntry | None, tol: float
) -> float:
    """Physical checks on the numeric columns; returns the sample time in s."""
    for name, (low, high, unit, why) in PLAUSIBLE_RANGES.items():
        if name in frame.columns:
            values = frame[name].to_numpy(dtype=np.float64)
            _raise_first(
                label, name, (values < low) | (values > high),
                f"expected {low:g}..{high:g} {unit} ({why}), found {{text!r}}", values,
            )
    t = frame["time_s"].to_numpy(dtype=np.float64)
    if len(t) < 2:
        raise LogFormatError(
            f"{label}, column 'time_s': expected at least 2 rows to measure the sample time; "
            f"found {len(t)}"
        )
    dt = np.diff(t)
    # dt[i] is the interval from data row i+1 to row i+2 (1-based rows).
    bad = dt <= 0
    if bad.any():
        i = int(np.argmax(bad))
        what = "duplicated time stamp" if dt[i] == 0 else "time goes backwards"
        raise LogFormatError(
            f"{label}, column 'time_s', row {i + 2}: {what}; expected strictly increasing "
            f"time, found {float(t[i + 1])!r} after {float(t[i])!r} (row {i + 1})"
        )
    ts_measured = float(np.median(dt))
    deviation = np.abs(dt - ts_measured) / ts_measured
    worst = int(np.argmax(deviation))
    if deviation[worst] > tol:
        raise LogFormatError(
            f"{label}, column 'time_s', row {worst + 2}: sampling jitter above "
            f"{tol:.1%}; measured Ts = {ts_measured:.6g} s, worst interval "
            f"{dt[worst]:.6g} s between rows {worst + 1} and {worst + 2} "
            f"({deviation[worst]:.1%} off)"
        )
    if entry is not None and abs(ts_measured - entry.ts_s) > tol * entry.ts_s:
        raise ManifestError(
            f"{label}: manifest run {entry.id!r} gives ts_s = {entry.ts_s!r} s but the data "
            f"are sampled at Ts = {ts_measured:.6g} s (median of diff(time_s))"
        )

    u = frame["u_pwm"].to_numpy(dtype=np.float64)
    _raise_first(
        label, "u_pwm", np.abs(u) > PWM_LIMIT,
        f"expected -{PWM_LIMIT:g}..{PWM_LIMIT:g} PWM counts, found {{text!r}}", u,
    )
    if "valve_a_duty" not in frame.columns and "valve_b_duty" not in frame.columns:
        return entry.ts_s if entry is not None else ts_measured  # a measured log without duties
    for name in ("valve_a_duty", "valve_b_duty"):
        if name not in frame.columns:  # one valve's duty without the other's reads as a typo
            raise LogFormatError(f"{label}: column {name!r} is missing beside its valve's pair; a measured log "
                                 "has both valve duty columns or neither")
    duty_a = frame["valve_a_duty"].to_numpy(dtype=np.float64)
    duty_b = frame["valve_b_duty"].to_numpy(dtype=np.float64)
    for name, duty in (("valve_a_duty", duty_a), ("valve_b_duty", duty_b)):
        _raise_first(
            label, name, (duty < 0) | (duty > DUTY_MAX),
            f"expected a duty in 0..{DUTY_MAX:g}, found {{text!r}}", duty,
        )
    both = (duty_a > 0) & (duty_b > 0)
    if both.any():
        i = int(np.argmax(both))
        raise LogFormatError(
            f"{label}, columns 'valve_a_duty'/'valve_b_duty', row {i + 1}: both valves open "
            f"in the same sample (A = {float(duty_a[i])!r}, B = {float(duty_b[i])!r}); expected at most "
            f"one open (appendix comparator)"
        )
    return entry.ts_s if entry is not None else ts_measured
