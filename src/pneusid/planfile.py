"""The excitation plan as files for a DAQ or a target: CSV, JSON and a C99 header.

:func:`write_plan` (``pneusid excite -o PLAN``) writes, side by side,

- ``PLAN.csv``: the plan sample by sample, ``time_s, u_pwm`` -- what a DAQ
  plays, open loop (without the guard: prefer the header, or
  :func:`pneusid.excitation.run_guarded` with the DAQ as the plant);
- ``PLAN.json``: the runs (levels and lengths), the stroke guard, how the plan
  was designed (schema ``pneusid/schemas/excitation.schema.json``), read back
  by :func:`read_plan`;
- ``PLAN.h``: the plan with the stroke guard in the loop, for the target
  (:func:`pneusid.codegen.excitation_header`).

Every file is written atomically.
"""

from __future__ import annotations

import datetime as _dt
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pneusid._files import (
    atomic_write_text,
    check_target,
    jsonable,
    read_json_document,
    write_json_document,
)
from pneusid._jsonschema import first_error
from pneusid.codegen import excitation_header
from pneusid.errors import ExcitationError, ParameterTypeError
from pneusid.excitation import ExcitationDesign, GuardedPlayer, StrokeGuard

__all__ = ["PLAN_FORMAT", "PLAN_VERSION", "PlanFile", "PlanPaths", "plan_paths", "write_plan", "read_plan"]

PLAN_FORMAT = "pneusid-excitation"
PLAN_VERSION = 1
_SUFFIXES = (".json", ".csv", ".h")


@dataclass(frozen=True, eq=False)
class PlanFile:
    """A plan read from its JSON file (:func:`read_plan`): runs, guard, design.

    It has the shape of :class:`pneusid.excitation.ExcitationDesign` that
    :class:`~pneusid.excitation.GuardedPlayer`, :func:`~pneusid.excitation.run_guarded`
    and :func:`pneusid.codegen.excitation_header` read (``run_levels``,
    ``run_lengths``, ``ts_s``, ``start_mm``).

    Attributes
    ----------
    run_levels, run_lengths : ndarray of int, shape (R,)
        Read-only.
    ts_s : float
    guard : pneusid.excitation.StrokeGuard
    design : dict
        How the plan was designed (the file's ``design``).
    path : pathlib.Path or None
    """

    run_levels: np.ndarray
    run_lengths: np.ndarray
    ts_s: float
    guard: StrokeGuard
    design: dict = field(default_factory=dict)
    path: Path | None = None

    @property
    def start_mm(self) -> float:
        """Where the plan assumes the rod starts, mm (100 when the file does not say)."""
        return float(self.design.get("start_mm", 100.0))

    @property
    def u_pwm(self) -> np.ndarray:
        """The plan sample by sample, PWM counts."""
        return np.repeat(self.run_levels, self.run_lengths).astype(np.float64)

    def __len__(self) -> int:
        return int(self.run_lengths.sum())


@dataclass(frozen=True)
class PlanPaths:
    """The three files of a plan: ``csv``, ``json``, ``header`` (pathlib.Path)."""

    csv: Path
    json: Path
    header: Path


def plan_paths(stem: str | os.PathLike) -> PlanPaths:
    """The files :func:`write_plan` writes for `stem` (a trailing .json, .csv or .h is dropped).

    Examples
    --------
    >>> p = plan_paths("out/plan.json")
    >>> p.csv.as_posix(), p.json.as_posix(), p.header.as_posix()
    ('out/plan.csv', 'out/plan.json', 'out/plan.h')
    """
    s = Path(stem)
    if s.suffix in _SUFFIXES:
        s = s.with_suffix("")
    return PlanPaths(csv=s.with_name(s.name + ".csv"), json=s.with_name(s.name + ".json"),
                     header=s.with_name(s.name + ".h"))


def _design_dict(design: ExcitationDesign) -> dict:
    return {
        "generator": "pneusid.excitation.continuous_step", "predictor": design.predictor,
        "max_speed_mm_s": design.max_speed_mm_s, "ratio": design.ratio, "seed": design.seed,
        "start_mm": design.start_mm, "stroke_mm": list(design.stroke_mm), "margin_mm": design.margin_mm,
        "n_shortened": design.n_shortened, "n_flipped": design.n_flipped,
    }


