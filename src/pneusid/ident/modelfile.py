"""Identified models on disk: the JSON file later stages (design, tuning, the report) read.

One JSON object per model, validated against ``schemas/model.schema.json`` on
write and on read (version 2; version-1 files, written before the structures
and the verdict existed, still read)::

    {"format": "pneusid-model", "version": 2,
     "structure": "arx-integrator",
     "a": [1, a1, ..., a_na], "b": [0, ..., 0, b1, ..., b_nb], "ts_s": 0.01,
     "units": {"input": "PWM counts", "output": "mm"},
     "orders": {"na": 2, "nb": 2, "nk": 1},
     "integrator": true, "output_error": false,
     "offsets": {"u0": 0.0, "y0": 0.0},
     "nonlinearity": {...},          (hammerstein: deadband and gain per direction)
     "narx": {...},                  (narx: its terms and coefficients)
     "parameters": {"names": [...], "values": [...], "std": [...]},
     "figures": {"validation_fit_percent": ..., "estimation_fit_percent": ..., ...},
     "verdict": {"status": "accept", "reasons": [...], "checks": {...}},
     "provenance": {"logs": [{"file": ..., "sha256": ..., "role": ...}], "created": ..., "pneusid_version": ...}}

``a`` and ``b`` are polynomials in ``z^-1`` (MATLAB's layout, see
:mod:`pneusid.ident.regression`) from ``u - u0`` (or, for a Hammerstein model, from
``v = f(u - u0)``) to ``y - y0``; for a NARX model they are its linearisation at
the operating point. Every figure is named for the data it was computed on:
``validation_*`` or ``estimation_*``.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from pneusid import _validate as v
from pneusid._files import jsonable, read_json_document, sha256_of, write_json_document
from pneusid.constants import TS_S
from pneusid.errors import DesignError, ModelFormatError, ParameterTypeError
from pneusid.ident.result import IdentifiedModel
from pneusid.ident.verdict import Verdict
from pneusid.model import ComposedModel, InputNonlinearity, Offsets, PolynomialModel, as_model

__all__ = ["FORMAT", "VERSION", "READABLE_VERSIONS", "ModelFile", "PAPER_EQ1", "figures_to_dict", "orders_of", "read_model", "write_model",
           "model_to_dict", "RIG_OUTPUT_UNIT", "require_rig_output_unit", "RIG_INPUT_UNIT", "require_rig_input_unit"]

#: The unit of the rig's position, in which design, the twin and the C header's limits work.
RIG_OUTPUT_UNIT = "mm"
#: The unit of the rig's command (a model's default input unit): the twin and the C header's
#: saturation and frozen-sensor threshold are in it.
RIG_INPUT_UNIT = PolynomialModel.input_unit

FORMAT = "pneusid-model"
VERSION = 2
#: Versions :func:`read_model` reads (1: before structures, offsets and verdicts).
READABLE_VERSIONS = (1, 2)
_DEFAULT_UNITS = {"input": "PWM counts", "output": "mm"}
_FIGURE_NAMES = ("fit_percent", "prediction_fit_percent", "loss", "fpe", "aic", "naic", "aicc", "bic",
                 "n_samples")


@dataclass(frozen=True, eq=False)
class ModelFile(ComposedModel):
    """A model as stored in a model JSON file.

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
        The model itself: ``a = [1, a1, ..., a_na]``, ``b = [0]*nk + [b1, ...]``
        (powers of z^-1), ``ts_s``, ``input_unit``, ``output_unit``,
        ``structure``, ``offsets``, ``integrator``, ``nonlinearity``,
        ``output_error``; those names and :meth:`transfer_function` read
        through to it.
    na, nb, nk : int
        The orders as estimated (default: those of `model`; for an integrating
        model na counts the free poles).
    figures : dict
        Validation figures, ``validation_*`` / ``estimation_*``.
    provenance : dict
        Where the model came from (logs with SHA-256, creation time, version, or
        a literature source).
    verdict : pneusid.ident.verdict.Verdict
        Accept, caution or reject with the reasons and checks; status
        "unknown" for a file written without one.
    parameters : dict or None
        ``{"names", "values", "std"}`` of the estimate.
    narx : dict or None
        A NARX model's terms, codes and coefficients.
    """

    model: PolynomialModel
    na: int | None = None
    nb: int | None = None
    nk: int | None = None
    figures: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    verdict: Verdict = field(default_factory=Verdict.unknown)
    parameters: dict | None = None
    narx: dict | None = None

    def __post_init__(self) -> None:
        v.instance(self.model, "ModelFile.model", PolynomialModel)
        v.instance(self.verdict, "ModelFile.verdict", Verdict)
        for key in ("na", "nb", "nk"):
            value = getattr(self, key)
            own = getattr(self.model, key)
            object.__setattr__(self, key, own if value is None else v.integer(value, key, minimum=0))

    @property
    def structure(self) -> str:
        """arx, arx-integrator, oe, narx or hammerstein (the model's)."""
        return self.model.structure

    @property
    def label(self) -> str:
        """The structure in words, as the comparison tables name candidates:
        ``"Hammerstein-OE, integrator [2 1 2]"``, ``"ARX [3 3 1]"``.

        Examples
        --------
        >>> PAPER_EQ1.label
        'ARX [3 3 1]'
        """
        m = self.model
        if self.structure == "hammerstein":
            name = "Hammerstein-OE" if m.output_error else "Hammerstein-ARX"
        else:
            name = {"arx": "ARX", "arx-integrator": "ARX", "oe": "OE", "narx": "NARX"}.get(self.structure,
                                                                                       self.structure)
        integrator = ", integrator" if m.integrator or self.structure == "arx-integrator" else ""
        return f"{name}{integrator} [{self.na} {self.nb} {self.nk}]"

    @property
    def fit_percent(self) -> float | None:
        """The free-run fit on the validation data, else on the estimation data (else a
        version-1 file's ``fit_percent``), else None."""
        for key in ("validation_fit_percent", "estimation_fit_percent", "fit_percent"):
            if self.figures.get(key) is not None:
                return float(self.figures[key])
        return None

    # a, b, ts_s, input_unit, output_unit, poles, zeros, stable, dc_gain, offsets,
    # integrator, nonlinearity and transfer_function() are the model's own (ComposedModel).


def figures_to_dict(result: Any) -> dict:
    """The figures of an identification result named for their data: ``estimation_*``
    and (with validation data) ``validation_*``, as the model file and the
    command line print them (MATLAB's names: fit % of ``compare``, ``fpe``, ``aic``).

    Parameters
    ----------
    result : pneusid.ident.result.IdentifiedModel

    Returns
    -------
    dict

    Examples
    --------
    >>> from pneusid.ident import arx, simulate
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(400)
    >>> m = arx(u, simulate([1, -0.8], [0, 1.0], u) + 0.1 * rng.standard_normal(400), 1, 1, 1, 0.01, split=0.5)
    >>> d = figures_to_dict(m)
    >>> d["validation_fit_percent"] == m.validation.fit_percent, d["estimation_aic"] == m.aic
    (True, True)
    """
    out: dict[str, Any] = {}
    for data, fig in (("estimation", result.estimation), ("validation", result.validation)):
        if fig is None:
            continue
        c = fig.criteria
        values = {"fit_percent": fig.fit_percent, "prediction_fit_percent": fig.prediction_fit_percent,
                  "loss": c.loss, "fpe": c.fpe, "aic": c.aic, "naic": c.naic, "aicc": c.aicc, "bic": c.bic,
                  "n_samples": fig.n_samples}
        out.update({f"{data}_{k}": values[k] for k in _FIGURE_NAMES})
        out[f"{data}_residual_whiteness_pass"] = fig.residual_test.auto_pass
        out[f"{data}_residual_independence_pass"] = fig.residual_test.cross_past_pass
    fig = result.figures
    out.update({"prediction_horizon": fig.prediction_horizon, "initial": fig.initial,
                "noise_variance": result.noise_variance, "stable": result.stable,
                "detrend": result.trend.kind})
    return out


def orders_of(model: Any) -> dict:
    """The orders a model file records for a result or model: ``{"na", "nb", "nk"}``
    (OE: F's poles as na; NARX: its lags, nk = 1).

    >>> orders_of(PAPER_EQ1)
    {'na': 3, 'nb': 3, 'nk': 1}
    """
    nf = getattr(model, "nf", None)
    if nf is not None:  # OE: F's poles
        return {"na": int(nf), "nb": int(model.nb), "nk": int(model.nk)}
    if hasattr(model, "terms"):  # NARX: the lags of its candidate terms
        return {"na": int(model.ylag), "nb": int(model.xlag), "nk": 1}
    return {"na": int(model.na), "nb": int(model.nb), "nk": int(model.nk)}


def _model_block(poly: PolynomialModel) -> dict:
    block = {
        "structure": poly.structure,
        "a": poly.a, "b": poly.b, "ts_s": poly.ts_s,
        "units": {"input": poly.input_unit, "output": poly.output_unit},
        "integrator": poly.integrator, "output_error": poly.output_error,
        "offsets": {"u0": poly.offsets.u0, "y0": poly.offsets.y0},
    }
    if poly.nonlinearity is not None:
        f = poly.nonlinearity
        block["nonlinearity"] = {"deadband_positive": f.deadband_positive, "deadband_negative": f.deadband_negative,
                                 "gain_positive": f.gain_positive, "gain_negative": f.gain_negative}
    return block


def model_to_dict(model: Any, *, logs: Iterable[Any] = (), provenance: Mapping[str, Any] | None = None) -> dict:
    """The JSON object (a dict) of `model`, as :func:`write_model` writes it.

    Parameters
    ----------
    model : identification result, ModelFile, PolynomialModel or mapping
        An :class:`pneusid.ident.result.IdentifiedModel` (ArxResult, OeResult,
        HammersteinResult, NarxResult) is written with its figures, parameters
        and verdict. A mapping needs ``a``, ``b``, ``ts_s`` and may carry
        ``units``, ``orders`` (or a version-1 ``structure`` of orders),
        ``figures``, ``provenance``.
    logs : iterable of path-like or RunLog, keyword-only
        Data the model was estimated (then validated) from; each is recorded
        with its SHA-256. A RunLog or IdData contributes its ``path``.
    provenance : mapping, keyword-only
        Extra provenance entries (strings / numbers).

    Returns
    -------
    dict
    """
    from pneusid import __version__  # looked up only when a file is written (importlib.metadata is slow)

    extra: dict[str, Any] = {}
    if isinstance(model, (IdentifiedModel, ModelFile, PolynomialModel)):
        poly = as_model(model)
        data = _model_block(poly)
        data["orders"] = orders_of(model)
        if isinstance(model, IdentifiedModel):
            data["figures"] = figures_to_dict(model)
            extra["parameters"] = {"names": list(model.parameter_names),
                                   "values": [float(x) for x in model.parameters],
                                   "std": [float(x) for x in model.std_errors]}
            extra["verdict"] = model.verdict.to_dict()
            if hasattr(model, "terms"):
                extra["narx"] = {"terms": list(model.terms), "codes": [list(c) for c in model.codes],
                                 "coefficients": [float(x) for x in model.parameters], "ylag": model.ylag,
                                 "xlag": model.xlag, "degree": model.degree, "criterion": model.criterion,
                                 "linearised_at": {"u": model.operating_point[0], "y": model.operating_point[1]}}
            data["provenance"] = {}
        else:
            data["figures"] = dict(getattr(model, "figures", {}))
            data["provenance"] = dict(getattr(model, "provenance", {}))
            if isinstance(model, ModelFile):
                if model.verdict.status != "unknown":
                    extra["verdict"] = model.verdict.to_dict()
                for key in ("parameters", "narx"):
                    if getattr(model, key) is not None:
                        extra[key] = getattr(model, key)
    elif isinstance(model, Mapping):
        missing = [k for k in ("a", "b", "ts_s") if k not in model]
        if missing:
            raise ModelFormatError(f"model fields: missing {missing}; need a, b and ts_s")
        a = np.asarray(model["a"], dtype=float)
        b = np.asarray(model["b"], dtype=float)
        orders = model.get("orders") or (model["structure"] if isinstance(model.get("structure"), Mapping)
                                         else _orders_of(a, b))
        data = {
            "structure": model["structure"] if isinstance(model.get("structure"), str) else "arx",
            "a": a, "b": b, "ts_s": model["ts_s"],
            "units": dict(model.get("units") or _DEFAULT_UNITS),
            "integrator": bool(model.get("integrator", False)),
            "output_error": bool(model.get("output_error", False)),
            "offsets": dict(model.get("offsets") or {"u0": 0.0, "y0": 0.0}),
            "orders": dict(orders),
            "figures": dict(model.get("figures") or {}),
            "provenance": dict(model.get("provenance") or {}),
        }
        for key in ("nonlinearity", "narx", "parameters", "verdict"):
            if model.get(key) is not None:
                extra[key] = model[key]
    else:
        raise ParameterTypeError(
            "model must be an identification result (ArxResult, OeResult, ...), a ModelFile, a "
            f"PolynomialModel or a mapping of fields; got {v.describe(model)}"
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
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "structure": data["structure"],
        "a": [float(x) for x in np.asarray(data["a"], dtype=float)],
        "b": [float(x) for x in np.asarray(data["b"], dtype=float)],
        "ts_s": float(data["ts_s"]),
        "units": data["units"],
        "orders": {k: int(x) for k, x in data["orders"].items()},
        "integrator": bool(data["integrator"]),
        "output_error": bool(data["output_error"]),
        "offsets": {k: float(x) for k, x in data["offsets"].items()},
    }
    if "nonlinearity" in data:
        extra.setdefault("nonlinearity", data["nonlinearity"])
    for key in ("nonlinearity", "narx", "parameters"):
        if key in extra:
            doc[key] = jsonable(extra[key])
    doc["figures"] = {k: jsonable(x) for k, x in data["figures"].items()}
    if "verdict" in extra:
        doc["verdict"] = jsonable(extra["verdict"])
    doc["provenance"] = prov
    return doc


def write_model(path: str | os.PathLike, model: Any, *, logs: Iterable[Any] = (),
                provenance: Mapping[str, Any] | None = None, overwrite: bool = True) -> Path:
    """Validate `model` against the schema and write it atomically as JSON.

    Parameters
    ----------
    path : path-like
        The model file (``.json``).
    model : identification result, ModelFile, PolynomialModel or mapping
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
    >>> m = read_model(p)
    >>> m.b.tolist(), m.structure, m.verdict.status
    ([0.0, 0.001269, 0.0004517, -0.0003498], 'arx', 'unknown')
    """
    target = Path(path)
    doc = model_to_dict(model, logs=logs, provenance=provenance)
    _validate(doc, f"{target} (being written)")
    return write_json_document(target, doc, overwrite=overwrite)


def read_model(path: str | os.PathLike) -> ModelFile:
    """Read and validate a model JSON file (version 2, or a version-1 file).

    Parameters
    ----------
    path : path-like

    Returns
    -------
    ModelFile
        A version-1 file reads as structure "arx" with no offsets and the
        verdict "unknown".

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
    doc = read_json_document(p, format=FORMAT, version=READABLE_VERSIONS, error=ModelFormatError,
                             what="model format")
    _validate(doc, str(p))
    if doc["version"] == 1:
        orders, structure = doc["structure"], "arx"
    else:
        orders, structure = doc["orders"], doc["structure"]
    nonlinearity = InputNonlinearity(**doc["nonlinearity"]) if "nonlinearity" in doc else None
    try:
        model = PolynomialModel(a=doc["a"], b=doc["b"], ts_s=float(doc["ts_s"]),
                                input_unit=doc["units"]["input"], output_unit=doc["units"]["output"],
                                structure=structure, offsets=Offsets(**doc.get("offsets", {})),
                                integrator=bool(doc.get("integrator", False)),
                                output_error=bool(doc.get("output_error", False)), nonlinearity=nonlinearity)
    except (ValueError, TypeError) as exc:  # a consistent schema, an impossible model (A(1) != 0 ...)
        raise ModelFormatError(f"{p}: {exc}") from None
    verdict = Verdict.from_dict(doc["verdict"]) if "verdict" in doc else Verdict.unknown()
    return ModelFile(model=model, na=int(orders["na"]), nb=int(orders["nb"]), nk=int(orders["nk"]),
                     figures=dict(doc["figures"]), provenance=dict(doc["provenance"]), verdict=verdict,
                     parameters=doc.get("parameters"), narx=doc.get("narx"))


def require_rig_output_unit(output_unit: str, where: str, *, doing: str) -> None:
    """Refuse a model whose output is not in the rig's mm before `doing` uses it.

    The setpoints, the stroke and the C header's speed and position fault limits are in mm:
    a model fitted in µm would pass a speed limit that trips every sample.

    Parameters
    ----------
    output_unit : str
        The model's output unit (``units.output`` of its file).
    where : str
        What names the model in the message (the option and the file).
    doing : str, keyword-only
        What refuses it ("design", "the C header", ...).

    Raises
    ------
    DesignError
        `output_unit` is not ``"mm"``.

    Examples
    --------
    >>> require_rig_output_unit("mm", "--model m.json", doing="design")
    >>> require_rig_output_unit("um", "--model m.json", doing="design")
    Traceback (most recent call last):
    ...
    pneusid.errors.DesignError: --model m.json: the model's output is in 'um', expected mm (the rig's position unit, in which design works); identify it again with --output-unit um (or m): positions are then stored in mm
    """

    if output_unit != RIG_OUTPUT_UNIT:
        raise DesignError(f"{where}: the model's output is in {output_unit!r}, expected {RIG_OUTPUT_UNIT} (the "
                          f"rig's position unit, in which {doing} works); identify it again with --output-unit "
                          "um (or m): positions are then stored in mm")


def require_rig_input_unit(input_unit: str, where: str, *, doing: str) -> None:
    """Refuse a model whose input is not the rig's PWM command before `doing` uses it.

    The C header saturates at ±255 PWM counts and takes a reading for frozen while the command
    stays at 100 PWM or more: a law for a drive commanded in volts would be flashed with a
    255 V limit.

    Parameters
    ----------
    input_unit : str
        The model's input unit (``units.input`` of its file).
    where : str
        What names the model in the message.
    doing : str, keyword-only
        What refuses it.

    Raises
    ------
    DesignError
        `input_unit` is not :data:`RIG_INPUT_UNIT`.

    Examples
    --------
    >>> require_rig_input_unit("PWM counts", "--gains g.json", doing="the C header")
    >>> require_rig_input_unit("V", "--gains g.json", doing="the C header")
    Traceback (most recent call last):
    ...
    pneusid.errors.DesignError: --gains g.json: the model's input is in 'V', expected PWM counts (the rig's command, in which the C header works: its saturation ±255, its frozen-sensor threshold); identify on the PWM command (--input-unit PWM)
    """
    if input_unit != RIG_INPUT_UNIT:
        raise DesignError(f"{where}: the model's input is in {input_unit!r}, expected {RIG_INPUT_UNIT} (the rig's "
                          f"command, in which {doing} works: its saturation ±255, its frozen-sensor threshold); "
                          "identify on the PWM command (--input-unit PWM)")


# --------------------------------------------------------------------------- helpers


def _orders_of(a: np.ndarray, b: np.ndarray) -> dict:
    nz = np.flatnonzero(b)
    nk = int(nz[0]) if nz.size else 1
    return {"na": a.size - 1, "nb": b.size - nk, "nk": nk}


def _validate(doc: dict, label: str) -> None:
    # only when a model file is read or written (start-up of the CLI); the branch of the
    # file's version alone, so that the message names the field (the top-level oneOf would not)
    from pneusid._jsonschema import first_error

    version = doc.get("version") if doc.get("version") in READABLE_VERSIONS else VERSION
    error = first_error(doc, "model.schema.json", f"version{version}")
    if error is not None:
        where = "/".join(str(x) for x in error.absolute_path) or "(top level)"
        raise ModelFormatError(f"{label}: field {where!r}: {error.message}")
    orders = doc["structure"] if doc["version"] == 1 else doc["orders"]
    na, nb, nk = orders["na"], orders["nb"], orders["nk"]
    na_poly = na + int(bool(doc.get("integrator", False)))
    field_ = "structure" if doc["version"] == 1 else "orders"
    if len(doc["a"]) != na_poly + 1:
        raise ModelFormatError(
            f"{label}: field 'a' has {len(doc['a'])} coefficients; {field_} na={na}"
            f"{' with an integrator' if na_poly != na else ''} needs {na_poly + 1}"
        )
    if len(doc["b"]) != nk + nb:
        raise ModelFormatError(
            f"{label}: field 'b' has {len(doc['b'])} coefficients; {field_} nb={nb}, nk={nk} needs {nk + nb}"
        )
    if any(x != 0 for x in doc["b"][:nk]):
        raise ModelFormatError(f"{label}: field 'b' must start with nk={nk} zeros; got {doc['b'][:nk]}")
    if not all(math.isfinite(x) for x in doc["a"] + doc["b"]):
        raise ModelFormatError(f"{label}: fields 'a'/'b' must be finite numbers")
    if (doc.get("structure") == "hammerstein") != ("nonlinearity" in doc):
        raise ModelFormatError(f"{label}: field 'nonlinearity' belongs to (and only to) structure 'hammerstein'")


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
