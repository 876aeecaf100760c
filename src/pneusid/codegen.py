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
- ``<prefix>_reset(state, x0, position_mm)``, as
  :meth:`pneusid.controllers.PFCOController.reset`;
- ``<prefix>_step(state, y_mm, r_mm) -> u_pwm``, as
  :meth:`pneusid.controllers.PFCOController.step`: the same tests in the same
  order, u = sat(beta r - K x̂), then x̂ <- (A x̂ + B u) + Kob (y - C x̂) with
  the *saturated* u, and on a sensor fault the safe command 0 (both valves
  shut) with x̂ <- A x̂;
- ``<prefix>_valves(u, &a, &b)``: the paper's appendix comparator, rounding
  half away from zero as :func:`pneusid.excitation.comparator_duties`.

Everything is ``static inline`` on fixed-size arrays: no malloc, no globals, one
state struct per controller instance; only ``isfinite`` of ``<math.h>`` is
used (a macro, no libm call).

Exactness. With ``real="double"`` every constant is printed with 17
significant digits, which round-trips an IEEE double exactly, and every sum and
product is written in the order Python evaluates it (dot products left to
right). The commands then agree with :class:`~pneusid.controllers.PFCOController`
to rounding: bit for bit wherever NumPy's own products are plain, unfused,
left-to-right sums, e.g. a first-order design; within a few units in the last
place otherwise, because the BLAS behind ``A @ x`` (OpenBLAS) may use fused
multiply-adds and its own summation order. Compile with ``-ffp-contract=off``
(GCC/Clang) so the C compiler does not fuse ``a*b + c`` either -- GCC does by
default in GNU mode on targets with FMA (ARMv7E-M with FPU, x86-64-v3).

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
from pathlib import Path

import numpy as np

from pneusid._files import atomic_write_text, sha256_of
from pneusid.errors import PneusidError

__all__ = ["CodegenError", "REALS", "FAULT_CODES", "c_header", "write_c_header"]

#: Floating-point types the header can be generated for.
REALS = ("double", "float")

#: Fault reason codes of ``<prefix>_state.last_fault`` (``<PREFIX>_FAULT_<NAME>``),
#: one per test of :meth:`pneusid.controllers.PFCOController.step`, in its order.
FAULT_CODES = {
    "NONE": 0,
    "Y_NOT_FINITE": 1,
    "R_NOT_FINITE": 2,
    "JUMP": 3,
    "STATE_NOT_FINITE": 4,
    "U_NOT_FINITE": 5,
}

# A C identifier; no leading underscore (C99 7.1.3 reserves those at file scope).
_C_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")


class CodegenError(PneusidError):
    """C code cannot be generated with the options given (prefix, real type)."""


# ------------------------------------------------------------------ checks


def _check_prefix(prefix) -> str:
    if not isinstance(prefix, str):
        raise TypeError(f"prefix must be a string; got {type(prefix).__name__}")
    if not _C_IDENTIFIER.match(prefix):
        raise CodegenError(
            f"prefix must be a C identifier (an ASCII letter, then letters, digits or '_'); "
            f"got {prefix!r}"
        )
    return prefix


def _check_real(real) -> str:
    if real not in REALS:
        raise CodegenError(f"real must be one of {REALS}; got {real!r}")
    return real


def _as_gains(gains):
    """A :class:`pneusid.gains.Gains`, read from `gains` if it is a path."""
    from pneusid.gains import read_gains

    if isinstance(gains, (str, os.PathLike)):
        return read_gains(gains)
    for attr in ("A", "B", "C", "K", "beta", "Kob", "u_limit", "ts_s", "max_speed_mm_s"):
        if not hasattr(gains, attr):
            raise TypeError(
                f"gains must be a pneusid.gains.Gains or a gains file path (missing {attr!r}); "
                f"got {type(gains).__name__}"
            )
    return gains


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
    return "{" + ", ".join(_literal(v, real) for v in np.asarray(values, dtype=float).reshape(-1)) + "}"


def _comment_text(text) -> str:
    """`text` safe inside a /* */ comment: ASCII, one line, no comment end."""
    text = str(text).encode("ascii", "backslashreplace").decode("ascii")
    return " ".join(text.split()).replace("*/", "* /")


def _poles_text(poles) -> str:
    out = []
    for p in np.asarray(poles).reshape(-1):
        p = complex(p)
        out.append(f"{p.real:.6g}" if p.imag == 0 else f"{p.real:.6g}{p.imag:+.6g}i")
    return ", ".join(out)