def write_plan(stem: str | os.PathLike, design: ExcitationDesign, *, guard: StrokeGuard | None = None,
               prefix: str = "exc", about: str = "", design_notes: dict | None = None,
               overwrite: bool = True) -> PlanPaths:
    """Write a plan as CSV, JSON and the C99 header with the stroke guard (atomically).

    Parameters
    ----------
    stem : path-like
        ``PLAN`` of ``PLAN.csv``, ``PLAN.json``, ``PLAN.h`` (:func:`plan_paths`).
    design : pneusid.excitation.ExcitationDesign
        From :func:`pneusid.excitation.continuous_step`.
    guard : pneusid.excitation.StrokeGuard, keyword-only
        Default ``StrokeGuard()`` with the design's stroke.
    prefix : str, keyword-only
        C prefix of the header (default "exc").
    about : str, keyword-only
        One line on how the plan was designed, for the header's comment.
    design_notes : dict, keyword-only, optional
        More to record under the JSON's ``design`` (e.g. where the speeds came from).
    overwrite : bool, keyword-only
        If False, refuse to replace an existing file.

    Returns
    -------
    PlanPaths

    Raises
    ------
    OutputPathError
        A target that pneusid may not write (a raw log, inside a data folder).
    FileExistsError
        A file exists and `overwrite` is False.
    CodegenError
        A bad prefix.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pneusid.excitation import continuous_step
    >>> p = write_plan(pathlib.Path(tempfile.mkdtemp()) / "plan", continuous_step(300, seed=1))
    >>> p.csv.read_text().splitlines()[:2]
    ['time_s,u_pwm', '0,255']
    >>> len(read_plan(p.json)), read_plan(p.json).guard.band_mm
    (300, (15.0, 185.0))
    """
    # importlib.metadata: looked up when a file is written, not on import
    from pneusid import __version__

    if not isinstance(design, ExcitationDesign):
        raise ParameterTypeError(f"design must be an ExcitationDesign (continuous_step); got "
                                 f"{type(design).__name__}")
    guard = StrokeGuard(stroke_mm=design.stroke_mm) if guard is None else guard
    paths = plan_paths(stem)
    for p in (paths.csv, paths.json, paths.header):
        check_target(p, overwrite=overwrite)
    header = excitation_header(design, guard=guard, prefix=prefix, about=about)
    player = GuardedPlayer(design, guard=guard)  # the runs as the guard plays them
    buf = io.StringIO()
    buf.write("time_s,u_pwm\n")
    # integer levels and times rounded to the sample grid: exact, short text
    np.savetxt(buf, np.column_stack([np.round(design.time_s, 9), design.u_pwm]), fmt=["%.9g", "%d"],
               delimiter=",")
    doc = {
        "format": PLAN_FORMAT, "version": PLAN_VERSION, "ts_s": design.ts_s, "n_samples": player.n_samples,
        "runs": {"levels": [int(x) for x in player.levels], "lengths": list(player.lengths)},
        "guard": guard.as_dict(),
        "design": jsonable({**_design_dict(design), **dict(design_notes or {})}),
        "files": {"csv": paths.csv.name, "header": paths.header.name},
        "provenance": {"created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
                       "pneusid_version": __version__},
    }
    _check_schema(doc, str(paths.json))
    atomic_write_text(paths.csv, buf.getvalue(), overwrite=overwrite)
    atomic_write_text(paths.header, header, overwrite=overwrite)
    write_json_document(paths.json, doc, overwrite=overwrite)
    return paths


def _check_schema(doc: dict, where: str) -> None:
    error = first_error(doc, "excitation.schema.json")
    if error is not None:
        raise ExcitationError(f"{where}: {error.json_path}: {error.message}")


def read_plan(path: str | os.PathLike) -> PlanFile:
    """Read a plan's JSON file (:func:`write_plan`).

    Parameters
    ----------
    path : path-like
        ``PLAN.json``.

    Returns
    -------
    PlanFile

    Raises
    ------
    FileNotFoundError
        No such file.
    ExcitationError
        Not a plan file of this version, a schema violation (naming the JSON
        path), or runs whose lengths do not add up to ``n_samples``.
    """
    doc = read_json_document(path, format=PLAN_FORMAT, version=PLAN_VERSION, error=ExcitationError,
                             what="excitation plan")
    _check_schema(doc, str(path))
    levels = np.asarray(doc["runs"]["levels"], dtype=np.int64)
    lengths = np.asarray(doc["runs"]["lengths"], dtype=np.int64)
    if levels.size != lengths.size:
        raise ExcitationError(f"{path}: $.runs: {levels.size} levels but {lengths.size} lengths")
    if int(lengths.sum()) != doc["n_samples"]:
        raise ExcitationError(f"{path}: $.n_samples: {doc['n_samples']} but the runs hold {int(lengths.sum())}")
    for a in (levels, lengths):
        a.setflags(write=False)
    g = doc["guard"]
    try:
        guard = StrokeGuard(stroke_mm=tuple(g["stroke_mm"]), margin_mm=g["margin_mm"], release_mm=g["release_mm"],
                            amplitude=g["amplitude"], sensor_margin_mm=g["sensor_margin_mm"])
    except ValueError as exc:
        raise ExcitationError(f"{path}: $.guard: {exc}") from None
    return PlanFile(run_levels=levels, run_lengths=lengths, ts_s=float(doc["ts_s"]), guard=guard,
                    design=dict(doc["design"]), path=Path(path))
