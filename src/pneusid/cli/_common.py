"""What the subcommands share: their common options, the checks of option values
(the message names the option as the user typed it: ``--step``, not
``setpoint_mm``), reading the model and gains files they name, and JSON output.

The checks here are the command line's boundary: the library checks its
arguments again by their Python names, but a user of the command line is told
about the option they typed, and before any work is done or any file written.
Heavy modules (numpy, control, the library) are imported inside the functions,
so ``pneusid --help`` stays light.
"""

from __future__ import annotations

import argparse
import contextlib
import json
from pathlib import Path
from typing import Any

from pneusid._files import jsonable  # the one conversion to JSON types (light: no numpy)
from pneusid.constants import PWM_LIMIT, STROKE_MM, TS_S

__all__ = [
    "MAX_SIMULATE_SAMPLES",
    "MAX_TUNE_SAMPLES",
    "MAX_LOAD_KG",
    "UNSTABLE_POLE_TOL",
    "add_model_option",
    "add_gains_option",
    "add_output_option",
    "add_json_option",
    "add_observer_poles_option",
    "add_step_option",
    "check_compensation",
    "add_duration_option",
    "output_path",
    "step_mm",
    "duration_s",
    "option_names",
    "coincidence_point",
    "u_limit",
    "observer_poles",
    "read_model_option",
    "read_gains_option",
    "jsonable",
    "print_json",
    "poles_text",
    "pole_pairs",
    "add_force_unsafe_option",
    "verdict_lines",
    "add_gate_options",
    "gate_limits",
    "load_case_options",
    "margins_lines",
]

#: Longest ``pneusid simulate`` run, in samples: 10 min at the paper's Ts = 0.01 s
#: (its longest run is 18 s); a few MB of log, and well under a minute on the rig.
MAX_SIMULATE_SAMPLES = 60_000
#: Longest ``pneusid tune`` evaluation, in samples: 60 s at Ts = 0.01 s. The grid
#: simulates all 19 × n1_max designs at once (570 at n1_max = 30), so memory
#: grows with designs × samples (~30 MB per signal here).
MAX_TUNE_SAMPLES = 6_000
#: Heaviest ``--load-kg``: ten times the paper's heaviest case (10 kg vertical is
#: already near the 120 N cylinder's capacity: gravity ≈ 98 N).
MAX_LOAD_KG = 100.0
#: An identified near-integrator lands a little above |p| = 1 (1.0002 is common);
#: such a mode grows less than 7-fold over the paper's 18 s evaluation and the
#: saturated loop holds it. A pole farther out makes the grid's saturated step
#: responses diverge, and ``tune`` refuses the model.
UNSTABLE_POLE_TOL = 1e-3


# --------------------------------------------------------------------------- options
def add_model_option(p: argparse.ArgumentParser) -> None:
    """``--model MODEL.json`` (required)."""
    p.add_argument("--model", required=True, metavar="MODEL.json", help="model JSON (pneusid identify)")


def add_gains_option(p: argparse.ArgumentParser) -> None:
    """``--gains GAINS.json`` (required)."""
    p.add_argument("--gains", required=True, metavar="GAINS.json", help="gains JSON (pneusid design)")


def add_output_option(p: argparse.ArgumentParser, *, metavar: str, default: str | None, help: str) -> None:
    """``-o/--output FILE``; never a directory, a raw log, or inside a data folder."""
    p.add_argument("-o", "--output", metavar=metavar, default=default,
                   help=f"{help}; never a raw log or a file inside a data folder")


def add_json_option(p: argparse.ArgumentParser) -> None:
    """``--json``: one JSON object on standard output (NaN printed as null)."""
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")


def add_observer_poles_option(p: argparse.ArgumentParser) -> None:
    """``--observer-poles P ...`` (default the paper's 0.05, 0.04, 0.001)."""
    from pneusid.observer import PAPER_OBSERVER_POLES  # only when this subcommand is built

    p.add_argument("--observer-poles", type=float, nargs="+", default=list(PAPER_OBSERVER_POLES),
                   metavar="P", help="observer poles, one per state, inside the unit circle "
                   "(default: the paper's %(default)s)")


