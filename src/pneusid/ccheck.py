"""The generated PFC-O header, compiled and run against the twin before it touches the rig.

``pneusid codegen --check`` (:func:`check_controller`): the header of
:func:`pneusid.codegen.c_header` is compiled with the machine's C compiler and
the strict flags of :mod:`pneusid.cbuild`, loaded with :mod:`ctypes`
(:class:`CompiledController`), and run in closed loop against the twin
(:class:`pneusid.rig.Rig`) on a step, a multi-step and a start-up at rest at
mid-stroke, each started with ``<prefix>_reset(s, position, 0)`` at the first
reading. The Python controller the gains file rebuilds
(:meth:`pneusid.gains.Gains.controller`) runs the same scenarios on a second
twin with the same seed, and is also fed the C loop's own readings, so

- ``max |Δu|`` compares the two controllers on the same inputs, sample by sample;
- ``max |Δposition|`` compares the two closed loops;
- ``time per step`` is ``<prefix>_step`` timed in C over the recorded readings.

With ``real="double"`` both are expected equal bit for bit (:mod:`pneusid.law`);
with ``real="float"`` within the tolerances of :data:`TOLERANCES`.
"""

from __future__ import annotations

import ctypes
import time
import warnings
from dataclasses import dataclass

import numpy as np

from pneusid import _validate as v
from pneusid.cbuild import build_library
from pneusid.codegen import REALS, c_header
from pneusid.constants import ORIENTATIONS
from pneusid.errors import ParameterError, SensorFaultWarning
from pneusid.gains import Gains, read_gains
from pneusid.rig import Rig, RigParameters, paper_twin, read_rig
from pneusid.simulate import closed_loop, multi_step, single_step

__all__ = ["TOLERANCES", "CompiledController", "CompiledExcitation", "ScenarioCheck", "ControllerCheck",
           "SCENARIOS", "check_controller"]

#: Largest |Δu| (PWM counts) and |Δposition| (mm) accepted between the C and the
#: Python controller, per floating type. double: the header computes what
#: pneusid.law computes, so any difference at all is a defect. float: single
#: precision drifts about 1e-7 relative per operation; half a PWM count is
#: below the comparator's resolution (one duty count); in closed loop a float
#: rounding can move the sample at which the rod breaks away from static
#: friction, which shifts where it sticks by about a millimetre (1.0-1.5 mm
#: measured on the shipped studies' designs): 2 mm.
TOLERANCES = {"double": (0.0, 0.0), "float": (0.5, 2.0)}

#: The closed-loop scenarios of the check: a 100 mm step from 0 mm (5 s), the
#: paper's multi-step from 0 mm (18 s), and a start-up at rest at 100 mm with
#: the setpoint there (2 s: the reset must not burst).
SCENARIOS = ("step", "multi-step", "start-up")

_SHIM = r"""
#include <stddef.h>
#include <stdint.h>
#include "gains.h"

typedef @P@_real R;

size_t chk_state_size(void) { return sizeof(@P@_state); }
size_t chk_n_states(void) { return @PU@_N; }
int chk_reset(@P@_state *s, R position_mm, R u_pwm) { return @P@_reset(s, position_mm, u_pwm); }
int chk_reset_state(@P@_state *s, const R *x0, const R *position_mm)
{
    return @P@_reset_state(s, x0, position_mm);
}
R chk_step(@P@_state *s, R y_mm, R r_mm) { return @P@_step(s, y_mm, r_mm); }
void chk_run(@P@_state *s, size_t n, const R *y_mm, const R *r_mm, R *u_pwm)
{
    size_t k;
    for (k = 0; k < n; ++k)
        u_pwm[k] = @P@_step(s, y_mm[k], r_mm[k]);
}
void chk_valves(R u_pwm, uint8_t *a, uint8_t *b) { @P@_valves(u_pwm, a, b); }
void chk_xhat(const @P@_state *s, R *out)
{
    int i;
    for (i = 0; i < @PU@_N; ++i)
        out[i] = s->xhat[i];
}
unsigned long chk_n_faults(const @P@_state *s) { return (unsigned long)s->n_faults; }
unsigned long chk_last_fault_k(const @P@_state *s) { return (unsigned long)s->last_fault_k; }
int chk_last_fault(const @P@_state *s) { return s->last_fault; }
unsigned long chk_n_setpoint_clamps(const @P@_state *s) { return (unsigned long)s->n_setpoint_clamps; }
R chk_last_u(const @P@_state *s) { return s->last_u; }
"""


