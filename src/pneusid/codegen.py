"""C code generation: the PFC-O control law of a gains file as a C99 header.

The gains JSON (:mod:`pneusid.gains`) is the hand-over to a real-time target;
:func:`c_header` turns it into one self-contained C99 header an engineer drops
into a microcontroller project (the paper's future work: PFC-O on a PSoC with
8-bit PWM, Osman et al. 2015, sec. 6). The header holds

- the constants: A, B, C of the realisation, K and beta of the PFC law
  (eq. 12), Kob of the observer (eq. 13), the saturation limit, Ts and the
  largest physically possible jump of the measurement per sample (the
  sensor-fault rule of :mod:`pneusid.controllers`);
- ``<prefix>_state``: observer estimate x̂, last good measurement, sample
  counter, samples since the last good measurement, fault count and the last
  fault (sample and reason);
- ``<prefix>_reset(state, position_mm, u_pwm)``, the start-up at the measured
  position and the command held (the observer starts at rest there), and
  ``<prefix>_reset_state(state, x0, position_mm)`` with a given estimate, as
  :meth:`pneusid.controllers.PFCOController.reset`;
- ``<prefix>_step(state, y_mm, r_mm) -> u_pwm``, as
  :meth:`pneusid.controllers.PFCOController.step`: the same tests in the same
  order, u = sat(beta r - K x̂), then x̂ <- (A x̂ + B u) + Kob (y - C x̂) with
  the *saturated* u, and on a sensor fault the safe command 0 (both valves
  shut) with x̂ <- A x̂;
- ``<prefix>_valves(u, &a, &b)``: the paper's appendix comparator, rounding
  half away from zero as :func:`pneusid.excitation.comparator_duties`.

The text comes from a Jinja2 template, ``pneusid/templates/pfco_gains.h.j2``
(package data); the values reach it printed as C literals. Everything is
``static inline`` on fixed-size arrays: no malloc, no globals, one state struct
per controller instance; only ``isfinite`` of ``<math.h>`` is used (a macro,
no libm call).

Exactness. With ``real="double"`` every constant is printed with 17
significant digits, which round-trips an IEEE double exactly, and every sum and
product is written in the order :mod:`pneusid.law` evaluates it -- dot products
left to right, nothing fused -- which is the arithmetic the runtime
:class:`~pneusid.controllers.PFCOController` does on Python floats. The
commands and estimates then agree bit for bit. Compile with
``-ffp-contract=off`` (GCC/Clang) so the C compiler does not fuse ``a*b + c``
-- GCC does by default in GNU mode on targets with FMA (ARMv7E-M with FPU,
x86-64-v3).

``real="float"`` makes every number and every operation single precision, for
an MCU without a double-precision FPU (note that on AVR ``double`` *is* 32-bit
anyway). The constants are then the nearest floats, printed with 9 significant
digits (exact for floats), and the commands differ from Python at float
precision (about 1e-7 relative per operation; a test keeps them within 1e-3
of full scale over a saturating trajectory with faults).
"""

from __future__ import annotations

import os
import re
from functools import lru_cache
from pathlib import Path

import jinja2
import numpy as np

from pneusid import _validate as v
from pneusid import controllers, law
from pneusid._files import atomic_write_text, sha256_of
from pneusid.constants import DUTY_MAX
from pneusid.errors import CodegenError, ParameterError, ParameterTypeError
from pneusid.excitation import GUARD_CODES, GuardedPlayer
from pneusid.gains import as_gains, read_gains, refuse_unsafe
from pneusid.ident.modelfile import require_rig_input_unit, require_rig_output_unit

__all__ = ["REALS", "FAULT_CODES", "TEMPLATE", "EXCITATION_TEMPLATE", "c_header", "write_c_header",
           "excitation_header"]

#: Floating-point types the header can be generated for.
REALS = ("double", "float")

#: The Jinja2 template of the header (package data, ``pneusid/templates``).
TEMPLATE = "pfco_gains.h.j2"

#: The Jinja2 template of the guarded excitation (:func:`excitation_header`).
EXCITATION_TEMPLATE = "stroke_guard.h.j2"

