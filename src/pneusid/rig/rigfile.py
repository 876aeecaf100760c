"""Rig parameter files (``rig.json``): a twin's parameters, and how they were found.

One JSON object per parameter set, validated against
``schemas/rig.schema.json`` on write and on read::

    {"format": "pneusid-rig", "version": 1, "simulator_version": "pneusid.rig/2",
     "parameters": {"bore_mm": 40.0, ...},          # RigParameters fields
     "parameters_hash": "…",                        # checked on read when present
     "calibration": null | {"mode": "logs" | "step-indices", "estimates": [...],
                            "correlation": [[...]], "fit": [...], ...},
     "provenance": {"created": "…", "pneusid_version": "…", ...}}

``pneusid rig calibrate ... -o rig.json`` writes one; :meth:`pneusid.rig.Rig.from_file`,
``pneusid simulate --rig`` and ``pneusid run --rig`` read one. A parameter the file
leaves out takes its :class:`~pneusid.rig.RigParameters` default, so a hand-written
file may name only what differs. :data:`PAPER_TWIN_FILE` is the shipped twin,
calibrated to the paper's Tables 2–4.
"""

from __future__ import annotations

import datetime as _dt
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from pneusid._files import jsonable, read_json_document, write_json_document
from pneusid._jsonschema import first_error
from pneusid.errors import PneusidError, RigFileError
from pneusid.rig.parameters import SIMULATOR_VERSION, RigParameters, parameters_hash

__all__ = ["FORMAT", "VERSION", "PAPER_TWIN_FILE", "RigFile", "read_rig", "write_rig", "paper_twin"]

FORMAT = "pneusid-rig"
VERSION = 1

#: The shipped twin: :class:`RigParameters` calibrated to the paper's Tables 2–4
#: by ``pneusid rig calibrate --to-paper-tables`` (its ``calibration`` section
#: records the command, the estimates and the fit).
PAPER_TWIN_FILE = Path(__file__).with_name("paper_twin.rig.json")


@dataclass(frozen=True)
class RigFile:
    """A rig file's content.

    Attributes
    ----------
    parameters : RigParameters
    simulator_version : str
        The physics version the file was written for.
    calibration : dict or None
        How the parameters were estimated (see the schema), None if they were not.
    provenance : dict
        Creation date, pneusid version, free-text source / notes.
    path : Path or None
        The file it was read from.
    """

    parameters: RigParameters
    simulator_version: str
    calibration: dict | None = None
    provenance: dict = field(default_factory=dict)
    path: Path | None = None


def _check_schema(doc: dict, where: str) -> None:
    error = first_error(doc, "rig.schema.json")
    if error is not None:
        raise RigFileError(f"{where}: {error.json_path}: {error.message}")


def _rig_to_dict(parameters: RigParameters, *, calibration: Mapping | None = None,
                provenance: Mapping | None = None) -> dict:
    """The JSON object :func:`write_rig` writes (a dict), not yet validated."""
    from pneusid import __version__  # importlib.metadata: looked up when a file is written, not on import

    prov = {"created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "pneusid_version": __version__}
    prov.update(jsonable(dict(provenance or {})))
    return {
        "format": FORMAT,
        "version": VERSION,
        "simulator_version": SIMULATOR_VERSION,
        "parameters": parameters.to_dict(),
        "parameters_hash": parameters_hash(parameters),
        "calibration": None if calibration is None else jsonable(dict(calibration)),
        "provenance": prov,
    }


def write_rig(
    path: str | os.PathLike,
    parameters,
    *,
    provenance: Mapping | None = None,
    overwrite: bool = True,
) -> Path:
    """Write a parameter set (or a calibration's result) as a rig JSON file.

    Validated against the schema first, then written atomically.

    Parameters
    ----------
    path : path-like
        The file (``rig.json``).
    parameters : RigParameters or pneusid.calibration.CalibrationResult
        A calibration result writes its calibrated parameters and its
        ``calibration`` section (estimates, standard deviations, correlation,
        fit, data).
    provenance : mapping, keyword-only
        Extra ``source`` / ``notes`` (strings or numbers); the date and the
        pneusid version are added.
    overwrite : bool, keyword-only
        If False, refuse to replace an existing file (FileExistsError).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    RigFileError
        The document would fail the schema (the message names the JSON path).
    TypeError
        `parameters` is neither a RigParameters nor a CalibrationResult.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = write_rig(pathlib.Path(tempfile.mkdtemp()) / "rig.json", RigParameters(bore_mm=41.0))
    >>> read_rig(p).parameters.bore_mm
    41.0
    """
    calibration = None
    if not isinstance(parameters, RigParameters):
        to_dict = getattr(parameters, "calibration_record", None)
        if not callable(to_dict) or not isinstance(getattr(parameters, "parameters", None), RigParameters):
            raise TypeError(
                "parameters must be a RigParameters or a calibration result; got "
                f"{type(parameters).__name__}"
            )
        calibration = to_dict()
        parameters = parameters.parameters
    target = Path(path)
    doc = _rig_to_dict(parameters, calibration=calibration, provenance=provenance)
    _check_schema(doc, f"{target} (being written)")
    return write_json_document(target, doc, overwrite=overwrite)


def read_rig(path: str | os.PathLike) -> RigFile:
    """Read and validate a rig JSON file.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    RigFile

    Raises
    ------
    FileNotFoundError
        No such file.
    RigFileError
        Not JSON, a wrong format or version, a schema violation (the message
        names the file and the JSON path), a parameter outside its range, or a
        ``parameters_hash`` that does not match the parameters.

    Warns
    -----
    UserWarning
        The file was written for another simulator version than this one.

    Examples
    --------
    >>> rig = read_rig(PAPER_TWIN_FILE)
    >>> rig.calibration["mode"], rig.parameters.payload_friction_n_per_n > 0
    ('step-indices', True)
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: rig file not found")
    doc = read_json_document(p, format=FORMAT, version=VERSION, error=RigFileError,
                             what="rig format")
    _check_schema(doc, str(p))
    try:
        params = RigParameters(**doc["parameters"])
    except PneusidError as exc:
        raise RigFileError(f"{p}: $.parameters: {exc}") from None
    given = doc.get("parameters_hash")
    if given is not None and given != parameters_hash(params):
        raise RigFileError(
            f"{p}: $.parameters_hash does not match the parameters (were they edited by hand? "
            "remove parameters_hash to accept the edit)"
        )
    if doc["simulator_version"] != SIMULATOR_VERSION:
        warnings.warn(
            f"{p}: written for simulator {doc['simulator_version']}; this is {SIMULATOR_VERSION}: "
            "the same parameters may simulate differently", UserWarning, stacklevel=2)
    return RigFile(parameters=params, simulator_version=doc["simulator_version"],
                   calibration=doc["calibration"], provenance=dict(doc["provenance"]), path=p)


def paper_twin() -> RigParameters:
    """The shipped twin's parameters, calibrated to the paper's Tables 2–4.

    Read from :data:`PAPER_TWIN_FILE`.

    Examples
    --------
    >>> paper_twin().payload_friction_n_per_n > 0
    True
    """
    return read_rig(PAPER_TWIN_FILE).parameters