def _dot(row: str, vec: str, n: int) -> str:
    """((row[0]*vec[0] + row[1]*vec[1]) + ...): NumPy's left-to-right order."""
    return " + ".join(f"{row}[{j}] * {vec}[{j}]" for j in range(n))


# ----------------------------------------------------------------- header


def _banner(g, prefix: str, real: str) -> str:
    from pneusid import __version__

    if g.path is not None and Path(g.path).is_file():
        source = f"{_comment_text(g.path)}\n *   SHA-256 {sha256_of(g.path)}"
    else:
        source = "(a Gains object not read from a file; no SHA-256)"
    prov = dict(getattr(g, "provenance", {}) or {})
    n2 = "" if g.n2 is None else f", n2 = {g.n2}"
    lines = [
        "/*",
        f" * {prefix}: PFC-O controller (Osman et al. 2015, eqs. 12-13) for a real-time target.",
        " * Generated by pneusid codegen -- do not edit; regenerate from the gains file.",
        " *",
        f" * gains file: {source}",
        f" *   created {_comment_text(prov.get('created', '?'))} by pneusid "
        f"{_comment_text(prov.get('pneusid_version', '?'))}; "
        f"source: {_comment_text(prov.get('source', '-'))}",
        f" * header generated by pneusid {_comment_text(__version__)}, real = {real}",
        " *",
        f" * design: lambda = {g.lam!r}, n1 = {g.n1}{n2}, "
        f"{_comment_text(g.form or 'unnamed')} realisation, Ts = {g.ts_s:g} s",
        f" *   closed-loop poles eig(A - B K) = {_poles_text(g.closed_loop_poles)}",
        f" *   observer poles eig(A - Kob C)  = {_poles_text(g.observer_poles)}",
        f" *   saturation |u| <= {g.u_limit:g} PWM counts; sensor fault: a jump of more than "
        f"{g.max_speed_mm_s:g} mm/s * Ts per sample",
        f" *   model a = [{', '.join(f'{v:.6g}' for v in g.model_a)}], "
        f"b = [{', '.join(f'{v:.6g}' for v in g.model_b)}]",
        " *",
        " * Per sample k (pneusid.controllers.PFCOController.step):",
        " *   fault tests, in order: y not finite, r not finite, |y - y_good| > MAX_JUMP_MM *",
        " *     (samples since the last good y), xhat not finite, u not finite;",
        " *   no fault: u = sat(beta r - K xhat);  xhat <- (A xhat + B u) + Kob (y - C xhat)",
        " *   fault:    u = 0 (both valves shut), counted;  xhat <- A xhat",
        " *",
    ]
    if real == "double":
        lines.append(
            " * Constants have 17 significant digits (exact doubles). Compile with"
        )
        lines.append(
            " * -ffp-contract=off so that a*b + c is not fused: the commands then match"
        )
        lines.append(" * pneusid to rounding (bit for bit where NumPy's products are unfused).")
    else:
        lines.append(" * real = float: constants are the nearest floats (9 digits) and all")
        lines.append(" * arithmetic is single precision, so the commands differ from pneusid")
        lines.append(" * at float precision (~1e-7 relative per operation).")
    lines.append(" */")
    return "\n".join(lines)