#: Fault reason codes of ``<prefix>_state.last_fault`` (``<PREFIX>_FAULT_<NAME>``),
#: one per test of :meth:`pneusid.controllers.PFCOController.step`, in its order.
FAULT_CODES = {
    "NONE": 0,
    "Y_NOT_FINITE": 1,
    "R_NOT_FINITE": 2,
    "OUT_OF_STROKE": 6,  # numbered after the older codes, which a target may already use
    "JUMP": 3,
    "FROZEN": 7,
    "STATE_NOT_FINITE": 4,
    "U_NOT_FINITE": 5,
}

# A C identifier; no leading underscore (C99 7.1.3 reserves those at file scope).
_C_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")


# ------------------------------------------------------------------ checks


def _check_prefix(prefix) -> str:
    if not isinstance(prefix, str):
        raise ParameterTypeError(f"prefix must be a string; got {v.describe(prefix)}")
    if not _C_IDENTIFIER.match(prefix):
        raise CodegenError(
            f"prefix must be a C identifier (an ASCII letter, then letters, digits or '_'); "
            f"got {prefix!r}"
        )
    return prefix


# --------------------------------------------------------------- printing


def _literal(value: float, real: str) -> str:
    """A C floating literal that is exactly `value` (double) or its nearest float."""
    if real == "double":
        text = format(float(value), ".17g")  # 17 digits round-trip any double
    else:
        text = format(float(np.float32(value)), ".9g")  # 9 digits round-trip any float
    if not any(ch in text for ch in ".en"):
        text += ".0"  # "255" would be an int literal; "255f" is not C
    return text + ("f" if real == "float" else "")


def _vector(values, real: str) -> str:
    return "{" + ", ".join(_literal(x, real) for x in np.asarray(values, dtype=float).reshape(-1)) + "}"


def _comment_text(text) -> str:
    """`text` safe inside a /* */ comment: ASCII, one line, no comment end and no
    comment start (``/*`` inside a comment is -Wcomment, an error under -Werror)."""
    text = str(text).encode("ascii", "backslashreplace").decode("ascii")
    return " ".join(text.split()).replace("*/", "* /").replace("/*", "/ *")


def _poles_text(poles) -> str:
    out = []
    for p in np.asarray(poles).reshape(-1):
        p = complex(p)
        out.append(f"{p.real:.6g}" if p.imag == 0 else f"{p.real:.6g}{p.imag:+.6g}i")
    return ", ".join(out)


@lru_cache(maxsize=2)
def _template(real: str, name: str = TEMPLATE) -> jinja2.Template:
    # C, not HTML: no autoescaping; every value reaches the template printed
    # by the filters below (or as a checked identifier / integer).
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("pneusid", "templates"),
        autoescape=False,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )
    env.filters.update(
        lit=lambda x: _literal(x, real),
        vector=lambda x: _vector(x, real),
        comment=_comment_text,
        comment_repr=lambda x: _comment_text(repr(x)),
        poles=_poles_text,
        short=lambda a: ", ".join(f"{x:.6g}" for x in np.asarray(a, dtype=float).reshape(-1)),
    )
    return env.get_template(name)


# ----------------------------------------------------------------- header


