"""Gains JSON: export and import of a tuned PFC-O design for a real-time target.

The file holds everything a target needs to run eqs. (12)-(13) of Osman et al.
(2015) -- the realisation (A, B, C), K, beta, Kob, the saturation limits, the
sample time and the sensor-fault rule -- plus what it came from: the ARX model
(a, b, Ts, units), lambda, n1 (n2), the closed-loop and observer poles, and
provenance (log files with their SHA-256, creation date, pneusid version).

:func:`read_gains` returns a :class:`Gains` composed of the objects
themselves -- the :class:`~pneusid.pfc.PfcDesign`, the
:class:`~pneusid.observer.ObserverDesign` and the
:class:`~pneusid.model.PolynomialModel` -- plus the saturation, the
sensor-fault rule and the provenance.

Version 2 adds what decides whether the design may reach a target: the
``"verdict"`` of the design gate (:func:`pneusid.gate.check_design`: both
closed loops stable, the dominant pole near λ, no ringing, the model not
rejected), with its reasons and whether it was forced, and the
``"robustness"`` figures of :mod:`pneusid.robustness` (gain, phase and delay
margins, Ms, for the PFC-O loop and the state-feedback loop). Reading
recomputes the gate from the stored matrices and refuses a file whose stored
verdict disagrees. Version-1 files still read: their verdict is computed on
read and their margins too.

Version 3 carries the offset-free PFC-O (:mod:`pneusid.law`):
``observer.disturbance`` (True: Kob and the observer poles have n + 1
entries, the estimate [x̂; d̂] of the model augmented with a constant input
disturbance, u = -K x̂ + beta r - d̂) and the ``"command"`` block, what acts
on the command after the law: the hold band (``hold_band_mm``, 0: off) and
the input compensation (``input_compensation``: u0 and the Hammerstein map
inverted on the command, null: off). Version-1 and -2 files read as
``disturbance = False``, no hold band, no compensation -- the law they were
written for. :meth:`Gains.controller` (and so the C header) refuses an
unsafe design unless ``allow_unsafe=True`` -- the second force after the one
that wrote it.

The format is published as a JSON Schema (``pneusid/schemas/gains.schema.json``)
and validated with :mod:`jsonschema` on both write and read. Numbers are written
with Python's shortest round-trip ``repr``, so a float64 read back is
bit-for-bit the one written, and a controller rebuilt from the file produces
exactly (==) the same commands as the original. Poles are written as
[real, imaginary] pairs.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from pneusid import _validate as v
from pneusid._files import atomic_write_text, read_json_document, sha256_of
from pneusid._jsonschema import jsonschema
from pneusid.constants import PWM_LIMIT
from pneusid.controllers import DEFAULT_MAX_SPEED_MM_S, InputCompensation
from pneusid.errors import GainsFormatError, UnsafeDesignError
from pneusid.law import MAX_HOLD_BAND_MM, augment
from pneusid.model import InputNonlinearity, PolynomialModel, as_model
from pneusid.observer import DEFAULT_DISTURBANCE_POLE, ObserverDesign
from pneusid.gate import (DEFAULT_LAM_TOLERANCE, DEFAULT_MAX_RINGING_MODULUS, DEFAULT_MIN_DELAY_MARGIN_SAMPLES,
                          DesignVerdict, check_design)
from pneusid.pfc import PfcDesign
from pneusid.robustness import Margins, design_margins

__all__ = ["FORMAT", "FORMAT_VERSION", "READ_VERSIONS", "Gains", "design_gains", "write_gains", "read_gains",
           "gains_schema", "gains_verdict", "refuse_unsafe"]

FORMAT = "pneusid-gains"
FORMAT_VERSION = 3
#: Versions :func:`read_gains` reads (1: before the verdict and robustness blocks;
#: 2: before the offset-free PFC-O's disturbance observer and command block).
READ_VERSIONS = (1, 2, 3)

# Relative tolerance for the stored poles to agree with the stored matrices.
_POLE_RTOL = 1e-6


@lru_cache(maxsize=1)
def _schema_text() -> str:
    return resources.files("pneusid").joinpath("schemas/gains.schema.json").read_text("utf-8")


def gains_schema() -> dict:
    """The published JSON Schema of the gains file (a fresh dict)."""
    return json.loads(_schema_text())


@lru_cache(maxsize=1)
def _validator() -> jsonschema.Draft202012Validator:
    schema = gains_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _validate(doc, where) -> None:
    error = jsonschema.exceptions.best_match(_validator().iter_errors(doc))
    if error is not None:
        raise GainsFormatError(f"{where}: {error.json_path}: {error.message}")


@dataclass(frozen=True, eq=False)
class Gains:
    """A gains file's content: the design objects themselves, and what the target needs.

    Attributes
    ----------
    design : pneusid.pfc.PfcDesign
        The realisation (A, B, C), λ, n1 (n2), K, beta, H_n1, closed-loop poles.
    observer : pneusid.observer.ObserverDesign
        Kob, the achieved and requested observer poles, the placement method.
    model : pneusid.model.PolynomialModel
        The ARX polynomials (a, b), their sample time and units.
    model_source : {"model", "realisation"}
        Whether `model` is the identified model or was computed from the realisation.
    u_limit : float
        The symmetric saturation limit, PWM counts (``u_min_pwm = -u_limit``).
    max_speed_mm_s : float
        The sensor-fault rule (see :mod:`pneusid.controllers`).
    provenance : dict
    verdict : pneusid.gate.DesignVerdict
        The design gate's verdict (recomputed from the matrices on read).
    forced : bool
        Whether an unsafe design was written on purpose (``pneusid design --force``).
    robustness : dict of str to pneusid.robustness.Margins
        ``"pfc-o"`` and ``"state-feedback"`` loops at the plant input.
    hold_band_mm : float
        The hold band of the command (:func:`pneusid.law.hold`); 0: off.
    compensation : pneusid.controllers.InputCompensation or None
        The input compensation (u0, Hammerstein inverse); None: off.
    path : Path or None
        The file it was read from.
    format_version : int
    """

    design: PfcDesign
    observer: ObserverDesign
    model: PolynomialModel
    model_source: str
    u_limit: float
    max_speed_mm_s: float
    provenance: dict = field(default_factory=dict)
    verdict: DesignVerdict | None = None
    forced: bool = False
    robustness: dict = field(default_factory=dict)
    hold_band_mm: float = 0.0
    compensation: InputCompensation | None = None
    path: Path | None = None
    format_version: int = FORMAT_VERSION

    @property
    def safe(self) -> bool:
        """True when the design gate passed."""
        return self.verdict is not None and self.verdict.safe

    @property
    def offset_free(self) -> bool:
        """True for the offset-free PFC-O (a disturbance observer)."""
        return bool(self.observer.disturbance)

    @property
    def label(self) -> str:
        """``"PFC-O"`` or ``"offset-free PFC-O"``, with λ, n1 and the options on: for tables and logs."""
        d = self.design
        opts = [f"lambda={d.lam:g}", f"n1={d.n1}"]
        if self.offset_free:
            opts.append(f"disturbance pole {complex(self.observer.requested_poles[-1]).real:g}")
        if self.hold_band_mm > 0:
            opts.append(f"hold band {self.hold_band_mm:g} mm")
        if self.compensation is not None:
            opts.append("input compensation")
        return f"{'offset-free PFC-O' if self.offset_free else 'PFC-O'} ({', '.join(opts)})"

    def controller(self, *, allow_unsafe: bool = False):
        """A fresh :class:`pneusid.controllers.PFCOController` running these gains.

        Parameters
        ----------
        allow_unsafe : bool, keyword-only
            Build it even when the design gate says "unsafe" (the second
            force: for analysing a refused design, never for a target).

        Raises
        ------
        UnsafeDesignError
            The verdict is "unsafe" and `allow_unsafe` is False; the message
            names the file and the reasons.
        """
        from pneusid.controllers import PFCOController

        if not v.flag(allow_unsafe, "allow_unsafe"):
            refuse_unsafe(self, what="build its controller")
        return PFCOController(self.design, self.observer, u_limit=self.u_limit,
                              max_speed_mm_s=self.max_speed_mm_s, hold_band_mm=self.hold_band_mm,
                              compensation=self.compensation)


def refuse_unsafe(gains: Gains, *, what: str, force: str = "allow_unsafe=True") -> None:
    """Raise :class:`UnsafeDesignError` when `gains` failed the design gate.

    Parameters
    ----------
    gains : Gains
    what : str, keyword-only
        What was refused ("build its controller", "generate C"), for the message.
    force : str, keyword-only
        How to force it, for the message (the option or keyword).
    """
    if gains.verdict is not None and not gains.verdict.safe:
        where = gains.path if gains.path is not None else "these gains"
        raise UnsafeDesignError(
            f"{where}: refusing to {what}: the design is unsafe"
            f"{' (written with --force)' if gains.forced else ''}: "
            + "; ".join(gains.verdict.reasons) + f"; {force} overrides this for analysis only"
        )


def _model_verdict(model, given=None) -> tuple[str | None, tuple]:
    """(status, reasons) of a model's identification verdict: `given` when set (a
    ``(status, reasons)`` pair, e.g. :func:`pneusid.report.model_verdict` of its
    file), else the model file's own ``verdict``, if it has one."""
    if given is not None:
        status, reasons = given
        return (None if status in (None, "unknown") else str(status)), tuple(str(r) for r in reasons)
    verdict = getattr(model, "verdict", None)
    status = getattr(verdict, "status", None)
    if status in (None, "unknown"):
        return None, ()
    return str(status), tuple(str(r) for r in getattr(verdict, "reasons", ()) or ())