class CompiledController:
    """A C header's controller, compiled and loaded, with the runtime controller's shape.

    ``reset(...)``, ``step(y_mm, r_mm)``, ``state``, ``n_faults`` as
    :class:`pneusid.controllers.PFCOController`, so :func:`pneusid.simulate.closed_loop`
    runs it as it runs the Python one; each call goes to the compiled
    ``<prefix>_reset`` / ``<prefix>_reset_state`` / ``<prefix>_step``.

    Parameters
    ----------
    header : str
        The text of a header from :func:`pneusid.codegen.c_header`.
    prefix : str, keyword-only
        The prefix it was generated with.
    real : {"double", "float"}, keyword-only
        Its floating type.
    design : pneusid.pfc.PfcDesign or None, keyword-only
        Shown as ``.design`` (closed_loop then logs the estimate).
    folder : path-like, keyword-only, optional
        Where to build (default: a temporary folder).

    Raises
    ------
    CompilerNotFoundError
        No C compiler on this machine.
    CodegenError
        The header does not compile with :data:`pneusid.cbuild.CFLAGS`.
    """

    def __init__(self, header: str, *, prefix: str = "pfco", real: str = "double", design=None,
                 folder=None):
        real = v.choice(real, "real", REALS)
        shim = _SHIM.replace("@PU@", prefix.upper()).replace("@P@", prefix)
        self._lib = lib = build_library({"gains.h": header, "check.c": shim}, "check.c", folder=folder)
        self.real, self.prefix, self.design = real, prefix, design
        R = ctypes.c_double if real == "double" else ctypes.c_float
        self._R, self._dtype = R, (np.float64 if real == "double" else np.float32)
        state_p, real_p = ctypes.c_void_p, ctypes.POINTER(R)
        lib.chk_state_size.restype = ctypes.c_size_t
        lib.chk_n_states.restype = ctypes.c_size_t
        lib.chk_reset.argtypes, lib.chk_reset.restype = [state_p, R, R], ctypes.c_int
        lib.chk_reset_state.argtypes, lib.chk_reset_state.restype = [state_p, real_p, real_p], ctypes.c_int
        lib.chk_step.argtypes, lib.chk_step.restype = [state_p, R, R], R
        lib.chk_run.argtypes = [state_p, ctypes.c_size_t, real_p, real_p, real_p]
        lib.chk_run.restype = None
        lib.chk_valves.argtypes = [R, ctypes.POINTER(ctypes.c_uint8), ctypes.POINTER(ctypes.c_uint8)]
        lib.chk_valves.restype = None
        lib.chk_xhat.argtypes, lib.chk_xhat.restype = [state_p, real_p], None
        for name, restype in (("chk_n_faults", ctypes.c_ulong), ("chk_last_fault_k", ctypes.c_ulong),
                              ("chk_n_setpoint_clamps", ctypes.c_ulong),
                              ("chk_last_fault", ctypes.c_int), ("chk_last_u", R)):
            getattr(lib, name).argtypes, getattr(lib, name).restype = [state_p], restype
        self.n_states = int(lib.chk_n_states())
        self._state = ctypes.create_string_buffer(int(lib.chk_state_size()))
        self.reset()

    # ------------------------------------------------------------- the C API
    def reset(self, *, x0=None, position_mm: float | None = None, u_pwm: float | None = None) -> int:
        """As :meth:`pneusid.controllers.PFCOController.reset`: ``<prefix>_reset(s, position_mm,
        u_pwm or 0)`` given a position and no `x0`, else ``<prefix>_reset_state(s, x0, position_mm)``.

        Returns
        -------
        int
            The C function's return code (0, or -1 for a refused reading).
        """
        if u_pwm is not None and (x0 is not None or position_mm is None):
            raise ParameterError("reset(u_pwm=...) needs position_mm and no x0 (as PFCOController.reset)")
        if x0 is None and position_mm is not None:
            return int(self._lib.chk_reset(self._state, float(position_mm),
                                           0.0 if u_pwm is None else float(u_pwm)))
        x = None if x0 is None else (self._R * self.n_states)(*map(float, x0))
        pos = None if position_mm is None else ctypes.pointer(self._R(float(position_mm)))
        return int(self._lib.chk_reset_state(self._state, x, pos))

    def step(self, y_mm: float, r_mm: float) -> float:
        """``<prefix>_step(s, y_mm, r_mm)``: the command, PWM counts."""
        return float(self._lib.chk_step(self._state, float(y_mm), float(r_mm)))

    def run(self, y_mm, r_mm) -> np.ndarray:
        """``<prefix>_step`` over whole arrays in one C loop (no Python per sample): the commands."""
        y = np.ascontiguousarray(y_mm, dtype=self._dtype)
        r = np.ascontiguousarray(r_mm, dtype=self._dtype)
        u = np.empty_like(y)
        ptr = ctypes.POINTER(self._R)
        self._lib.chk_run(self._state, y.size, y.ctypes.data_as(ptr), r.ctypes.data_as(ptr),
                          u.ctypes.data_as(ptr))
        return u.astype(np.float64)

    def valves(self, u_pwm: float) -> tuple[int, int]:
        """``<prefix>_valves(u)``: the duties of valve A and valve B."""
        a, b = ctypes.c_uint8(), ctypes.c_uint8()
        self._lib.chk_valves(float(u_pwm), ctypes.byref(a), ctypes.byref(b))
        return int(a.value), int(b.value)

    @property
    def state(self) -> np.ndarray:
        """The estimate x̂ the next step uses, shape (N,)."""
        out = (self._R * self.n_states)()
        self._lib.chk_xhat(self._state, out)
        return np.array(out[:], dtype=np.float64)

    @property
    def n_faults(self) -> int:
        """Sensor faults since the reset (``state.n_faults``)."""
        return int(self._lib.chk_n_faults(self._state))

    @property
    def n_setpoint_clamps(self) -> int:
        """Steps whose setpoint was clamped into the stroke (``state.n_setpoint_clamps``)."""
        return int(self._lib.chk_n_setpoint_clamps(self._state))

    @property
    def last_fault_k(self) -> int:
        """Sample of the last fault (``state.last_fault_k``)."""
        return int(self._lib.chk_last_fault_k(self._state))

    @property
    def last_fault(self) -> int:
        """Code of the last fault (``state.last_fault``, :data:`pneusid.codegen.FAULT_CODES`)."""
        return int(self._lib.chk_last_fault(self._state))

    @property
    def last_u(self) -> float:
        """The command of the last step (or of the reset)."""
        return float(self._lib.chk_last_u(self._state))