def c_header(gains, *, prefix: str = "pfco", real: str = "double", allow_unsafe: bool = False,
             relative_to=None) -> str:
    """C99 header running the PFC-O law of a gains file on a real-time target.

    Renders the Jinja2 template :data:`TEMPLATE`, which writes the per-sample
    law of :mod:`pneusid.law` operation by operation (see the module
    docstring): u = -K x̂ + beta r (eq. 12) saturated to the gains' limit, the
    observer x̂(k+1) = A x̂ + B u + Kob (y - C x̂) (eq. 13) fed with the
    saturated u, and the sensor-fault safe state of
    :meth:`pneusid.controllers.PFCOController.step` (non-finite or physically
    impossible measurement -> u = 0, counted). Also the appendix comparator as
    ``<prefix>_valves``.

    Parameters
    ----------
    gains : pneusid.gains.Gains or path-like
        The gains (from :func:`pneusid.gains.read_gains`), or a gains file.
        The header comment names the file and its SHA-256 when the gains came
        from one.
    prefix : str, keyword-only
        C identifier prefixing every name: ``<prefix>_step``, ``<prefix>_state``,
        ``<PREFIX>_N``, ... (so several controllers can share a program).
    real : {"double", "float"}, keyword-only
        Floating type of the constants and of all arithmetic (typedef
        ``<prefix>_real``). "float" is for MCUs without a double FPU; results
        then differ from Python at float precision.
    allow_unsafe : bool, keyword-only
        Generate C for a design the gate found unsafe (``pneusid codegen
        --force-unsafe``: the second force, after the ``design --force`` that
        wrote it). The header then says so in its first lines.
    relative_to : path-like or None, keyword-only
        The folder the header goes to: the gains file is named relative to it
        (default: relative to the current folder), never by an absolute path.

    Returns
    -------
    str
        The header text. Public C API, with ``R`` = ``<prefix>_real``:

        - ``int <prefix>_reset(<prefix>_state *s, R position_mm, R u_pwm)``:
          start-up at the reading now and the command held now (0: valves
          shut): the observer starts at rest there, no start-up burst
          (:meth:`pneusid.controllers.PFCOController.reset` with
          `position_mm` and `u_pwm`). Returns 0, or -1 for a non-finite value
          or a command beyond the saturation (then zeros, no jump reference).
        - ``int <prefix>_reset_state(<prefix>_state *s, const R *x0, const R *position_mm)``:
          x0 (N values) or NULL for zeros; position_mm NULL, or the current
          measurement against which the first jump is checked. Returns 0, or
          -1 if ``*position_mm`` is not finite (then treated as NULL).
        - ``R <prefix>_step(<prefix>_state *s, R y_mm, R r_mm)``: one sample,
          returns the saturated command in PWM counts (0 on a sensor fault).
        - ``void <prefix>_valves(R u_pwm, uint8_t *valve_a, uint8_t *valve_b)``:
          duties 0..255, rounding half away from zero; |u| > 255 gives 255, a
          non-finite u gives 0, 0 (where pneusid's comparator raises).

    Raises
    ------
    UnsafeDesignError
        The gains' verdict is "unsafe" and `allow_unsafe` is False.
    DesignError
        The gains' model output is not in mm (the unit of the header's fault limits), or its input
        not in PWM counts (the unit of its saturation and frozen-sensor threshold).
    CodegenError
        `prefix` is not a C identifier starting with a letter.
    ParameterError
        `real` is neither "double" nor "float".
    GainsFormatError
        `gains` is a path to a file that fails its schema (from
        :func:`pneusid.gains.read_gains`).
    ParameterTypeError
        `gains` is neither a Gains nor a path; `prefix` is not a string.

    Examples
    --------
    >>> import control, tempfile, pathlib
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer
    >>> from pneusid.gains import build_gains, write_gains, read_gains
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> p = write_gains(pathlib.Path(tempfile.mkdtemp()) / "g.json",
    ...                 build_gains(d, design_observer(d.A, d.C, [0.1])))
    >>> h = c_header(read_gains(p), prefix="axis1")
    >>> [name in h for name in ("axis1_reset(", "axis1_step(", "axis1_valves(")]
    [True, True, True]
    >>> "#define AXIS1_N 1" in h, f"AXIS1_BETA = {d.beta:.17g};" in h
    (True, True)
    """
    # importlib.metadata: looked up when a file is written, not on import
    from pneusid import __version__

    prefix = _check_prefix(prefix)
    real = v.choice(real, "real", REALS)
    g = as_gains(gains)
    if not v.flag(allow_unsafe, "allow_unsafe"):
        refuse_unsafe(g, what="generate C", force="pneusid codegen --force-unsafe (allow_unsafe=True)")
    # the speed, jump, sensor and setpoint limits below are in mm: a model in another unit trips them
    require_rig_output_unit(g.model.output_unit, f"gains {g.path or '(object)'}", doing="the C header's fault limits")
    require_rig_input_unit(g.model.input_unit, f"gains {g.path or '(object)'}", doing="the C header")
    if g.path is not None and Path(g.path).is_file():
        base = Path.cwd() if relative_to is None else Path(relative_to)
        shown = Path(os.path.relpath(Path(g.path).resolve(), base.resolve())).as_posix()
        source = f"{_comment_text(shown)}\n *   SHA-256 {sha256_of(g.path)}"
    else:
        source = "(a Gains object not read from a file; no SHA-256)"
    prov = dict(g.provenance or {})
    lit = lambda x: _literal(x, real)  # noqa: E731
    matrices = law.matrices(g.design, g.observer)  # augmented for the offset-free PFC-O
    start_y, start_u = law.start_gains(matrices.A, matrices.B, matrices.C)
    return _template(real).render(
        prefix=prefix, P=prefix.upper(), R=f"{prefix}_real", real=real,
        n=matrices.n_states, start_y=start_y, start_u=start_u, design=g.design, observer=g.observer, model=g.model, law=matrices,
        hold_band_mm=float(g.hold_band_mm),
        comp=None if g.compensation is None else tuple(float(x) for x in g.compensation.parameters),
        v_safe=0.0 if g.compensation is None else float(g.compensation.linear_input(0.0)),
        u_limit=g.u_limit, max_speed_mm_s=g.max_speed_mm_s,
        max_jump_mm=g.max_speed_mm_s * g.design.ts_s,
        sensor_range=tuple(lit(x) for x in controllers.sensor_range_mm()),
        setpoint_range=tuple(lit(x) for x in controllers.setpoint_range_mm()),
        frozen=(lit(controllers.FROZEN_COMMAND_PWM), lit(controllers.FROZEN_TOLERANCE_MM), controllers.FROZEN_SAMPLES),
        source=source, created=prov.get("created", "?"), made_by=prov.get("pneusid_version", "?"),
        origin=prov.get("source", "-"), version=__version__,
        fault_codes=FAULT_CODES, zero=lit(0.0), half=lit(0.5),
        unsafe=None if g.verdict is None or g.verdict.safe else "; ".join(g.verdict.reasons),
        robustness=g.robustness.get("pfc-o"),
        duty_max=lit(float(DUTY_MAX)), duty_max_int=DUTY_MAX,
    )


