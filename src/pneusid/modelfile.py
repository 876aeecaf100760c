"""Identified models on disk: the JSON file later stages (design, tuning) read.

One JSON object per model, validated against ``schemas/model.schema.json`` on
write and on read::

    {"format": "pneusid-model", "version": 1,
     "a": [1, a1, ..., a_na], "b": [0, ..., 0, b1, ..., b_nb], "ts_s": 0.01,
     "units": {"input": "PWM counts", "output": "mm"},
     "structure": {"na": 3, "nb": 3, "nk": 1},
     "figures": {"fit_percent": ..., "loss": ..., ...},
     "provenance": {"logs": [{"file": ..., "sha256": ...}], "created": ..., "pneusid_version": ...}}

``a`` and ``b`` are polynomials in ``z^-1`` (MATLAB's ``arx`` layout, see
:mod:`pneusid.identify`).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Mapping

import control
import jsonschema
import numpy as np

from pneusid import _validate as _v
from pneusid._files import atomic_write_text, read_json_document, sha256_of
from pneusid.errors import ModelFormatError, ParameterTypeError
from pneusid.constants import TS_S
from pneusid.model import ComposedModel, PolynomialModel, as_model

__all__ = ["FORMAT", "VERSION", "ModelFile", "PAPER_EQ1", "read_model", "write_model", "model_to_dict"]

FORMAT = "pneusid-model"
VERSION = 1
_DEFAULT_UNITS = {"input": "PWM counts", "output": "mm"}


@dataclass(frozen=True, eq=False)
class ModelFile(ComposedModel):
    """A model as stored in a model JSON file.

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
        The model itself: ``a = [1, a1, ..., a_na]``, ``b = [0]*nk + [b1, ...]``
        (powers of z^-1), ``ts_s``, ``input_unit``, ``output_unit``; those
        names and :meth:`transfer_function` read through to it.
    na, nb, nk : int
        The structure as the file states it (default: that of `model`).
    figures : dict
        Validation figures (fit_percent, loss, fpe, aic, ...).
    provenance : dict
        Where the model came from (logs with SHA-256, creation time, version, or
        a literature source).
    """

    model: PolynomialModel
    na: int | None = None
    nb: int | None = None
    nk: int | None = None
    figures: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        _v.instance(self.model, "ModelFile.model", PolynomialModel)
        for key in ("na", "nb", "nk"):
            value = getattr(self, key)
            own = getattr(self.model, key)
            object.__setattr__(self, key, own if value is None else _v.integer(value, key, minimum=0))

    # a, b, ts_s, input_unit, output_unit, poles, zeros, stable, dc_gain and
    # transfer_function() are the model's own (ComposedModel).


def model_to_dict(model: Any, *, logs: Iterable[Any] = (), provenance: Mapping[str, Any] | None = None) -> dict:
    """The JSON object (a dict) of `model`, as :func:`write_model` writes it.

    Parameters
    ----------
    model : pneusid.identify.ArxResult, ModelFile, PolynomialModel or mapping
        A mapping needs ``a``, ``b``, ``ts_s`` and may carry ``units``,
        ``structure``, ``figures``, ``provenance``.
    logs : iterable of path-like or RunLog, keyword-only
        Logs the model was estimated (then validated) from; each is recorded
        with its SHA-256. A RunLog contributes its ``path``.
    provenance : mapping, keyword-only
        Extra provenance entries (strings / numbers).

    Returns
    -------
    dict
    """
    from pneusid import __version__
    from pneusid.identify import ArxResult

    if isinstance(model, (ArxResult, ModelFile, PolynomialModel)):
        poly = as_model(model)
        data = {
            "a": poly.a, "b": poly.b, "ts_s": poly.ts_s,
            "units": {"input": poly.input_unit, "output": poly.output_unit},
            "structure": {"na": model.na, "nb": model.nb, "nk": model.nk},
            "figures": _arx_figures(model) if isinstance(model, ArxResult)
            else dict(getattr(model, "figures", {})),
            "provenance": dict(getattr(model, "provenance", {})),
        }
    elif isinstance(model, Mapping):
        missing = [k for k in ("a", "b", "ts_s") if k not in model]
        if missing:
            raise ModelFormatError(f"model fields: missing {missing}; need a, b and ts_s")
        a = np.asarray(model["a"], dtype=float)
        b = np.asarray(model["b"], dtype=float)
        structure = model.get("structure") or _structure_of(a, b)
        data = {
            "a": a, "b": b, "ts_s": model["ts_s"],
            "units": dict(model.get("units") or _DEFAULT_UNITS),
            "structure": dict(structure),
            "figures": dict(model.get("figures") or {}),
            "provenance": dict(model.get("provenance") or {}),
        }
    else:
        raise ParameterTypeError(
            "model must be an ArxResult, a ModelFile, a PolynomialModel or a mapping of fields; "
            f"got {_v.describe(model)}"
        )
    prov = data["provenance"]
    log_entries = list(prov.get("logs", []))
    for i, item in enumerate(logs):
        path = Path(getattr(item, "path", item))
        role = "estimation" if i == 0 else "validation"
        log_entries.append({"file": path.name, "sha256": sha256_of(path), "role": role})
    if log_entries:
        prov["logs"] = log_entries
    prov.setdefault("created", _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
    prov.setdefault("pneusid_version", __version__)
    prov.update(dict(provenance or {}))
    return {
        "format": FORMAT,
        "version": VERSION,
        "a": [float(v) for v in np.asarray(data["a"], dtype=float)],
        "b": [float(v) for v in np.asarray(data["b"], dtype=float)],
        "ts_s": float(data["ts_s"]),
        "units": data["units"],
        "structure": {k: int(v) for k, v in data["structure"].items()},
        "figures": {k: _json_scalar(v) for k, v in data["figures"].items()},
        "provenance": prov,
    }


def write_model(path: str | os.PathLike, model: Any, *, logs: Iterable[Any] = (),
                provenance: Mapping[str, Any] | None = None, overwrite: bool = True) -> Path:
    """Validate `model` against the schema and write it atomically as JSON.

    Parameters
    ----------
    path : path-like
        The model file (``.json``).
    model : pneusid.identify.ArxResult, ModelFile, PolynomialModel or mapping
        See :func:`model_to_dict`.
    logs : iterable of path-like or RunLog, keyword-only
        Estimation (first) and validation logs, recorded with SHA-256.
    provenance : mapping, keyword-only
        Extra provenance entries.
    overwrite : bool, keyword-only
        If False, refuse to replace an existing file (FileExistsError).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ModelFormatError
        The fields fail the schema or are inconsistent (names the field).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "model.json"
    >>> _ = write_model(p, PAPER_EQ1)
    >>> read_model(p).b.tolist()
    [0.0, 0.001269, 0.0004517, -0.0003498]
    """
    target = Path(path)
    doc = model_to_dict(model, logs=logs, provenance=provenance)
    _validate(doc, f"{target} (being written)")
    return atomic_write_text(target, json.dumps(doc, indent=2) + "\n", overwrite=overwrite)


def read_model(path: str | os.PathLike) -> ModelFile:
    """Read and validate a model JSON file.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    ModelFile

    Raises
    ------
    ModelFormatError
        Missing file, not JSON, wrong ``format`` or ``version``, a schema
        violation, or inconsistent structure; the message names the file and
        the failing field.
    """
    p = Path(path)
    if not p.is_file():
        raise ModelFormatError(f"{p}: model file not found")
    doc = read_json_document(p, format=FORMAT, version=VERSION, error=ModelFormatError,
                             what="model format")
    _validate(doc, str(p))
    s = doc["structure"]
    model = PolynomialModel(a=doc["a"], b=doc["b"], ts_s=float(doc["ts_s"]),
                            input_unit=doc["units"]["input"], output_unit=doc["units"]["output"])
    return ModelFile(model=model, na=int(s["na"]), nb=int(s["nb"]), nk=int(s["nk"]),
                     figures=dict(doc["figures"]), provenance=dict(doc["provenance"]))


# --------------------------------------------------------------------------- helpers


def _arx_figures(result) -> dict:
    """The validation figures of an :class:`pneusid.identify.ArxResult` for the file."""
    fig = result.figures
    return {
        "data": "validation" if result.validation is not None else "estimation",
        "fit_percent": fig.fit_percent,
        "prediction_fit_percent": fig.prediction_fit_percent,
        "prediction_horizon": fig.prediction_horizon,
        "loss": fig.criteria.loss, "fpe": fig.criteria.fpe, "aic": fig.criteria.aic,
        "naic": fig.criteria.naic, "aicc": fig.criteria.aicc, "bic": fig.criteria.bic,
        "n_samples": fig.n_samples,
        "residual_whiteness_pass": fig.residual_test.auto_pass,
        "residual_independence_pass": fig.residual_test.cross_pass,
        "estimation_loss": result.estimation.criteria.loss,
        "estimation_fpe": result.estimation.criteria.fpe,
        "noise_variance": result.noise_variance,
        "stable": result.stable,
        "detrend": result.trend.kind,
    }


def _json_scalar(v: Any) -> Any:
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else None  # JSON has no inf/NaN
    return v


def _structure_of(a: np.ndarray, b: np.ndarray) -> dict:
    nz = np.flatnonzero(b)
    nk = int(nz[0]) if nz.size else 1
    return {"na": a.size - 1, "nb": b.size - nk, "nk": nk}


@lru_cache(maxsize=1)
def _validator() -> jsonschema.Draft202012Validator:
    text = resources.files("pneusid").joinpath("schemas/model.schema.json").read_text("utf-8")
    return jsonschema.Draft202012Validator(json.loads(text))


def _validate(doc: dict, label: str) -> None:
    error = jsonschema.exceptions.best_match(_validator().iter_errors(doc))
    if error is not None:
        where = "/".join(str(x) for x in error.absolute_path) or "(top level)"
        raise ModelFormatError(f"{label}: field {where!r}: {error.message}")
    s = doc["structure"]
    na, nb, nk = s["na"], s["nb"], s["nk"]
    if len(doc["a"]) != na + 1:
        raise ModelFormatError(
            f"{label}: field 'a' has {len(doc['a'])} coefficients; structure na={na} needs {na + 1}"
        )
    if len(doc["b"]) != nk + nb:
        raise ModelFormatError(
            f"{label}: field 'b' has {len(doc['b'])} coefficients; structure nb={nb}, nk={nk} "
            f"needs {nk + nb}"
        )
    if any(v != 0 for v in doc["b"][:nk]):
        raise ModelFormatError(f"{label}: field 'b' must start with nk={nk} zeros; got {doc['b'][:nk]}")
    if not all(math.isfinite(v) for v in doc["a"] + doc["b"]):
        raise ModelFormatError(f"{label}: fields 'a'/'b' must be finite numbers")


PAPER_EQ1 = ModelFile(
    model=PolynomialModel(
        a=[1.0, -1.932, 1.09, -0.1577],
        b=[0.0, 0.001269, 0.0004517, -0.0003498],
        ts_s=TS_S,
        input_unit="PWM counts",
        output_unit="mm",
    ),
    na=3,
    nb=3,
    nk=1,
    # what the paper reports (its data are not available to recompute them)
    figures={"paper_fit_percent": 90.7, "paper_loss": 0.0123, "paper_fpe": 0.0125},
    provenance={"source": "Osman et al. 2015, eq. (1)"},
)
"""The paper's identified model, eq. (1) (Osman et al. 2015), with the figures
it reports (fit 90.7 %, loss 0.0123, FPE 0.0125)."""