def gains_verdict(design: PfcDesign, observer: ObserverDesign, *, model=None, model_verdict=None,
                  **limits) -> DesignVerdict:
    """The design gate (:func:`pneusid.gate.check_design`) of a PFC-O design, with the
    identification verdict of `model` when it carries one (``read_model(path).verdict``)
    or the ``(status, reasons)`` pair `model_verdict`."""
    status, reasons = _model_verdict(model, model_verdict)
    return check_design(design, observer, model_verdict=status, model_reasons=reasons, **limits)


# ---------------------------------------------------------------------- build


def design_gains(
    model,
    *,
    lam: float,
    n1: int,
    n2: int | None = None,
    form: str = "observable",
    observer_poles=None,
    disturbance_observer: bool = False,
    disturbance_pole: float = DEFAULT_DISTURBANCE_POLE,
    input_compensation: bool = False,
    hold_band_mm: float = 0.0,
    u_limit: float = PWM_LIMIT,
    max_speed_mm_s: float = DEFAULT_MAX_SPEED_MM_S,
    model_verdict=None,
    margins: bool = True,
    limits: Mapping | None = None,
) -> Gains:
    """Design a PFC-O (or offset-free PFC-O) for a model: the gains, gated, in memory.

    What ``pneusid design`` builds before it writes: :func:`pneusid.pfc.design_pfc`,
    the observer (:func:`pneusid.observer.design_observer`, or with
    `disturbance_observer` :func:`pneusid.observer.design_disturbance_observer`),
    the design gate (:func:`gains_verdict`) and the margins. Write it with
    ``write_gains(path, g.design, g.observer, model=..., hold_band_mm=g.hold_band_mm,
    compensation=g.compensation)``; run it with ``g.controller()`` or pass it
    to :func:`pneusid.montecarlo.evaluate`.

    Parameters
    ----------
    model : PolynomialModel, ModelFile, ArxResult or control.TransferFunction
    lam, n1, n2, form : keyword-only
        As :func:`pneusid.pfc.design_pfc`.
    observer_poles : sequence of n numbers or None, keyword-only
        Poles of the state estimate; None: the paper's
        (:data:`pneusid.observer.PAPER_OBSERVER_POLES`, for a third-order model).
    disturbance_observer : bool, keyword-only
        The offset-free PFC-O: estimate a constant input disturbance too, and
        remove it (u = -K x̂ + beta r - d̂, :mod:`pneusid.law`). Default off.
    disturbance_pole : float, keyword-only
        Pole of the disturbance estimate, 0 <= p < 1 (with `disturbance_observer`).
    input_compensation : bool, keyword-only
        Invert the model's operating point u0 and Hammerstein map on the
        command (:meth:`pneusid.controllers.InputCompensation.from_model`). Default off.
    hold_band_mm : float, keyword-only
        Hold band of the command (:func:`pneusid.law.hold`), mm; 0: off.
    u_limit, max_speed_mm_s : float, keyword-only
        Saturation and sensor-fault rule, as :func:`write_gains`.
    model_verdict : (str, sequence of str) or None, keyword-only
        As :func:`write_gains`.
    limits : mapping or None, keyword-only
        Thresholds of the design gate (``lam_tolerance``, ``max_ringing_modulus``,
        ``min_delay_margin_samples`` of :func:`pneusid.gate.check_design`); None: its defaults.
    margins : bool, keyword-only
        Compute the robustness margins (``robustness``); False leaves them
        empty -- for a search that screens many designs by the gate and Ms
        alone (:func:`pneusid.tuning.robust`); :func:`write_gains` computes
        them again in any case.

    Returns
    -------
    Gains
        ``path`` None, the verdict computed (``forced`` False: an unsafe
        design is returned, and refused by ``controller()``).

    Raises
    ------
    ParameterError
        Bad λ, n1, poles, disturbance pole, hold band or limits (named).
    DesignError
        The observer cannot be placed (unobservable, or a zero at z = 1 for
        the disturbance observer).

    Examples
    --------
    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> g = design_gains(PAPER_EQ1, lam=0.95, n1=2, disturbance_observer=True, disturbance_pole=0.9)
    >>> g.offset_free, g.observer.Kob.size, g.safe
    (True, 4, True)
    >>> g.label
    'offset-free PFC-O (lambda=0.95, n1=2, disturbance pole 0.9)'
    """
    from pneusid.observer import PAPER_OBSERVER_POLES, design_disturbance_observer, design_observer
    from pneusid.pfc import design_pfc

    design = design_pfc(model, lam=lam, n1=n1, n2=n2, form=form)
    poles = PAPER_OBSERVER_POLES if observer_poles is None else observer_poles
    if v.flag(disturbance_observer, "disturbance_observer"):
        observer = design_disturbance_observer(design.A, design.B, design.C, poles, disturbance_pole)
    else:
        observer = design_observer(design.A, design.C, poles)
    compensation = InputCompensation.from_model(model) if v.flag(input_compensation, "input_compensation") \
        else None
    return Gains(
        design=design, observer=observer, model=as_model(model), model_source="model",
        u_limit=v.positive(u_limit, "u_limit", maximum=PWM_LIMIT),
        max_speed_mm_s=v.positive(max_speed_mm_s, "max_speed_mm_s"),
        verdict=gains_verdict(design, observer, model=model, model_verdict=model_verdict, **dict(limits or {})),
        robustness=design_margins(design, observer) if v.flag(margins, "margins") else {},
        hold_band_mm=v.real(hold_band_mm, "hold_band_mm", minimum=0.0, maximum=MAX_HOLD_BAND_MM),
        compensation=compensation,
    )