_EXCITATION_SHIM = r"""
#include <stddef.h>
#include <stdint.h>
#include "excitation.h"

size_t chk_state_size(void) { return sizeof(@P@_state); }
void chk_reset(@P@_state *s) { @P@_reset(s); }
int chk_done(const @P@_state *s) { return @P@_done(s); }
double chk_step(@P@_state *s, double y_mm, int *code) { return @P@_step(s, y_mm, code); }
unsigned long chk_n_guarded(const @P@_state *s) { return (unsigned long)s->n_guarded; }
void chk_valves(double u_pwm, uint8_t *a, uint8_t *b) { @P@_valves(u_pwm, a, b); }
"""


class CompiledExcitation:
    """A guarded-excitation header (:func:`pneusid.codegen.excitation_header`), compiled and loaded.

    The shape of :class:`pneusid.excitation.GuardedPlayer` -- ``reset()``,
    ``step(y_mm)``, ``codes``, ``done``, ``n_guarded`` -- each call going to the
    compiled ``<prefix>_reset`` / ``<prefix>_step`` / ``<prefix>_done``.

    Parameters
    ----------
    header : str
    prefix : str, keyword-only
        The prefix it was generated with (default "exc").
    folder : path-like, keyword-only, optional
        Where to build (default: a temporary folder).

    Raises
    ------
    CompilerNotFoundError
        No C compiler on this machine.
    CodegenError
        The header does not compile with :data:`pneusid.cbuild.CFLAGS`.
    """

    def __init__(self, header: str, *, prefix: str = "exc", folder=None):
        shim = _EXCITATION_SHIM.replace("@P@", prefix)
        self._lib = lib = build_library({"excitation.h": header, "check.c": shim}, "check.c", folder=folder)
        state_p, D = ctypes.c_void_p, ctypes.c_double
        lib.chk_state_size.restype = ctypes.c_size_t
        lib.chk_reset.argtypes, lib.chk_reset.restype = [state_p], None
        lib.chk_done.argtypes, lib.chk_done.restype = [state_p], ctypes.c_int
        lib.chk_step.argtypes, lib.chk_step.restype = [state_p, D, ctypes.POINTER(ctypes.c_int)], D
        lib.chk_n_guarded.argtypes, lib.chk_n_guarded.restype = [state_p], ctypes.c_ulong
        lib.chk_valves.argtypes = [D, ctypes.POINTER(ctypes.c_uint8), ctypes.POINTER(ctypes.c_uint8)]
        lib.chk_valves.restype = None
        self._state = ctypes.create_string_buffer(int(lib.chk_state_size()))
        self.reset()

    def reset(self) -> None:
        """``<prefix>_reset(s)``."""
        self._lib.chk_reset(self._state)
        self.codes: list[int] = []

    def step(self, y_mm: float) -> float:
        """``<prefix>_step(s, y_mm, &code)``: the command; the code goes to :attr:`codes`."""
        was_done = self.done
        code = ctypes.c_int(-1)
        u = float(self._lib.chk_step(self._state, float(y_mm), ctypes.byref(code)))
        if not was_done:
            self.codes.append(int(code.value))
        return u

    @property
    def done(self) -> bool:
        """``<prefix>_done(s)``."""
        return bool(self._lib.chk_done(self._state))

    @property
    def n_guarded(self) -> int:
        """``s.n_guarded``."""
        return int(self._lib.chk_n_guarded(self._state))

    def valves(self, u_pwm: float) -> tuple[int, int]:
        """``<prefix>_valves(u)``: the duties of valve A and valve B."""
        a, b = ctypes.c_uint8(), ctypes.c_uint8()
        self._lib.chk_valves(float(u_pwm), ctypes.byref(a), ctypes.byref(b))
        return int(a.value), int(b.value)