def add_offset_free_options(p: argparse.ArgumentParser) -> None:
    """``--disturbance-observer``, ``--disturbance-pole P``, ``--hold-band MM``,
    ``--input-compensation``: the offset-free PFC-O of :mod:`pneusid.law` (all off by default)."""
    from pneusid.observer import DEFAULT_DISTURBANCE_POLE

    p.add_argument("--disturbance-observer", action="store_true",
                   help="offset-free PFC-O: also estimate a constant input disturbance d and remove it "
                   "(u = -K x̂ + beta r - d̂; Pannocchia & Rawlings 2003)")
    p.add_argument("--disturbance-pole", type=float, default=None, metavar="P",
                   help=f"pole of the disturbance estimate, 0 <= P < 1 (default {DEFAULT_DISTURBANCE_POLE:g}; "
                   "needs --disturbance-observer)")
    p.add_argument("--hold-band", type=float, default=0.0, metavar="MM",
                   help="shut the valves while |r - y| < MM (the positioning tolerance, at most the ±2 %% "
                   "settling band of a 100 mm step, 2 mm; default 0: off)")
    p.add_argument("--input-compensation", action="store_true",
                   help="invert the model's operating point u0 and Hammerstein input map on the command")


def offset_free_options(args: argparse.Namespace) -> dict:
    """The keywords of :func:`pneusid.gains.design_gains` from :func:`add_offset_free_options`'
    options, each checked and named."""
    from pneusid import _validate as v
    from pneusid.errors import ParameterError
    from pneusid.law import MAX_HOLD_BAND_MM
    from pneusid.observer import DEFAULT_DISTURBANCE_POLE

    if args.disturbance_pole is not None and not args.disturbance_observer:
        raise ParameterError("--disturbance-pole needs --disturbance-observer (the pole of its estimate); "
                             f"got --disturbance-pole {args.disturbance_pole:g} alone")
    pole = DEFAULT_DISTURBANCE_POLE if args.disturbance_pole is None else args.disturbance_pole
    return {
        "disturbance_observer": bool(args.disturbance_observer),
        "disturbance_pole": v.real(pole, "--disturbance-pole", minimum=0.0, maximum=1.0, include_maximum=False),
        "hold_band_mm": v.real(args.hold_band, "--hold-band", minimum=0.0, maximum=MAX_HOLD_BAND_MM),
        "input_compensation": bool(args.input_compensation),
    }


def check_compensation(model, path: str, options: dict) -> None:
    """With ``--input-compensation``, refuse a model whose operating point or input map
    the compensation cannot invert on an 8-bit PWM (:class:`pneusid.controllers.InputCompensation`),
    naming the model file."""
    from pneusid.controllers import InputCompensation
    from pneusid.errors import ParameterError

    if options["input_compensation"]:
        try:
            InputCompensation.from_model(model)
        except ParameterError as exc:
            raise ParameterError(f"--input-compensation: --model {path}: {exc}") from None


def add_step_option(p: argparse.ArgumentParser, *, default: float = 100.0) -> None:
    """``--step MM``: a step up from rest at 0 mm, inside the stroke."""
    p.add_argument("--step", type=float, default=default,
                   help=f"step from rest at 0 mm, mm: 0 < STEP <= {STROKE_MM:g} (the stroke); "
                   "default %(default)g")


def add_duration_option(p: argparse.ArgumentParser, *, default: float, max_samples: int) -> None:
    """``--duration S`` up to `max_samples` samples."""
    p.add_argument("--duration", type=float, default=default,
                   help=f"simulated time, s (default %(default)g; at most {max_samples} samples, "
                   f"{max_samples * TS_S:g} s at Ts = {TS_S:g} s)")


# --------------------------------------------------------------------------- checks
def output_path(value: str | None, option: str = "-o") -> Path | None:
    """The output file an option names, refused before any work if pneusid may not write it.

    Raises
    ------
    OutputPathError
        A directory, a raw log, a file a manifest lists, or a path inside a data
        folder (:func:`pneusid._files.check_target`).
    """
    if value is None:
        return None
    from pneusid._files import check_target

    return check_target(value, name=option)