# ---------------------------------------------------------------------- write


def _floats(a) -> list:
    return [float(x) for x in np.asarray(a, dtype=float).reshape(-1)]


def _pole_pairs(p) -> list:
    return [[float(np.real(x)), float(np.imag(x))] for x in np.asarray(p).reshape(-1)]


def _document(g: Gains) -> dict:
    """The JSON object of `g` (everything but the provenance's date and version)."""
    d, o, m = g.design, g.observer, g.model
    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "ts_s": float(d.ts_s),
        "model": {"a": _floats(m.a), "b": _floats(m.b), "ts_s": float(m.ts_s),
                  "units": {"input": m.input_unit, "output": m.output_unit},
                  "source": g.model_source},
        "realisation": {
            "form": d.form,
            "A": [_floats(row) for row in np.asarray(d.A, dtype=float)],
            "B": _floats(d.B),
            "C": _floats(d.C),
        },
        "pfc": {
            "lam": float(d.lam),
            "n1": int(d.n1),
            "n2": None if d.n2 is None else int(d.n2),
            "K": _floats(d.K),
            "beta": float(d.beta),
            "h_n1": float(d.h_n1),
            "closed_loop_poles": _pole_pairs(d.closed_loop_poles),
        },
        "observer": {
            "Kob": _floats(o.Kob),
            "poles": _pole_pairs(o.poles),
            "requested_poles": _pole_pairs(o.requested_poles),
            "method": o.method,
            "disturbance": bool(o.disturbance),
        },
        "command": {
            "hold_band_mm": float(g.hold_band_mm),
            "input_compensation": None if g.compensation is None else g.compensation.as_dict(),
        },
        "saturation": {"u_min_pwm": -float(g.u_limit), "u_max_pwm": float(g.u_limit)},
        "sensor_fault": {"max_speed_mm_s": float(g.max_speed_mm_s), "safe_command_pwm": 0},
        "verdict": {
            "status": g.verdict.status,
            "reasons": list(g.verdict.reasons),
            "forced": bool(g.forced),
            "checks": g.verdict.checks,
        },
        "robustness": {loop: m.as_dict() for loop, m in g.robustness.items()},
        "provenance": dict(g.provenance),
    }