@dataclass(frozen=True)
class ScenarioCheck:
    """One closed-loop scenario of :func:`check_controller`.

    Attributes
    ----------
    name : str
    n_samples : int
    max_du_pwm : float
        Largest |u_C - u_Python| with the Python controller fed the C loop's readings.
    max_dposition_mm : float
        Largest |y_C - y_Python| between the two closed loops.
    max_abs_u_start_pwm : float
        Largest |u| of the C loop over its first 50 samples (the start-up).
    """

    name: str
    n_samples: int
    max_du_pwm: float
    max_dposition_mm: float
    max_abs_u_start_pwm: float


@dataclass(frozen=True)
class ControllerCheck:
    """The result of :func:`check_controller`.

    Attributes
    ----------
    scenarios : tuple of ScenarioCheck
    real : str
    tolerance_u_pwm, tolerance_mm : float
        What was accepted.
    step_time_s : float
        Mean wall time of one ``<prefix>_step`` on this machine, s.
    """

    scenarios: tuple
    real: str
    tolerance_u_pwm: float
    tolerance_mm: float
    step_time_s: float

    @property
    def max_du_pwm(self) -> float:
        """Largest |Δu| over every scenario."""
        return max(s.max_du_pwm for s in self.scenarios)

    @property
    def max_dposition_mm(self) -> float:
        """Largest |Δposition| over every scenario."""
        return max(s.max_dposition_mm for s in self.scenarios)

    @property
    def passed(self) -> bool:
        """Whether every difference is within the tolerances."""
        return self.max_du_pwm <= self.tolerance_u_pwm and self.max_dposition_mm <= self.tolerance_mm


def _setpoints(name: str, ts_s: float) -> tuple[float, np.ndarray]:
    if name == "step":
        return 0.0, single_step(100.0, duration_s=5.0, ts_s=ts_s)
    if name == "multi-step":
        return 0.0, multi_step(duration_s=18.0, ts_s=ts_s)
    return 100.0, single_step(0.0, duration_s=2.0, ts_s=ts_s, initial_mm=100.0)