def step_mm(value: Any, option: str = "--step") -> float:
    """A step from rest at 0 mm whose setpoint lies inside the stroke, 0 < step <= STROKE_MM.

    >>> step_mm(1000.0)
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: --step 1000 mm leaves the stroke: a step from rest at 0 mm must end inside the cylinder's 0..200 mm (0 < --step <= 200)
    """
    from pneusid import _validate as v
    from pneusid.errors import ParameterError

    s = v.real(value, option)
    if s <= 0:
        raise ParameterError(f"{option} must be > 0 mm: a step up from rest at 0 mm, inside the 0..{STROKE_MM:g} "
                             f"mm stroke; got {s:g}")
    if s > STROKE_MM:
        raise ParameterError(f"{option} {s:g} mm leaves the stroke: a step from rest at 0 mm must end inside the "
                             f"cylinder's 0..{STROKE_MM:g} mm (0 < {option} <= {STROKE_MM:g})")
    return s


def duration_s(value: Any, option: str, *, ts_s: float, max_samples: int) -> float:
    """A simulated time of at least 2 and at most `max_samples` samples of `ts_s`.

    >>> duration_s(1e9, "--duration", ts_s=0.01, max_samples=60_000)
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: --duration must be a finite number > 0 and <= 600; got 1000000000.0 (the largest allowed is 600 s = 60000 samples at Ts = 0.01 s)
    """
    from pneusid import _validate as v
    from pneusid.errors import ParameterError

    longest = max_samples * ts_s
    try:
        d = v.positive(value, option, maximum=longest)
    except ParameterError as exc:
        if isinstance(exc, TypeError):
            raise
        raise ParameterError(f"{exc} (the largest allowed is {longest:g} s = {max_samples} samples at "
                             f"Ts = {ts_s:g} s)") from None
    if d < 2 * ts_s:
        raise ParameterError(f"{option} must cover at least 2 samples (>= {2 * ts_s:g} s at Ts = {ts_s:g} s); "
                             f"got {d:g}")
    return d


@contextlib.contextmanager
def option_names(**options: str):
    """Inside, a library check of one of the arguments `options` maps names the option instead.

    The library checks each argument once, at its public edge, and its message starts with
    the argument's name (``lam must be a finite number > 0 and < 1; got 1.5``, every check
    of :mod:`pneusid._validate`); a command that passes an option through unchecked wraps
    the call so the user reads the option they typed (``--lam must be ...``).

    Parameters
    ----------
    **options : str
        Argument name → command-line option (``lam="--lam"``).

    Raises
    ------
    ParameterError
        The library's, of the same class, its message naming the option.
    """
    from pneusid.errors import ParameterError

    try:
        yield
    except ParameterError as exc:
        text = str(exc)
        for argument, option in options.items():
            if text.startswith(f"{argument} ") or text.startswith(f"{argument}["):
                raise type(exc)(option + text[len(argument):]) from None
        raise


def coincidence_point(value: Any, option: str, *, minimum: int = 1) -> int:
    """A coincidence point (samples), minimum..MAX_HORIZON of :mod:`pneusid.pfc`."""
    from pneusid import _validate as v
    from pneusid.pfc import MAX_HORIZON

    return v.integer(value, option, minimum=minimum, maximum=MAX_HORIZON)


def u_limit(value: Any, option: str = "--u-limit") -> float:
    """The saturation, 0 < u_limit <= the 8-bit PWM's 255 counts."""
    from pneusid import _validate as v

    return v.positive(value, option, maximum=PWM_LIMIT)


def observer_poles(values: Any, n_states: int, option: str = "--observer-poles") -> list[float]:
    """One real observer pole per state, each strictly inside the unit circle (eq. 14)."""
    from pneusid import _validate as v
    from pneusid.errors import ParameterError

    poles = v.vector(values, option)
    if poles.size != n_states:
        raise ParameterError(f"{option} must hold {n_states} poles, one per state of the model; got {poles.size}")
    outside = [p for p in poles.tolist() if abs(p) >= 1.0]
    if outside:
        raise ParameterError(f"{option} must lie strictly inside the unit circle (|p| < 1); got {outside[0]:g}")
    return poles.tolist()