def _relative(p: Path, base: Path | None) -> str:
    """`p` relative to the folder `base` (the gains file's), POSIX-style, so no
    absolute machine path lands in the file; as given when no base is known."""
    if base is None:
        return p.as_posix()
    return Path(os.path.relpath(p.resolve(), base.resolve())).as_posix()


def _file_entry(item, what: str, base: Path | None = None) -> dict:
    if isinstance(item, Mapping):
        return {"file": str(item.get("file", "")), "sha256": str(item.get("sha256", ""))}
    if isinstance(item, (str, os.PathLike)):
        p = Path(item)
        if not p.is_file():
            raise FileNotFoundError(f"provenance {what} {str(p)!r} does not exist")
        return {"file": _relative(p, base), "sha256": sha256_of(p)}
    raise TypeError(f"provenance {what} must be a path or a {{'file', 'sha256'}} mapping; got {item!r}")


def _provenance(provenance, model, base: Path | None = None) -> dict:
    from pneusid import __version__

    given = dict(provenance or {})
    logs = given.pop("logs", None)
    if logs is None:
        model_prov = getattr(model, "provenance", None)
        logs = model_prov.get("logs", []) if isinstance(model_prov, Mapping) else []
    out = {"logs": [_file_entry(item, "log", base) for item in logs]}
    if "model_file" in given:
        mf = given.pop("model_file")
        out["model_file"] = None if mf is None else _file_entry(mf, "model_file", base)
    out.update(given)  # "source", "notes"; anything else the schema refuses
    now = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0)
    out["created"] = now.strftime("%Y-%m-%dT%H:%M:%SZ")
    out["pneusid_version"] = __version__
    return out