def write_c_header(gains_path, out_path, *, prefix: str = "pfco", real: str = "double",
                   overwrite: bool = True, allow_unsafe: bool = False) -> Path:
    """Read a gains file and write its C99 header (atomic).

    Parameters
    ----------
    gains_path : path-like
        Gains JSON (:func:`pneusid.gains.write_gains`).
    out_path : path-like
        Header to write, e.g. ``pfco_gains.h``.
    prefix, real : keyword-only
        As in :func:`c_header`.
    overwrite : bool, keyword-only
        If False, refuse to replace an existing file (FileExistsError).
    allow_unsafe : bool, keyword-only
        See :func:`c_header`.

    Returns
    -------
    Path
        `out_path`.

    Raises
    ------
    UnsafeDesignError
        The design is unsafe and `allow_unsafe` is False (nothing is written).
    FileNotFoundError
        No gains file at `gains_path`.
    GainsFormatError
        The gains file fails its schema or format version.
    CodegenError
        Bad `prefix` (see :func:`c_header`).
    ParameterError
        Bad `real`.

    Examples
    --------
    >>> import control, tempfile, pathlib
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer
    >>> from pneusid.gains import build_gains, write_gains
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> tmp = pathlib.Path(tempfile.mkdtemp())
    >>> g = write_gains(tmp / "g.json", build_gains(d, design_observer(d.A, d.C, [0.1])))
    >>> h = write_c_header(g, tmp / "pfco_gains.h", real="float")
    >>> "typedef float pfco_real;" in h.read_text()
    True
    """
    prefix = _check_prefix(prefix)
    real = v.choice(real, "real", REALS)
    text = c_header(read_gains(gains_path), prefix=prefix, real=real, allow_unsafe=allow_unsafe,
                    relative_to=Path(out_path).parent)
    return atomic_write_text(out_path, text, overwrite=overwrite)


