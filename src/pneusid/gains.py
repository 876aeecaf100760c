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
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from pneusid import _validate as v
from pneusid._files import atomic_write_text, packaged_schema, read_json_document, sha256_of
from pneusid._jsonschema import first_error
from pneusid.constants import PWM_LIMIT
from pneusid.controllers import DEFAULT_MAX_SPEED_MM_S, InputCompensation, PFCOController
from pneusid.errors import GainsFormatError, ParameterError, UnsafeDesignError
from pneusid.law import MAX_HOLD_BAND_MM, augment
from pneusid.model import InputNonlinearity, PolynomialModel, as_model
from pneusid.observer import (
    DEFAULT_DISTURBANCE_POLE,
    PAPER_OBSERVER_POLES,
    ObserverDesign,
    design_disturbance_observer,
    design_observer,
)
from pneusid.gate import (DEFAULT_LAM_TOLERANCE, DEFAULT_MAX_RINGING_MODULUS, DEFAULT_MIN_DELAY_MARGIN_SAMPLES,
                          DesignVerdict, check_design)
from pneusid.pfc import PfcDesign, design_pfc
from pneusid.robustness import Margins, design_margins

__all__ = ["FORMAT", "FORMAT_VERSION", "READ_VERSIONS", "Gains", "as_gains", "build_gains", "design_gains", "write_gains", "read_gains",
           "gains_schema", "gains_verdict", "refuse_unsafe"]

FORMAT = "pneusid-gains"
FORMAT_VERSION = 3
#: Versions :func:`read_gains` reads (1: before the verdict and robustness blocks;
#: 2: before the offset-free PFC-O's disturbance observer and command block).
READ_VERSIONS = (1, 2, 3)

# Relative tolerance for the stored poles to agree with the stored matrices.
_POLE_RTOL = 1e-6


def gains_schema() -> dict:
    """The published JSON Schema of the gains file (a fresh dict)."""
    return packaged_schema("gains.schema.json")


def _validate(doc, where) -> None:
    error = first_error(doc, "gains.schema.json")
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

    def with_provenance(self, items: Mapping) -> Gains:
        """These gains with `items` added to (or replacing keys of) their provenance
        (``"model_file"``, ``"source"``, ``"notes"``, ``"logs"``: see :func:`build_gains`)."""
        return replace(self, provenance={**self.provenance, **v.instance(items, "provenance", Mapping)})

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
        if not v.flag(allow_unsafe, "allow_unsafe"):
            refuse_unsafe(self, what="build its controller")
        return PFCOController(self.design, self.observer, u_limit=self.u_limit,
                              max_speed_mm_s=self.max_speed_mm_s, hold_band_mm=self.hold_band_mm,
                              compensation=self.compensation)


def as_gains(gains, name: str = "gains") -> Gains:
    """A :class:`Gains` as given, or read from the gains JSON file `gains` names (:func:`read_gains`).

    The one conversion of a "gains or the path of a gains file" argument
    (:func:`pneusid.codegen.c_header`, :func:`pneusid.loadcases.run_load_cases`, ...).

    Raises
    ------
    ParameterTypeError
        Neither a :class:`Gains` nor a path; the message names `name`.
    FileNotFoundError, GainsFormatError
        As :func:`read_gains`.

    Examples
    --------
    >>> as_gains({"K": [1.0]})
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterTypeError: gains must be a pneusid.gains.Gains or the path of a gains JSON; got {'K': [1.0]} (dict)
    """
    if isinstance(gains, (str, os.PathLike)):
        return read_gains(gains)
    return v.instance(gains, name, Gains, "a pneusid.gains.Gains or the path of a gains JSON")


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