def write_gains(
    path,
    design,
    observer,
    *,
    model=None,
    provenance: Mapping | None = None,
    u_limit: float = PWM_LIMIT,
    max_speed_mm_s: float = DEFAULT_MAX_SPEED_MM_S,
    overwrite: bool = True,
    allow_unsafe: bool = False,
    lam_tolerance: float = DEFAULT_LAM_TOLERANCE,
    max_ringing_modulus: float = DEFAULT_MAX_RINGING_MODULUS,
    min_delay_margin_samples: float = DEFAULT_MIN_DELAY_MARGIN_SAMPLES,
    model_verdict=None,
    hold_band_mm: float = 0.0,
    compensation: InputCompensation | None = None,
) -> Path:
    """Write a PFC-O design to a gains JSON file (validated, atomic), gated.

    The design gate (:func:`gains_verdict`) runs first: an unsafe design is
    refused unless `allow_unsafe`, and then written with ``"verdict":
    {"status": "unsafe", "forced": true, "reasons": [...]}``. The robustness
    figures (:func:`pneusid.robustness.design_margins`) are written with it.

    Parameters
    ----------
    path : path-like
        Target file.
    design : pneusid.pfc.PfcDesign
    observer : pneusid.observer.ObserverDesign
        Designed on the same (A, C) (:func:`pneusid.observer.design_observer`),
        or on the model augmented with a constant input disturbance
        (:func:`pneusid.observer.design_disturbance_observer`: the offset-free PFC-O).
    model : PolynomialModel, ArxResult, ModelFile, control.TransferFunction or None, keyword-only
        The identified model the design came from (:func:`pneusid.model.as_model`).
        None: the (a, b) polynomials are computed from the realisation
        (marked ``"source": "realisation"``).
    provenance : mapping, keyword-only
        Optional ``"logs"`` (paths, hashed here with SHA-256, or
        ``{"file", "sha256"}`` mappings; default: the model's own provenance
        logs), ``"model_file"`` (path or mapping), ``"source"`` and
        ``"notes"`` (strings). The date (UTC) and pneusid version are added.
    u_limit : float, keyword-only
        Symmetric saturation limit, PWM counts (default the 8-bit PWM's ±255).
    max_speed_mm_s : float, keyword-only
        Sensor-fault rule: fastest physically possible rod speed.
    overwrite : bool, keyword-only
        If False, refuse to replace an existing file (FileExistsError).
    allow_unsafe : bool, keyword-only
        Write a design that fails the gate, marked unsafe (``pneusid design --force``).
    lam_tolerance, max_ringing_modulus, min_delay_margin_samples : float, keyword-only
        Limits of the gate (:func:`pneusid.gate.check_design`), stored with the verdict.
    model_verdict : (str, sequence of str) or None, keyword-only
        The model's identification verdict ``(status, reasons)``, when `model`
        does not carry it itself; "reject" makes the design unsafe.
    hold_band_mm : float, keyword-only
        The command's hold band (:func:`pneusid.law.hold`), mm; 0 (default): off.
    compensation : pneusid.controllers.InputCompensation or None, keyword-only
        The input compensation (:class:`~pneusid.controllers.InputCompensation`);
        None (default): off.

    Returns
    -------
    Path

    Raises
    ------
    UnsafeDesignError
        The design fails the gate and `allow_unsafe` is False (nothing is written).
    GainsFormatError
        The document would fail the schema (the message names the JSON path),
        or holds a non-finite number, or the design and observer disagree in size.
    ParameterTypeError
        `design`, `observer` or `model` of the wrong type, or a non-numeric limit.
    FileNotFoundError
        A provenance log does not exist.

    Examples
    --------
    >>> import control, tempfile, pathlib
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> o = design_observer(d.A, d.C, [0.1])
    >>> p = write_gains(pathlib.Path(tempfile.mkdtemp()) / "g.json", d, o)
    >>> g = read_gains(p)
    >>> g.design.beta == d.beta, g.design.n1, g.u_limit
    (True, 1, 255.0)
    """
    v.instance(design, "design", PfcDesign)
    v.instance(observer, "observer", ObserverDesign)
    n = design.A.shape[0] + (1 if observer.disturbance else 0)
    if np.asarray(observer.Kob).size != n:
        raise GainsFormatError(
            f"{path}: observer gain has {np.asarray(observer.Kob).size} entries; the design has "
            f"{design.A.shape[0]} states{' and the disturbance' if observer.disturbance else ''}"
        )
    hold_band_mm = v.real(hold_band_mm, "hold_band_mm", minimum=0.0)
    if compensation is not None:
        v.instance(compensation, "compensation", InputCompensation)
    verdict = gains_verdict(design, observer, model=model, model_verdict=model_verdict,
                            lam_tolerance=lam_tolerance, max_ringing_modulus=max_ringing_modulus,
                            min_delay_margin_samples=min_delay_margin_samples)
    forced = not verdict.safe
    if forced and not v.flag(allow_unsafe, "allow_unsafe"):
        raise UnsafeDesignError(
            f"{path}: refusing to write an unsafe design: " + "; ".join(verdict.reasons)
            + "; allow_unsafe=True (pneusid design --force) writes it marked unsafe"
        )
    gains = Gains(
        design=design, observer=observer,
        model=as_model(design.statespace() if model is None else model),
        model_source="realisation" if model is None else "model",
        u_limit=v.real(u_limit, "u_limit"), max_speed_mm_s=v.real(max_speed_mm_s, "max_speed_mm_s"),
        provenance=_provenance(provenance, model, Path(path).parent),
        verdict=verdict, forced=forced, robustness=design_margins(design, observer),
        hold_band_mm=hold_band_mm, compensation=compensation,
    )
    doc = _document(gains)
    try:
        text = json.dumps(doc, indent=2, allow_nan=False, ensure_ascii=False) + "\n"
    except ValueError as exc:
        raise GainsFormatError(f"{path}: a gain or pole is not finite ({exc})") from None
    _validate(doc, path)
    _check_consistency(doc, path)
    return atomic_write_text(path, text, overwrite=overwrite)