def read_model_option(path: str, *, option: str = "--model", stable: bool = False):
    """Read the model file an option names and check that it can be controlled.

    Parameters
    ----------
    path : str
    option : str, keyword-only
    stable : bool, keyword-only
        Also refuse a model with a pole beyond ``1 + UNSTABLE_POLE_TOL``
        (``tune``: its saturated step responses only diverge).

    Returns
    -------
    pneusid.ident.modelfile.ModelFile

    Raises
    ------
    ModelFormatError
        The file is missing or fails its format (from :func:`pneusid.ident.modelfile.read_model`).
    DesignError
        Its b is all zero (u does not move y), its output is not in mm, or (`stable`) it
        is unstable; the message names the file and the pole or the unit.
    """
    import numpy as np

    from pneusid.errors import DesignError
    from pneusid.ident.modelfile import read_model
    from pneusid.pfc import check_order

    from pneusid.ident.modelfile import require_rig_output_unit

    model = read_model(path)
    check_order(model, f"{option} {path}")
    require_rig_output_unit(model.model.output_unit, f"{option} {path}", doing="design")
    if not np.any(model.b):
        raise DesignError(f"{option} {path}: the model's b is all zero, so u has no effect on y and there is "
                          "nothing to control; identify it again from a log in which the valves move the rod")
    if stable:
        poles = np.roots(model.a)
        worst = poles[np.argmax(np.abs(poles))] if poles.size else 0.0
        if abs(worst) > 1.0 + UNSTABLE_POLE_TOL:
            raise DesignError(
                f"{option} {path}: the model is unstable: pole {_complex_text(worst)} lies outside the unit "
                f"circle (|p| = {abs(worst):.4g} > 1), so the saturated (±{PWM_LIMIT:g} PWM) step responses of "
                "the tuning grid diverge; identify a stable model (check the log and the orders)"
            )
    return model


def read_gains_option(path: str, *, option: str = "--gains"):
    """Read the gains file an option names (:func:`pneusid.gains.read_gains`)."""
    from pneusid.gains import read_gains

    if not Path(path).exists():
        raise FileNotFoundError(f"{option} {path}: no such file")
    return read_gains(path)


# --------------------------------------------------------------------------- output
def print_json(obj: Any) -> None:
    """Print `obj` as one valid JSON document (never a bare NaN)."""
    print(json.dumps(jsonable(obj), indent=2, allow_nan=False, ensure_ascii=False))


def _complex_text(z) -> str:
    z = complex(z)
    # Six significant digits: a near-integrating pole at 1.0002 must not print as "1".
    return f"{z.real:.6g}" if abs(z.imag) < 1e-12 else f"{z.real:.6g}{z.imag:+.6g}j"


def poles_text(poles) -> str:
    """Poles (or zeros) as ``0.9987, 0.711+0.1j, ...``, six significant digits."""
    return ", ".join(_complex_text(p) for p in poles)


def pole_pairs(poles) -> list[list[float]]:
    """Poles as ``[[re, im], ...]`` for JSON."""
    return [[float(complex(p).real), float(complex(p).imag)] for p in poles]


# --------------------------------------------------------------------------- the gate
def add_force_unsafe_option(p: argparse.ArgumentParser, *, what: str) -> None:
    """``--force-unsafe``: the second force, to use a gains file the design gate marked unsafe."""
    p.add_argument("--force-unsafe", action="store_true",
                   help=f"{what} even if the gains file's verdict is unsafe (written by design --force); "
                   "for analysis only, never for a target")