def build_gains(
    design: PfcDesign,
    observer: ObserverDesign,
    *,
    model=None,
    model_verdict=None,
    u_limit: float = PWM_LIMIT,
    max_speed_mm_s: float = DEFAULT_MAX_SPEED_MM_S,
    hold_band_mm: float = 0.0,
    compensation: InputCompensation | None = None,
    provenance: Mapping | None = None,
    force: bool = False,
    margins: bool = True,
    lam_tolerance: float = DEFAULT_LAM_TOLERANCE,
    max_ringing_modulus: float = DEFAULT_MAX_RINGING_MODULUS,
    min_delay_margin_samples: float = DEFAULT_MIN_DELAY_MARGIN_SAMPLES,
) -> Gains:
    """The :class:`Gains` of a designed law and observer: checked, gated, with its margins.

    The one place a :class:`Gains` is put together from its parts (what
    :func:`design_gains` calls after designing them): the parts are checked
    here, the design gate (:func:`gains_verdict`) and the robustness margins
    (:func:`pneusid.robustness.design_margins`) computed here, and
    :func:`write_gains` writes the result as it is.

    Parameters
    ----------
    design : pneusid.pfc.PfcDesign
    observer : pneusid.observer.ObserverDesign
        Designed on the same (A, C) (:func:`pneusid.observer.design_observer`),
        or on the model augmented with a constant input disturbance
        (:func:`pneusid.observer.design_disturbance_observer`: the offset-free PFC-O).
    model : PolynomialModel, ArxResult, ModelFile, control.TransferFunction or None, keyword-only
        The identified model the design came from (:func:`pneusid.model.as_model`).
        None: the (a, b) polynomials are computed from the realisation
        (``model_source`` ``"realisation"``).
    model_verdict : (str, sequence of str) or None, keyword-only
        The model's identification verdict ``(status, reasons)``, when `model`
        does not carry it itself; "reject" makes the design unsafe.
    u_limit : float, keyword-only
        Symmetric saturation limit, PWM counts, 0 < u_limit <= 255 (default the 8-bit PWM's ±255).
    max_speed_mm_s : float, keyword-only
        Sensor-fault rule: fastest physically possible rod speed.
    hold_band_mm : float, keyword-only
        The command's hold band (:func:`pneusid.law.hold`), mm; 0 (default): off.
    compensation : pneusid.controllers.InputCompensation or None, keyword-only
        The input compensation; None (default): off.
    provenance : mapping or None, keyword-only
        Optional ``"logs"`` (paths, hashed with SHA-256 when written, or
        ``{"file", "sha256"}`` mappings; default: the model's own provenance
        logs), ``"model_file"`` (path or mapping), ``"source"`` and
        ``"notes"`` (strings). :func:`write_gains` adds the date (UTC) and
        the pneusid version.
    force : bool, keyword-only
        Record that an unsafe design is to be written anyway (``pneusid
        design --force``): ``forced`` is True when the gate fails and `force`
        is set, and :func:`write_gains` then writes it marked unsafe.
    margins : bool, keyword-only
        Compute the robustness margins (default); False leaves them empty --
        for a search that screens many designs by the gate and Ms alone
        (:func:`pneusid.tuning.robust`); such gains cannot be written.
    lam_tolerance, max_ringing_modulus, min_delay_margin_samples : float, keyword-only
        Limits of the gate (:func:`pneusid.gate.check_design`), stored with the verdict.

    Returns
    -------
    Gains
        ``path`` None.

    Raises
    ------
    GainsFormatError
        The design and observer disagree in size.
    ParameterError
        A bad limit or hold band (named).
    ParameterTypeError
        `design`, `observer`, `model` or `compensation` of the wrong type.

    Examples
    --------
    >>> import control
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> g = build_gains(d, design_observer(d.A, d.C, [0.1]))
    >>> g.safe, g.forced, g.model_source, sorted(g.robustness)
    (True, False, 'realisation', ['pfc-o', 'state-feedback'])
    """
    v.instance(design, "design", PfcDesign)
    v.instance(observer, "observer", ObserverDesign)
    n = design.A.shape[0] + (1 if observer.disturbance else 0)
    if np.asarray(observer.Kob).size != n:
        raise GainsFormatError(
            f"observer gain has {np.asarray(observer.Kob).size} entries; the design has "
            f"{design.A.shape[0]} states{' and the disturbance' if observer.disturbance else ''}"
        )
    if compensation is not None:
        v.instance(compensation, "compensation", InputCompensation)
    polynomial = as_model(design.statespace() if model is None else model)
    given = dict(provenance or {})
    if "logs" not in given:  # the model's own logs (its file's provenance), kept before `model` is reduced
        model_prov = getattr(model, "provenance", None)
        given["logs"] = list(model_prov.get("logs", [])) if isinstance(model_prov, Mapping) else []
    verdict = gains_verdict(design, observer, model=model, model_verdict=model_verdict,
                            lam_tolerance=lam_tolerance, max_ringing_modulus=max_ringing_modulus,
                            min_delay_margin_samples=min_delay_margin_samples)
    return Gains(
        design=design, observer=observer, model=polynomial,
        model_source="realisation" if model is None else "model",
        u_limit=v.positive(u_limit, "u_limit", maximum=PWM_LIMIT),
        max_speed_mm_s=v.positive(max_speed_mm_s, "max_speed_mm_s"),
        provenance=given,
        verdict=verdict, forced=v.flag(force, "force") and not verdict.safe,
        robustness=design_margins(design, observer) if v.flag(margins, "margins") else {},
        hold_band_mm=v.real(hold_band_mm, "hold_band_mm", minimum=0.0, maximum=MAX_HOLD_BAND_MM),
        compensation=compensation,
    )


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
    provenance: Mapping | None = None,
    force: bool = False,
    margins: bool = True,
    limits: Mapping | None = None,
) -> Gains:
    """Design a PFC-O (or offset-free PFC-O) for a model: the gains, gated, in memory.

    What ``pneusid design`` builds before it writes: :func:`pneusid.pfc.design_pfc`,
    the observer (:func:`pneusid.observer.design_observer`, or with
    `disturbance_observer` :func:`pneusid.observer.design_disturbance_observer`),
    then :func:`build_gains` (the design gate and the margins). Write it with
    ``write_gains(path, g)``; run it with ``g.controller()`` or pass it
    to :func:`pneusid.montecarlo.evaluate_scenarios`.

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
    hold_band_mm, u_limit, max_speed_mm_s, model_verdict, provenance, force, margins : keyword-only
        As :func:`build_gains`.
    limits : mapping or None, keyword-only
        Thresholds of the design gate (``lam_tolerance``, ``max_ringing_modulus``,
        ``min_delay_margin_samples`` of :func:`build_gains`); None: its defaults.

    Returns
    -------
    Gains
        ``path`` None, the verdict computed (an unsafe design is returned,
        ``forced`` only with `force`; :func:`write_gains` and
        ``controller()`` refuse it otherwise).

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
    design = design_pfc(model, lam=lam, n1=n1, n2=n2, form=form)
    poles = PAPER_OBSERVER_POLES if observer_poles is None else observer_poles
    if v.flag(disturbance_observer, "disturbance_observer"):
        observer = design_disturbance_observer(design.A, design.B, design.C, poles, disturbance_pole)
    else:
        observer = design_observer(design.A, design.C, poles)
    compensation = InputCompensation.from_model(model) if v.flag(input_compensation, "input_compensation") \
        else None
    return build_gains(design, observer, model=model, model_verdict=model_verdict, u_limit=u_limit,
                       max_speed_mm_s=max_speed_mm_s, hold_band_mm=hold_band_mm, compensation=compensation,
                       provenance=provenance, force=force, margins=margins, **dict(limits or {}))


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


def _provenance(given: Mapping, base: Path | None = None) -> dict:
    """The provenance block of a file written in the folder `base`: the logs and
    model file hashed (paths relative to `base`), the date (UTC) and pneusid version."""
    # importlib.metadata: looked up when a file is written, not on import
    from pneusid import __version__

    given = dict(given)
    out = {"logs": [_file_entry(item, "log", base) for item in given.pop("logs", [])]}
    if "model_file" in given:
        mf = given.pop("model_file")
        out["model_file"] = None if mf is None else _file_entry(mf, "model_file", base)
    out.update(given)  # "source", "notes"; anything else the schema refuses
    now = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0)
    out["created"] = now.strftime("%Y-%m-%dT%H:%M:%SZ")
    out["pneusid_version"] = __version__
    return out


def write_gains(path, gains: Gains, *, overwrite: bool = True) -> Path:
    """Write gains to a gains JSON file (validated, atomic), as they are.

    `gains` is written as built (:func:`design_gains`, :func:`build_gains`)
    or read (:func:`read_gains`): its verdict, margins and command options
    are not computed again. An unsafe design is written only when the gains
    record that it was forced (``build_gains(..., force=True)``, ``pneusid
    design --force``), with ``"verdict": {"status": "unsafe", "forced": true,
    "reasons": [...]}``.

    Parameters
    ----------
    path : path-like
        Target file.
    gains : Gains
        With its margins (not built with ``margins=False``).
    overwrite : bool, keyword-only
        If False, refuse to replace an existing file (FileExistsError).

    Returns
    -------
    Path

    Raises
    ------
    UnsafeDesignError
        The design fails the gate and was not forced (nothing is written).
    GainsFormatError
        The document would fail the schema (the message names the JSON path),
        holds a non-finite number, or its parts disagree in size.
    ParameterError
        `gains` has no margins.
    ParameterTypeError
        `gains` is not a :class:`Gains`.
    FileNotFoundError
        A provenance log does not exist.

    Examples
    --------
    >>> import control, tempfile, pathlib
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> gains = build_gains(d, design_observer(d.A, d.C, [0.1]))
    >>> p = write_gains(pathlib.Path(tempfile.mkdtemp()) / "g.json", gains)
    >>> g = read_gains(p)
    >>> g.design.beta == d.beta, g.design.n1, g.u_limit
    (True, 1, 255.0)
    """
    v.instance(gains, "gains", Gains)
    overwrite = v.flag(overwrite, "overwrite")
    if gains.verdict is None:
        raise ParameterError("gains has no design-gate verdict; build it with build_gains or design_gains")
    if not gains.safe and not gains.forced:
        raise UnsafeDesignError(
            f"{path}: refusing to write an unsafe design: " + "; ".join(gains.verdict.reasons)
            + "; build it with force=True (pneusid design --force) to write it marked unsafe"
        )
    if not gains.robustness:
        raise ParameterError("gains has no robustness margins (built with margins=False); build it with "
                             "margins=True to write it")
    doc = _document(replace(gains, provenance=_provenance(gains.provenance, Path(path).parent)))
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
        A=v.readonly(real["A"]), B=v.readonly(real["B"]), C=v.readonly(real["C"]),
        lam=float(law["lam"]), n1=int(law["n1"]), n2=None if law["n2"] is None else int(law["n2"]),
        K=v.readonly(law["K"]), beta=float(law["beta"]), h_n1=float(law["h_n1"]),
        closed_loop_poles=poles, dominant_pole=poles[int(np.argmax(np.abs(poles)))].item(),
        ts_s=float(doc["ts_s"]), form=real["form"],
    )
    observer = ObserverDesign(
        Kob=v.readonly(obs["Kob"]), poles=_poles(obs["poles"]),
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