# ----------------------------------------------------------------------- read


def _poles(pairs) -> np.ndarray:
    p = np.array([complex(re, im) for re, im in pairs])
    out = p.real.copy() if np.all(p.imag == 0) else p
    out.setflags(write=False)
    return out


def _ro(a, dtype=float) -> np.ndarray:
    a = np.array(a, dtype=dtype)
    a.setflags(write=False)
    return a


# Sample times written by the same float agree exactly; this only forgives a decimal round trip.
_TS_RTOL = 1e-9


def _check_consistency(doc: dict, where) -> None:
    """Cross-field checks the schema cannot express: sizes, symmetric limits, poles."""
    real = doc["realisation"]
    A = np.array(real["A"], dtype=float) if all(len(r) == len(real["A"]) for r in real["A"]) else None
    if A is None:
        raise GainsFormatError(f"{where}: $.realisation.A: must be a square matrix")
    n = A.shape[0]
    disturbance = bool(doc["observer"].get("disturbance", False))
    n_obs = n + 1 if disturbance else n
    for json_path, vec, size in (
        ("$.realisation.B", real["B"], n),
        ("$.realisation.C", real["C"], n),
        ("$.pfc.K", doc["pfc"]["K"], n),
        ("$.pfc.closed_loop_poles", doc["pfc"]["closed_loop_poles"], n),
        ("$.observer.Kob", doc["observer"]["Kob"], n_obs),
        ("$.observer.poles", doc["observer"]["poles"], n_obs),
        ("$.observer.requested_poles", doc["observer"]["requested_poles"], n_obs),
    ):
        if len(vec) != size:
            what = "states and the disturbance" if size != n else "states"
            raise GainsFormatError(f"{where}: {json_path}: expected {size} entries ({what}); got {len(vec)}")
    if not math.isclose(doc["ts_s"], doc["model"]["ts_s"], rel_tol=_TS_RTOL):
        raise GainsFormatError(
            f"{where}: $.ts_s: the law's sample time {doc['ts_s']:g} s disagrees with its model's "
            f"$.model.ts_s = {doc['model']['ts_s']:g} s; a design runs at the sample time it was designed for")
    sat = doc["saturation"]
    if sat["u_min_pwm"] != -sat["u_max_pwm"]:
        raise GainsFormatError(
            f"{where}: $.saturation: limits must be symmetric; got u_min_pwm={sat['u_min_pwm']}, "
            f"u_max_pwm={sat['u_max_pwm']}"
        )
    n2 = doc["pfc"]["n2"]
    if n2 is not None and n2 <= doc["pfc"]["n1"]:
        raise GainsFormatError(f"{where}: $.pfc.n2: must exceed n1 = {doc['pfc']['n1']}; got {n2}")
    B, C = np.array(real["B"]), np.array(real["C"])
    # the observer's poles are those of the (augmented, pneusid.law.augment) pair it estimates
    Ao, _, Co = augment(A, B, C) if disturbance else (A, B, C)
    for json_path, M, stored in (
        ("$.pfc.closed_loop_poles", A - np.outer(B, doc["pfc"]["K"]), doc["pfc"]["closed_loop_poles"]),
        ("$.observer.poles", Ao - np.outer(doc["observer"]["Kob"], Co), doc["observer"]["poles"]),
    ):
        got = np.sort_complex(np.linalg.eigvals(M))
        want = np.sort_complex(_poles(stored).astype(complex))
        if not np.allclose(got, want, rtol=_POLE_RTOL, atol=_POLE_RTOL):
            raise GainsFormatError(
                f"{where}: {json_path}: stored poles {want.tolist()} disagree with the "
                f"eigenvalues {got.tolist()} of the stored matrices"
            )