def add_gate_options(p: argparse.ArgumentParser, *, rig: bool = True) -> None:
    """The design gate's thresholds (:func:`pneusid.gate.check_design`) and the load-case
    run on the twin (:func:`pneusid.fitness.check_load_cases`), each an option."""
    from pneusid.gate import DEFAULT_LAM_TOLERANCE, DEFAULT_MAX_RINGING_MODULUS, DEFAULT_MIN_DELAY_MARGIN_SAMPLES
    from pneusid.metrics import DEFAULT_METRIC_OPTIONS

    g = p.add_argument_group("design gate (every threshold printed with the verdict)")
    g.add_argument("--lam-tolerance", type=float, default=DEFAULT_LAM_TOLERANCE, metavar="D",
                   help="largest distance of the dominant closed-loop pole from lambda (default %(default)g)")
    g.add_argument("--max-ringing-modulus", type=float, default=DEFAULT_MAX_RINGING_MODULUS, metavar="M",
                   help="refuse a negative-real or complex closed-loop pole above this modulus (default %(default)g)")
    g.add_argument("--min-delay-margin", type=float, default=DEFAULT_MIN_DELAY_MARGIN_SAMPLES, metavar="SAMPLES",
                   help="smallest delay margin of the loop at the plant input, samples; the valves alone lag "
                   "about 0.2 (default %(default)g)")
    g.add_argument("--settling-band", type=float, default=100 * DEFAULT_METRIC_OPTIONS.settling_threshold,
                   metavar="PERCENT", help="a load case is reached when the rod settles within this band of a "
                   "100 mm step on the twin (default ±%(default)g %%)")
    if rig:
        g.add_argument("--rig", default=None, metavar="RIG.json",
                       help="the twin the load cases run on (pneusid rig calibrate); default the shipped twin "
                       "calibrated to the paper's Tables 2-4")
    g.add_argument("--no-load-cases", action="store_true",
                   help="skip running the design on the paper's 8 load cases on the twin")


def gate_limits(args: argparse.Namespace) -> dict:
    """The keywords of :func:`pneusid.gate.check_design` from :func:`add_gate_options`, checked and named."""
    from pneusid import _validate as v

    return {"lam_tolerance": v.positive(args.lam_tolerance, "--lam-tolerance"),
            "max_ringing_modulus": v.real(args.max_ringing_modulus, "--max-ringing-modulus", minimum=0.0,
                                          maximum=1.0),
            "min_delay_margin_samples": v.real(args.min_delay_margin, "--min-delay-margin", minimum=0.0)}


def load_case_options(args: argparse.Namespace):
    """The metric options of the load-case run (its settling band from ``--settling-band``), or None
    with ``--no-load-cases``."""
    import dataclasses

    from pneusid import _validate as v
    from pneusid.metrics import DEFAULT_METRIC_OPTIONS

    band = v.real(args.settling_band, "--settling-band", minimum=0.0, maximum=50.0, include_minimum=False)
    return None if args.no_load_cases else dataclasses.replace(DEFAULT_METRIC_OPTIONS,
                                                                settling_threshold=band / 100.0)


def verdict_lines(verdict, *, forced: bool = False, load_cases=None) -> list[str]:
    """The design gate's verdict as printed lines, with every threshold it used, then the
    load cases on the twin (:class:`pneusid.fitness.LoadCaseVerdict`) when run."""
    c = verdict.checks
    dm = c.get("delay_margin_samples")
    limits = (f"--lam-tolerance {c['lam_tolerance']:g}, --max-ringing-modulus {c['max_ringing_modulus']:g}, "
              f"--min-delay-margin {c.get('min_delay_margin_samples', 0.0):g} samples")
    if verdict.safe:
        lines = [f"  verdict: safe on the model (both loops stable, dominant pole within {c['lam_tolerance']:g} of "
                 f"lambda, no pole ringing above |p| = {c['max_ringing_modulus']:g}, delay margin "
                 f"{'∞' if dm is None else f'{dm:.3g}'} >= {c.get('min_delay_margin_samples', 0.0):g} samples)"]
    else:
        lines = ["  verdict: UNSAFE" + (" (forced: written marked unsafe; codegen and controller() refuse it)"
                                        if forced else "")] + [f"    - {r}" for r in verdict.reasons]
        lines.append(f"    thresholds: {limits}")
    if load_cases is not None:
        lines.append(f"  {load_cases.summary()}")
        lines += [f"    - {r}" for r in load_cases.reasons()]
    return lines


def margins_lines(robustness: dict) -> list[str]:
    """The margins of each loop (:mod:`pneusid.robustness`) as printed lines."""
    names = {"pfc-o": "PFC-O loop at the plant input", "state-feedback": "state-feedback loop (state measured)"}
    return [f"  {names[loop]}: {m.text()}" for loop, m in robustness.items()]