def excitation_header(plan, *, guard=None, prefix: str = "exc", ts_s: float | None = None,
                      about: str = "") -> str:
    """C99 header playing an excitation plan on a target with the stroke guard in the loop.

    Renders :data:`EXCITATION_TEMPLATE`: the plan's runs (levels and hold
    times) as two constant tables, the guard's limits, and
    ``<prefix>_reset``, ``<prefix>_step``, ``<prefix>_done`` and
    ``<prefix>_valves`` -- :class:`pneusid.excitation.GuardedPlayer` operation
    for operation, so the target commands exactly what Python's guard commands
    on the same readings (the limits are printed as exact doubles; the
    comparisons are the only arithmetic).

    Parameters
    ----------
    plan : ExcitationDesign, pneusid.planfile.PlanFile or (levels, lengths)
        As :class:`pneusid.excitation.GuardedPlayer`.
    guard : pneusid.excitation.StrokeGuard, keyword-only
        Default ``StrokeGuard()`` (a plan file's own guard is not taken
        implicitly: pass ``plan.guard``).
    prefix : str, keyword-only
        C identifier prefixing every name (default "exc").
    ts_s : float, keyword-only, optional
        Sample time; default the design's (required for (levels, lengths)).
    about : str, keyword-only
        One line for the header comment (how the plan was designed).

    Returns
    -------
    str
        The header. Public C API: ``void <prefix>_reset(<prefix>_state *s)``,
        ``double <prefix>_step(<prefix>_state *s, double y_mm, int *code)``
        (the command in PWM counts; `code` the :data:`pneusid.excitation.GUARD_CODES`
        of the sample), ``int <prefix>_done(const <prefix>_state *s)`` and
        ``<prefix>_valves(u, &a, &b)`` (the comparator of the PFC-O header).

    Raises
    ------
    CodegenError
        A prefix that is not a C identifier; a run longer than 2**32 - 1 samples.
    ParameterError
        A bad plan or guard; no `ts_s` for a plan given as (levels, lengths).

    Examples
    --------
    >>> from pneusid.excitation import continuous_step
    >>> h = excitation_header(continuous_step(500, seed=1))
    >>> [name in h for name in ("exc_reset(", "exc_step(", "exc_done(", "exc_valves(")]
    [True, True, True, True]
    >>> "#define EXC_N_SAMPLES 500ul" in h
    True
    """
    # importlib.metadata: looked up when a file is written, not on import
    from pneusid import __version__

    prefix = _check_prefix(prefix)
    player = GuardedPlayer(plan, guard=guard)
    if ts_s is None:
        if getattr(plan, "ts_s", None) is None:
            raise ParameterError("ts_s is needed for a plan given as (levels, lengths)")
        ts_s = plan.ts_s
    ts_s = v.positive(ts_s, "ts_s")
    if max(player.lengths) > 2**32 - 1 or player.n_samples > 2**32 - 1:
        raise CodegenError(f"the plan has {player.n_samples} samples; the target counts them in 32 bits")
    g = player.guard
    lit = lambda x: _literal(x, "double")  # noqa: E731
    return _template("double", EXCITATION_TEMPLATE).render(
        prefix=prefix, P=prefix.upper(), R=f"{prefix}_real", n_runs=len(player.lengths),
        n_samples=player.n_samples, ts_s=ts_s,
        levels=[str(int(x)) for x in player.levels], lengths=[f"{n}ul" for n in player.lengths],
        amplitude_plan=max(abs(x) for x in player.levels), about=about or "-",
        band=g.band_mm, release=g.release_band_mm, sensor=g.sensor_range_mm, stroke=g.stroke_mm,
        margin=g.margin_mm, amplitude=g.amplitude, guard_codes=GUARD_CODES, version=__version__,
        zero=lit(0.0), half=lit(0.5), duty_max=lit(float(DUTY_MAX)), duty_max_int=DUTY_MAX,
    )