def read_gains(path) -> Gains:
    """Read and validate a gains JSON file.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    Gains

    Raises
    ------
    FileNotFoundError
        No such file.
    GainsFormatError
        Not JSON, a wrong format or version, fails the schema (the message
        names the file and the JSON path), or its parts disagree (sizes, or
        poles that are not the eigenvalues of the stored matrices).

    Examples
    --------
    See :func:`write_gains`.
    """
    p = Path(path)
    doc = read_json_document(p, format=FORMAT, version=READ_VERSIONS, error=GainsFormatError,
                             what="gains format")
    _validate(doc, p)
    _check_consistency(doc, p)
    model, real, law, obs = doc["model"], doc["realisation"], doc["pfc"], doc["observer"]
    poles = _poles(law["closed_loop_poles"])
    design = PfcDesign(
        A=_ro(real["A"]), B=_ro(real["B"]), C=_ro(real["C"]),
        lam=float(law["lam"]), n1=int(law["n1"]), n2=None if law["n2"] is None else int(law["n2"]),
        K=_ro(law["K"]), beta=float(law["beta"]), h_n1=float(law["h_n1"]),
        closed_loop_poles=poles, dominant_pole=poles[int(np.argmax(np.abs(poles)))].item(),
        ts_s=float(doc["ts_s"]), form=real["form"],
    )
    observer = ObserverDesign(
        Kob=_ro(obs["Kob"]), poles=_poles(obs["poles"]),
        requested_poles=_poles(obs["requested_poles"]), method=obs["method"],
        disturbance=bool(obs.get("disturbance", False)),  # versions 1-2: none
    )
    hold_band_mm, compensation = _read_command(doc.get("command"))
    verdict, forced, robustness = _read_verdict(doc, p, design, observer)
    return Gains(
        design=design,
        observer=observer,
        model=PolynomialModel(a=model["a"], b=model["b"], ts_s=float(model["ts_s"]),
                              input_unit=model["units"]["input"], output_unit=model["units"]["output"]),
        model_source=model["source"],
        u_limit=float(doc["saturation"]["u_max_pwm"]),
        max_speed_mm_s=float(doc["sensor_fault"]["max_speed_mm_s"]),
        provenance=dict(doc["provenance"]),
        verdict=verdict,
        forced=forced,
        robustness=robustness,
        hold_band_mm=hold_band_mm,
        compensation=compensation,
        path=p,
        format_version=doc["version"],
    )