def _time_per_step(ctl: CompiledController, y: np.ndarray, r: np.ndarray, position_mm: float) -> float:
    """Mean time of ``<prefix>_step`` in the C loop of ``chk_run``, over >= 0.2 s of calls."""
    steps, spent = 0, 0.0
    while spent < 0.2 and steps < 50_000_000:
        ctl.reset(position_mm=position_mm)
        t0 = time.perf_counter()
        ctl.run(y, r)
        spent += time.perf_counter() - t0
        steps += y.size
    return spent / steps


def check_controller(gains, *, rig=None, real: str = "double", prefix: str = "pfco",
                     load_kg: float = 0.0, orientation: str = "horizontal",
                     tolerance_u_pwm: float | None = None, tolerance_mm: float | None = None,
                     allow_unsafe: bool = False, folder=None) -> ControllerCheck:
    """Compile the header of `gains` and run it against the twin beside the Python controller.

    Parameters
    ----------
    gains : pneusid.gains.Gains or path-like
        The gains (a path is read with :func:`pneusid.gains.read_gains`).
    rig : pneusid.rig.RigParameters, path-like or None, keyword-only
        The twin (a rig file); default the shipped twin (:func:`pneusid.rig.paper_twin`).
    real, prefix : keyword-only
        As :func:`pneusid.codegen.c_header`.
    load_kg, orientation : keyword-only
        The load case the scenarios run at.
    tolerance_u_pwm, tolerance_mm : float, keyword-only, optional
        Accepted |Δu| and |Δposition|; default :data:`TOLERANCES` of `real`.
    allow_unsafe : bool, keyword-only
        As :func:`pneusid.codegen.c_header`.
    folder : path-like, keyword-only, optional
        Where to build (default: a temporary folder).

    Returns
    -------
    ControllerCheck

    Raises
    ------
    CompilerNotFoundError
        No C compiler on this machine (``pneusid codegen --check`` then skips).
    CodegenError
        The header does not compile.
    UnsafeDesignError
        An unsafe design without `allow_unsafe`.
    ParameterError
        A bad load case, floating type or tolerance.
    """
    real = v.choice(real, "real", REALS)
    v.choice(orientation, "orientation", ORIENTATIONS)
    load_kg = v.real(load_kg, "load_kg", minimum=0.0)
    tol_u, tol_mm = TOLERANCES[real]
    tol_u = tol_u if tolerance_u_pwm is None else v.real(tolerance_u_pwm, "tolerance_u_pwm", minimum=0.0)
    tol_mm = tol_mm if tolerance_mm is None else v.real(tolerance_mm, "tolerance_mm", minimum=0.0)
    g = gains if isinstance(gains, Gains) else read_gains(gains)
    if rig is None:
        params = paper_twin()
    elif isinstance(rig, RigParameters):
        params = rig
    else:
        params = read_rig(rig).parameters
    header = c_header(g, prefix=prefix, real=real, allow_unsafe=allow_unsafe)
    c_ctl = CompiledController(header, prefix=prefix, real=real, design=g.design, folder=folder)
    results, timing = [], None
    for name in SCENARIOS:
        start_mm, r = _setpoints(name, params.ts_s)
        runs = {}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SensorFaultWarning)
            for side, ctl in (("c", c_ctl), ("python", g.controller(allow_unsafe=allow_unsafe))):
                runs[side] = closed_loop(ctl, Rig(params, seed=0), r, initial_position_mm=start_mm,
                                         load_kg=load_kg, orientation=orientation, reset_at_reading=True)
            y_c = runs["c"].data["position_mm"].to_numpy()
            u_c = runs["c"].data["u_pwm"].to_numpy()
            replay = g.controller(allow_unsafe=allow_unsafe)
            replay.reset(position_mm=float(y_c[0]))
            u_py = np.array([replay.step(y, rk) for y, rk in zip(y_c.tolist(), r.tolist())])
        y_py = runs["python"].data["position_mm"].to_numpy()
        results.append(ScenarioCheck(
            name=name, n_samples=r.size, max_du_pwm=float(np.max(np.abs(u_c - u_py))),
            max_dposition_mm=float(np.max(np.abs(y_c - y_py))),
            max_abs_u_start_pwm=float(np.max(np.abs(u_c[:50]))),
        ))
        if name == "multi-step":
            timing = _time_per_step(c_ctl, y_c, r, float(y_c[0]))
    return ControllerCheck(scenarios=tuple(results), real=real, tolerance_u_pwm=tol_u,
                           tolerance_mm=tol_mm, step_time_s=float(timing))