def c_header(gains, *, prefix: str = "pfco", real: str = "double") -> str:
    """C99 header running the PFC-O law of a gains file on a real-time target.

    Reproduces :meth:`pneusid.controllers.PFCOController.step` operation by
    operation (see the module docstring): the law u = -K x̂ + beta r (eq. 12)
    saturated to the gains' limit, the observer x̂(k+1) = A x̂ + B u + Kob (y -
    C x̂) (eq. 13) fed with the saturated u, and the sensor-fault safe state
    (non-finite or physically impossible measurement -> u = 0, counted). Also
    the appendix comparator as ``<prefix>_valves``.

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

    Returns
    -------
    str
        The header text. Public C API, with ``R`` = ``<prefix>_real``:

        - ``int <prefix>_reset(<prefix>_state *s, const R *x0, const R *position_mm)``:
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
    CodegenError
        `prefix` is not a C identifier starting with a letter, or `real` is
        neither "double" nor "float".
    GainsFormatError
        `gains` is a path to a file that fails its schema (from
        :func:`pneusid.gains.read_gains`).
    TypeError
        `gains` is neither a Gains nor a path; `prefix` is not a string.

    Examples
    --------
    >>> import control, tempfile, pathlib
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer
    >>> from pneusid.gains import write_gains, read_gains
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> p = write_gains(pathlib.Path(tempfile.mkdtemp()) / "g.json", d,
    ...                 design_observer(d.A, d.C, [0.1]))
    >>> h = c_header(read_gains(p), prefix="axis1")
    >>> [name in h for name in ("axis1_reset(", "axis1_step(", "axis1_valves(")]
    [True, True, True]
    >>> "#define AXIS1_N 1" in h, f"AXIS1_BETA = {d.beta:.17g};" in h
    (True, True)
    """
    prefix = _check_prefix(prefix)
    real = _check_real(real)
    g = _as_gains(gains)
    P = prefix.upper()
    R = f"{prefix}_real"
    A = np.asarray(g.A, dtype=float)
    n = A.shape[0]
    lit = lambda v: _literal(v, real)  # noqa: E731
    zero, half = lit(0.0), lit(0.5)
    duty_max = lit(255.0)
    faults = "\n".join(
        f"#define {P}_FAULT_{name} {code}" for name, code in FAULT_CODES.items()
    )
    a_rows = ",\n    ".join(_vector(row, real) for row in A)
    # x_next[i] = ((A x)_i + B_i u) + Kob_i (y - C x): the order of PFCOController.step
    observer_rows = "\n".join(
        f"            x_next[{i}] = (({_dot(f'{P}_A[{i}]', 'x', n)}) + {P}_B[{i}] * u) "
        f"+ {P}_KOB[{i}] * e;"
        for i in range(n)
    )
    predict_rows = "\n".join(f"        x_next[{i}] = {_dot(f'{P}_A[{i}]', 'x', n)};" for i in range(n))
    finite_x = " && ".join(f"isfinite(x[{i}])" for i in range(n))
    return f"""{_banner(g, prefix, real)}
#ifndef {P}_GAINS_H
#define {P}_GAINS_H

#include <math.h>   /* isfinite (a macro: no libm call) */
#include <stdint.h>

typedef {real} {R};

/* ---- constants (from the gains file) ---- */
#define {P}_N {n}   /* number of states */
static const {R} {P}_TS_S = {lit(g.ts_s)};   /* sample time, s */
static const {R} {P}_A[{P}_N][{P}_N] = {{
    {a_rows}
}};
static const {R} {P}_B[{P}_N] = {_vector(g.B, real)};
static const {R} {P}_C[{P}_N] = {_vector(g.C, real)};
/* PFC law u = -K xhat + beta r (eq. 12) */
static const {R} {P}_K[{P}_N] = {_vector(g.K, real)};
static const {R} {P}_BETA = {lit(g.beta)};
/* observer gain, eig(A - Kob C) = observer poles (eq. 13) */
static const {R} {P}_KOB[{P}_N] = {_vector(g.Kob, real)};
/* saturation: -U_MAX_PWM <= u <= U_MAX_PWM (8-bit PWM) */
static const {R} {P}_U_MAX_PWM = {lit(g.u_limit)};
/* sensor fault: largest physically possible jump per sample, max_speed_mm_s * Ts */
static const {R} {P}_MAX_SPEED_MM_S = {lit(g.max_speed_mm_s)};
static const {R} {P}_MAX_JUMP_MM = {lit(g.max_speed_mm_s * g.ts_s)};

/* ---- fault reasons (state.last_fault), in the order they are tested ---- */
{faults}

typedef struct {{
    {R} xhat[{P}_N];     /* observer estimate xhat(k), used by the next step */
    {R} y_good_mm;       /* last good measurement (valid if has_y_good) */
    int has_y_good;
    uint32_t since_good;  /* samples since the last good measurement (>= 1, saturates) */
    uint32_t k;           /* steps since reset (wraps after 2^32) */
    uint32_t n_faults;    /* sensor faults since reset */
    uint32_t last_fault_k; /* sample index of the last fault */
    int last_fault;       /* {P}_FAULT_* of the last fault ({P}_FAULT_NONE: none yet) */
    {R} last_u;          /* command returned by the last step */
}} {prefix}_state;

/* Restart (PFCOController.reset): xhat = x0 ({P}_N values) or zeros if x0 is NULL;
 * position_mm: NULL, or the current measurement against which the first
 * sample's jump is checked. Faults cleared. Returns 0, or -1 if *position_mm
 * is not finite (it is then ignored, as NULL). */
static inline int {prefix}_reset({prefix}_state *s, const {R} *x0, const {R} *position_mm)
{{
    int i;
    for (i = 0; i < {P}_N; ++i)
        s->xhat[i] = x0 ? x0[i] : {zero};
    s->k = 0u;
    s->n_faults = 0u;
    s->last_fault_k = 0u;
    s->last_fault = {P}_FAULT_NONE;
    s->since_good = 1u;
    s->last_u = {zero};
    s->y_good_mm = {zero};
    s->has_y_good = 0;
    if (position_mm) {{
        if (!isfinite(*position_mm))
            return -1;
        s->y_good_mm = *position_mm;
        s->has_y_good = 1;
    }}
    return 0;
}}

/* One sample (PFCOController.step): measured position y_mm and setpoint r_mm
 * (mm) -> saturated command u (PWM counts); 0 on a sensor fault. */
static inline {R} {prefix}_step({prefix}_state *s, {R} y_mm, {R} r_mm)
{{
    const {R} *x = s->xhat;
    {R} x_next[{P}_N];
    {R} u = {zero};
    int fault = {P}_FAULT_NONE;
    int i;

    if (!isfinite(y_mm)) {{
        fault = {P}_FAULT_Y_NOT_FINITE;
    }} else if (!isfinite(r_mm)) {{
        fault = {P}_FAULT_R_NOT_FINITE;
    }} else if (s->has_y_good) {{
        const {R} allowed = {P}_MAX_JUMP_MM * ({R})s->since_good;
        const {R} jump = y_mm - s->y_good_mm;
        if (jump > allowed || -jump > allowed)  /* |jump| > allowed */
            fault = {P}_FAULT_JUMP;
    }}
    if (fault == {P}_FAULT_NONE && !({finite_x}))
        fault = {P}_FAULT_STATE_NOT_FINITE;

    if (fault == {P}_FAULT_NONE) {{
        {R} v;
        s->y_good_mm = y_mm;
        s->has_y_good = 1;
        s->since_good = 1u;
        v = {P}_BETA * r_mm - ({_dot(f'{P}_K', 'x', n)});
        if (isfinite(v)) {{
            const {R} e = y_mm - ({_dot(f'{P}_C', 'x', n)});
            u = v > {P}_U_MAX_PWM ? {P}_U_MAX_PWM : (v < -{P}_U_MAX_PWM ? -{P}_U_MAX_PWM : v);
            /* eq. (13) with the saturated u, the command the valves receive */
{observer_rows}
        }} else {{
            fault = {P}_FAULT_U_NOT_FINITE;
        }}
    }}
    if (fault != {P}_FAULT_NONE) {{
        /* safe state: both valves shut; predict without the measurement, with u = 0 */
        u = {zero};
        s->n_faults += 1u;
        s->last_fault_k = s->k;
        s->last_fault = fault;
        if (s->since_good < UINT32_MAX)
            s->since_good += 1u;
{predict_rows}
    }}
    for (i = 0; i < {P}_N; ++i)
        s->xhat[i] = x_next[i];
    s->k += 1u;
    s->last_u = u;
    return u;
}}

/* Appendix comparator (pneusid.excitation.comparator_duties): u > 0 -> valve A,
 * u < 0 -> valve B, duty = floor(|u| + 0.5) (half away from zero), the other 0.
 * |u| > 255 gives 255; a non-finite u gives 0, 0 (both valves shut). */
static inline void {prefix}_valves({R} u_pwm, uint8_t *valve_a, uint8_t *valve_b)
{{
    {R} mag, d;
    uint8_t duty;
    *valve_a = 0u;
    *valve_b = 0u;
    if (!isfinite(u_pwm) || u_pwm == {zero})
        return;
    mag = u_pwm > {zero} ? u_pwm : -u_pwm;
    d = mag + {half};  /* truncation of d >= 0 is floor */
    duty = d >= {duty_max} ? (uint8_t)255u : (uint8_t)d;
    if (u_pwm > {zero})
        *valve_a = duty;
    else
        *valve_b = duty;
}}

#endif /* {P}_GAINS_H */
"""


def write_c_header(gains_path, out_path, *, prefix: str = "pfco", real: str = "double",
                   overwrite: bool = True) -> Path:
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

    Returns
    -------
    Path
        `out_path`.

    Raises
    ------
    FileNotFoundError
        No gains file at `gains_path`.
    GainsFormatError
        The gains file fails its schema or format version.
    CodegenError
        Bad `prefix` or `real` (see :func:`c_header`).

    Examples
    --------
    >>> import control, tempfile, pathlib
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_observer
    >>> from pneusid.gains import write_gains
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> tmp = pathlib.Path(tempfile.mkdtemp())
    >>> g = write_gains(tmp / "g.json", d, design_observer(d.A, d.C, [0.1]))
    >>> h = write_c_header(g, tmp / "pfco_gains.h", real="float")
    >>> "typedef float pfco_real;" in h.read_text()
    True
    """
    from pneusid.gains import read_gains

    prefix = _check_prefix(prefix)
    real = _check_real(real)
    text = c_header(read_gains(gains_path), prefix=prefix, real=real)
    return atomic_write_text(out_path, text, overwrite=overwrite)