def _read_command(block) -> tuple[float, InputCompensation | None]:
    """The hold band and input compensation of a ``"command"`` block (versions 1-2: none)."""
    if block is None:
        return 0.0, None
    comp = block["input_compensation"]
    if comp is None:
        return float(block["hold_band_mm"]), None
    nl = comp["nonlinearity"]
    return float(block["hold_band_mm"]), InputCompensation(
        u0_pwm=float(comp["u0_pwm"]), nonlinearity=None if nl is None else InputNonlinearity(**nl))


def _read_verdict(doc: dict, where: Path, design: PfcDesign, observer: ObserverDesign):
    """The verdict, forced flag and margins of a document; the gate recomputed from
    the stored matrices, with the stored limits and model verdict (version 2), or
    the defaults (version 1, written before the gate: computed here)."""
    stored = doc.get("verdict")
    if stored is None:  # version 1
        return check_design(design, observer), False, design_margins(design, observer)
    checks = stored["checks"]
    again = check_design(design, observer, lam_tolerance=checks["lam_tolerance"],
                         max_ringing_modulus=checks["max_ringing_modulus"],
                         min_delay_margin_samples=checks.get("min_delay_margin_samples", 0.0),
                         model_verdict=checks.get("model_verdict"),
                         model_reasons=[r[len("model rejected by identification: "):] for r in stored["reasons"]
                                        if r.startswith("model rejected by identification: ")])
    if again.status != stored["status"]:
        raise GainsFormatError(
            f"{where}: $.verdict.status: the file says {stored['status']!r} but the design gate on its own "
            f"matrices says {again.status!r}" + (f" ({'; '.join(again.reasons)})" if again.reasons else "")
        )
    if stored["status"] == "unsafe" and not stored["forced"]:
        raise GainsFormatError(f"{where}: $.verdict.forced: an unsafe design is only ever written forced")
    robustness = {loop: Margins.from_dict(m) for loop, m in doc["robustness"].items()}
    return DesignVerdict(status=stored["status"], reasons=tuple(stored["reasons"]), checks=dict(checks)), \
        bool(stored["forced"]), robustness
