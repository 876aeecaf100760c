"""The PFC-O law of one sample, written once.

Osman et al. (2015), eqs. (12)-(13), with the command saturated and the
saturated value fed to the observer (the command the valves receive):

    v(k)     = beta r(k) - K x̂(k)                              (eq. 12)
    u(k)     = sat(v(k)) = min(max(v(k), -u_limit), u_limit)
    x̂(k+1)  = (A x̂(k) + B u(k)) + Kob (y(k) - C x̂(k))         (eq. 13)

and, when the sample is a sensor fault (see :mod:`pneusid.controllers`),
u(k) = 0 (both valves shut) and x̂(k+1) = A x̂(k): the estimate is predicted
without the bad measurement, with the command actually applied.

Offset-free PFC-O
-----------------
A load, a leak or friction that the model does not know leaves the loop with
a steady-state error (the paper's 1.49 % at 10 kg vertical). The standard
offset-free construction (Pannocchia & Rawlings 2003; Maeder, Borrelli &
Morari 2009) augments the model with a constant *input* disturbance d,

    x(k+1) = A x(k) + B (u(k) + d(k)),   d(k+1) = d(k),   y = C x

(:func:`augment`), and estimates (x, d) with one observer on the augmented
pair. The pair is observable when (A, C) is and the model has no zero at
z = 1 (rank [[A - I, B], [C, 0]] = n + 1, Maeder et al. 2009, Prop. 1), which
:func:`pneusid.observer.design_disturbance_observer` checks. The PFC law then
acts on the disturbance-corrected prediction: with d̂ held over the horizon
as the input is (eqs. 4-6), y(k+n) = C A^n x̂ + H_n (u + d̂), and the
coincidence condition y(k+n1) = w(k+n1) of eqs. (7)-(9) gives

    H_n1 (u + d̂) = (1 - λ^n1) r - (C A^n1 - λ^n1 C) x̂
    u = -K x̂ + β r - d̂ = -[K, 1] [x̂; d̂] + β r,

the same K and β as eq. (12), and the gain 1 on d̂. So the law of eq. (12)-(13)
runs unchanged on the augmented state ẑ = [x̂; d̂] with A_a, B_a, C_a, K_a =
[K, 1] and the augmented observer gain (:func:`matrices`, the one place that
says so): the runtime controller, the batch kernel and the C header need no
other arithmetic. At rest the observer makes the model's prediction match the
measured position, so d̂ settles at the input the plant needs to hold it, and
the command removes it: no steady-state error for a constant input
disturbance.

While the command saturates, d̂ is held (d̂(k+1) = d̂(k), the other states
updated as usual): the model's constant offset at the input does not describe
a fully open valve, whose shortfall is a gain (the slow climb at 10 kg
vertical), and integrating that shortfall winds the estimate up -- the
conditional integration of the PI's anti-windup (:class:`pneusid.controllers.
PIController`).

Two options act on the command after the law (both off by default):

- **Input compensation** (:func:`input_inverse`, :func:`input_map`): a model
  identified about an operating point u0 with a static input map f
  (a Hammerstein model, :class:`pneusid.model.InputNonlinearity`:
  a deadband and a gain per direction) relates v = f(u - u0) to y. The law
  computes the v it wants for the linear block, the valves get
  u = sat(u0 + f⁻¹(v)), and the observer is fed the linear block's input the
  saturated command gives, f(u - u0).
- **The hold band** (:func:`hold`): within ``band_mm`` of the setpoint,
  |r - y| < band_mm, the valves are shut (u = 0), and the observer is fed that
  0. A rod that stuck there (static friction) stays: without the band an
  integrating law keeps adding force until the rod breaks away and slips past
  the setpoint (stick-slip hunting). The band is the positioning tolerance; 0
  switches it off.

Per sample, without a fault: v = β r - K_a ẑ; u = sat(u0 + f⁻¹(v)) (or
sat(v)); saturated = (u != that); u = 0 in the band; ẑ ← observe(A_a, B_a,
C_a, Kob, ẑ, f(u - u0) (or u), y); d̂ held if saturated.

Who follows this definition:

- the runtime controllers (:class:`pneusid.controllers.PFCOController`, and
  :class:`~pneusid.controllers.PFCController` for its internal model) call
  these functions on one design, with Python floats;
- the batch kernels -- :func:`pneusid.montecarlo.closed_loop_batch` on the
  batched twin, and :func:`pneusid.simulate.pfco_batch` on the linear model
  for the tuning grid -- call them on arrays of designs (a state of shape
  (n, m): the same function, one row per state, m designs per row);
- the C generator (:mod:`pneusid.codegen`, template
  ``templates/pfco_gains.h.j2``) writes these operations in this order.

Every sum is written left to right, ``((a0 x0 + a1 x1) + a2 x2) + ...``, and
nothing is fused: Python floats, NumPy's element-wise ufuncs and C compiled
with ``-ffp-contract=off`` then give the same IEEE-754 result, so the C header
reproduces the Python controller bit for bit (``tests/test_codegen.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from pneusid import _validate as v

__all__ = ["MAX_HOLD_BAND_MM", "dot", "unsaturated_command", "saturate", "saturate_value", "saturated_loop",
           "advance", "observe", "predict", "augment",
           "LawMatrices", "matrices", "closed_loop_matrices", "input_map", "input_inverse", "hold",
           "start_gains", "start_state", "clamp", "restart_input"]


def dot(row: Sequence, x: Sequence) -> Any:
    """``sum_j row[j] x[j]``, left to right, unfused.

    `row` and `x` are indexed along their first axis, so ``x`` may be a
    state vector (n,) -- the result is a float -- or states of many designs
    (n, m) with `row` (n,) or (n, m) -- the result has shape (m,).

    Examples
    --------
    >>> dot([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    32.0
    >>> dot([1.0, 2.0], np.array([[1.0, 10.0], [2.0, 20.0]])).tolist()
    [5.0, 50.0]
    """
    acc = row[0] * x[0]
    for j in range(1, len(row)):
        acc = acc + row[j] * x[j]
    return acc


def unsaturated_command(K: Sequence, beta: Any, xhat: Sequence, r: Any) -> Any:
    """``v = beta r - K x̂`` (eq. 12), before the saturation.

    Examples
    --------
    >>> unsaturated_command([-0.6], 0.4, [0.0], 10.0)
    4.0
    """
    return beta * r - dot(K, xhat)


def saturate(v: Any, u_limit: float, *, out: np.ndarray | None = None) -> Any:
    """The command the valves receive: `v` clipped to [-u_limit, u_limit].

    A float stays a float; an array is clipped element-wise (the same values),
    into `out` if given.

    Examples
    --------
    >>> saturate(300.0, 255.0), saturate(-300.0, 255.0), saturate(12.5, 255.0)
    (255.0, -255.0, 12.5)
    """
    if isinstance(v, np.ndarray):
        return np.clip(v, -u_limit, u_limit, out=out)
    return saturate_value(v, u_limit)


def saturate_value(v: float, u_limit: float) -> float:
    """One command clipped to [-u_limit, u_limit]: :func:`saturate` of a float, in a form
    numba compiles too (the batch kernel :func:`saturated_loop`).

    Examples
    --------
    >>> saturate_value(300.0, 255.0), saturate_value(-300.0, 255.0), saturate_value(12.5, 255.0)
    (255.0, -255.0, 12.5)
    """
    return u_limit if v > u_limit else (-u_limit if v < -u_limit else v)


def clamp(r: Any, lo: float, hi: float) -> Any:
    """The setpoint `r` clamped into [lo, hi] (the stroke less a margin): exact, as C's
    ``r < lo ? lo : (r > hi ? hi : r)``; an array element-wise.

    Examples
    --------
    >>> clamp(300.0, 5.0, 195.0), clamp(-100.0, 5.0, 195.0), clamp(100.0, 5.0, 195.0)
    (195.0, 5.0, 100.0)
    """
    if any(isinstance(a, np.ndarray) for a in (r, lo, hi)):
        return np.where(r < lo, lo, np.where(r > hi, hi, r))
    return lo if r < lo else (hi if r > hi else r)


def restart_input(xhat: Sequence, disturbance: Any, u_limit: Any, v_safe: Any) -> Any:
    """The held input the estimate restarts with after a sensor fault (:func:`start_state`).

    After a fault the estimate restarts at rest at the first good reading, as if
    the last N readings had been that one with this input held. With a
    disturbance observer it is -d̂ (clipped to ±u_limit): the restarted d̂ is then
    d̂ as it stood before the fault (the prediction during a fault keeps it),
    the load it had learnt, and the rod at rest under u + d = 0 -- the valves
    were shut. Without one it is `v_safe`, the linear block's input of the safe
    command 0 that the valves held during the fault. Columns of many
    controllers at once when `xhat` is (N, m).

    Examples
    --------
    >>> restart_input([1.0, 2.0, -18.5], True, 255.0, 0.0), restart_input([1.0, 2.0], False, 255.0, 0.0)
    (18.5, 0.0)
    >>> restart_input([0.0, 1211.0], True, 255.0, 0.0)
    -255.0
    """
    held = saturate(-xhat[-1], u_limit) if not isinstance(u_limit, np.ndarray) else np.clip(-xhat[-1], -u_limit, u_limit)
    if isinstance(disturbance, np.ndarray):
        return np.where(disturbance, held, v_safe)
    return held if disturbance else v_safe


def advance(A: Sequence, B: Sequence, x: Sequence, u: Any) -> list:
    """``A x + B u`` (eq. 2), row by row: the model's next state.

    Examples
    --------
    >>> advance([[0.5]], [0.5], [2.0], 4.0)
    [3.0]
    """
    return [dot(A[i], x) + B[i] * u for i in range(len(B))]


def observe(A: Sequence, B: Sequence, C: Sequence, Kob: Sequence, xhat: Sequence, u: Any, y: Any) -> list:
    """``x̂(k+1) = (A x̂ + B u) + Kob (y - C x̂)`` (eq. 13), `u` the saturated command.

    Examples
    --------
    >>> observe([[0.5]], [0.5], [1.0], [0.5], [0.0], 4.0, 0.0)
    [2.0]
    """
    e = y - dot(C, xhat)
    return [dot(A[i], xhat) + B[i] * u + Kob[i] * e for i in range(len(B))]


def saturated_loop(A, B, C, K, beta, r, u_limit, x0, error, y_out, u_out) -> None:
    """Saturated PFC-O closed loops of many designs on one linear model, sample by sample.

    The kernel of :func:`pneusid.simulate.pfco_batch`, which compiles it with numba
    (every function it calls is in this module, so its disk cache follows their
    source); it runs as plain Python too, to the same bits. Per design i and sample k::

        y(k) = dot(C, x),  u(k) = saturate_value(unsaturated_command(K_i, beta_i, x̂, r(k)), u_limit),
        x ← A x + B u(k)   (row by row, as :func:`advance`)

    with the estimate x̂ = x - e(k): plant and observer share (A, B), so the
    estimation error e = x - x̂ obeys e(k+1) = (A - Kob C) e(k) whatever u is
    (eq. 14) and the observer of eq. (13) needs no state of its own; e(k) is
    ``error[k, :, i]`` for the first ``error.shape[0]`` samples and 0 after (an
    empty `error`: a start at rest, x̂ = x).

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B, C : ndarray, shape (n,)
    K : ndarray, shape (m, n)
    beta : ndarray, shape (m,)
    r : ndarray, shape (N,)
        Setpoint.
    u_limit : float
    x0 : ndarray, shape (m, n)
        Initial plant states.
    error : ndarray, shape (N_e, n, m)
        Estimation errors x - x̂ of the first N_e samples.
    y_out, u_out : ndarray, shape (m, N)
        Filled with the output and the saturated command.

    Examples
    --------
    >>> y, u = np.empty((1, 3)), np.empty((1, 3))
    >>> saturated_loop(np.array([[0.5]]), np.array([0.5]), np.array([1.0]), np.array([[0.6]]),
    ...                np.array([0.4]), np.ones(3), 10.0, np.zeros((1, 1)), np.zeros((0, 1, 1)), y, u)
    >>> y.round(12).tolist(), u.round(12).tolist()
    ([[0.0, 0.2, 0.24]], [[0.4, 0.28, 0.256]])
    """
    m, N = u_out.shape
    n = B.shape[0]
    x, nxt, xhat = np.empty(n), np.empty(n), np.empty(n)
    for i in range(m):
        K_i, beta_i = K[i], beta[i]
        for j in range(n):
            x[j] = x0[i, j]
        for k in range(N):
            for j in range(n):
                xhat[j] = x[j] - error[k, j, i] if k < error.shape[0] else x[j]
            u = saturate_value(unsaturated_command(K_i, beta_i, xhat, r[k]), u_limit)
            y_out[i, k] = dot(C, x)
            u_out[i, k] = u
            for a in range(n):
                nxt[a] = dot(A[a], x) + B[a] * u
            x, nxt = nxt, x


def predict(A: Sequence, xhat: Sequence) -> list:
    """``x̂(k+1) = A x̂``: the fault branch (no measurement, command 0).

    Examples
    --------
    >>> predict([[0.5, 1.0], [0.0, 0.2]], [1.0, 2.0])
    [2.5, 0.4]
    """
    return [dot(A[i], xhat) for i in range(len(A))]


# ------------------------------------------------------------------ start-up
def start_gains(A, B, C) -> tuple[np.ndarray, np.ndarray]:
    """The estimate a controller starts from, given the reading and the command now.

    ``x̂(0) = g_y y + g_u u`` (:func:`start_state`) is the state of the
    realisation (A, B, C) whose last N outputs were all `y` while the command
    was held at `u` (N the number of states): the past window
    ``y(i) = C A^i z + sum_{j<i} C A^j B u``, i = 0..N-1, solved for its first
    state z by the observability matrix O, then carried N - 1 samples forward,

        g_y = A^(N-1) O^-1 1,    g_u = -A^(N-1) O^-1 t + sum_{j<N-1} A^j B,
        t_i = sum_{j<i} C A^j B,

    so that C x̂(0) = y: the observer's first output error is zero and the
    first command is the law's own for a rod at rest at `y` -- 0 on a model
    with an integrator, and with a disturbance observer (the augmented
    realisation of :func:`matrices`, whose d̂ then starts at -u) the command
    `u` itself: no start-up burst. A solve, once per design (NumPy's LAPACK);
    the per-sample arithmetic is :func:`start_state`.

    Parameters
    ----------
    A : array_like, shape (N, N)
    B, C : array_like, shape (N,)
        An observable realisation (every observer design checks it is).

    Returns
    -------
    g_y, g_u : ndarray, shape (N,)

    Examples
    --------
    >>> g_y, g_u = start_gains([[1.0, 0.5], [0.0, 0.5]], [0.0, 1.0], [1.0, 0.0])
    >>> g_y.tolist(), g_u.round(12).tolist()
    ([1.0, 0.0], [0.0, 1.0])
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1)
    C = np.asarray(C, dtype=float).reshape(-1)
    n = B.size
    powers = [np.eye(n)]
    for _ in range(n - 1):
        powers.append(powers[-1] @ A)
    O = np.array([C @ P for P in powers])
    markov = np.array([C @ P @ B for P in powers])
    t = np.concatenate(([0.0], np.cumsum(markov)[:-1]))
    forward = powers[-1]
    g_y = forward @ np.linalg.solve(O, np.ones(n))
    g_u = -forward @ np.linalg.solve(O, t) + sum((P @ B for P in powers[:-1]), np.zeros(n))
    return g_y, g_u


def start_state(g_y: Sequence, g_u: Sequence, y: Any, u: Any) -> list:
    """``x̂(0) = g_y y + g_u u`` (:func:`start_gains`), term by term, as the C reset writes it.

    Examples
    --------
    >>> start_state([1.0, 0.5], [0.0, -1.0], 100.0, 3.0)
    [100.0, 47.0]
    """
    return [g_y[i] * y + g_u[i] * u for i in range(len(g_y))]


# ------------------------------------------------------------------ offset-free
def augment(A, B, C) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model with a constant input disturbance: x⁺ = A x + B (u + d), d⁺ = d, y = C x.

    The one definition of the disturbance model (module docstring).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B, C : array_like, shape (n,)

    Returns
    -------
    A_a : ndarray, shape (n + 1, n + 1)
        ``[[A, B], [0, 1]]``.
    B_a : ndarray, shape (n + 1,)
        ``[B; 0]``.
    C_a : ndarray, shape (n + 1,)
        ``[C, 0]``.

    Examples
    --------
    >>> Aa, Ba, Ca = augment([[0.5]], [0.5], [1.0])
    >>> Aa.tolist(), Ba.tolist(), Ca.tolist()
    ([[0.5, 0.5], [0.0, 1.0]], [0.5, 0.0], [1.0, 0.0])
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1)
    C = np.asarray(C, dtype=float).reshape(-1)
    n = B.size
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = A
    Aa[:n, n] = B
    Aa[n, n] = 1.0
    return Aa, np.append(B, 0.0), np.append(C, 0.0)


@dataclass(frozen=True, eq=False)
class LawMatrices:
    """What the per-sample law runs on: the (augmented) realisation, K, β and Kob.

    Attributes
    ----------
    A : ndarray, shape (N, N)
    B, C, K, Kob : ndarray, shape (N,)
    beta : float
    disturbance : bool
        Whether the last state is the input-disturbance estimate d̂
        (N = n + 1, K = [K, 1]); else N = n, the design's own realisation.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    beta: float
    Kob: np.ndarray
    disturbance: bool

    @property
    def n_states(self) -> int:
        """N, the length of the state the law estimates."""
        return self.B.size


def matrices(design, observer) -> LawMatrices:
    """The matrices the per-sample law of a PFC-O design runs on.

    Without a disturbance observer these are the design's A, B, C, K, β and
    the observer's Kob. With one (``observer.disturbance``), the augmented
    realisation of :func:`augment` with K_a = [K, 1] (u = -K x̂ + β r - d̂,
    module docstring) and the observer's n + 1 gains.

    Parameters
    ----------
    design : pneusid.pfc.PfcDesign
    observer : pneusid.observer.ObserverDesign

    Returns
    -------
    LawMatrices

    Examples
    --------
    >>> import control
    >>> from pneusid.pfc import design_pfc
    >>> from pneusid.observer import design_disturbance_observer
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> m = matrices(d, design_disturbance_observer(d.A, d.B, d.C, [0.1], 0.9))
    >>> m.n_states, m.K.round(9).tolist(), m.disturbance
    (2, [-0.6, 1.0], True)
    """
    if getattr(observer, "disturbance", False):
        A, B, C = augment(design.A, design.B, design.C)
        K = np.append(np.asarray(design.K, dtype=float), 1.0)
        disturbance = True
    else:
        A, B, C, K = design.A, design.B, design.C, design.K
        disturbance = False
    return LawMatrices(A=v.readonly(A), B=v.readonly(B), C=v.readonly(C), K=v.readonly(K),
                       beta=float(design.beta), Kob=v.readonly(observer.Kob), disturbance=disturbance)


def closed_loop_matrices(design, observer=None):
    """Unsaturated closed loop on the exact model, from r (mm) to y (mm).

    Without `observer`: x(k+1) = (A - B K) x + B beta r, y = C x (PFC).
    With `observer`: the augmented state [x; x̂] of plant and observer (PFC-O),

        [x; x̂](k+1) = [[A, -B K], [Kob C, A - B K - Kob C]] [x; x̂] + [B; B] beta r.

    With a disturbance observer the estimate is ẑ = [x̂; d̂] (n + 1 states) and
    the law's matrices are those of :func:`matrices` (A_a, B_a,
    C_a, K_a = [K, 1]); the plant keeps its n states:

        [x; ẑ](k+1) = [[A, -B K_a], [Kob C, A_a - B_a K_a - Kob C_a]] [x; ẑ] + [B; B_a] beta r,

    whose eigenvalues are eig(A - B K) and eig(A_a - Kob C_a) (separation).

    Useful for batched linear analysis (the saturated loop is in
    :mod:`pneusid.tuning`).

    Returns
    -------
    Acl : ndarray, shape (n, n), (2n, 2n) or (2n + 1, 2n + 1)
    Bcl : ndarray, shape (n,), (2n,) or (2n + 1,)
    Ccl : ndarray, likewise

    Examples
    --------
    >>> import control, numpy as np
    >>> from pneusid.pfc import design_pfc
    >>> d = design_pfc(control.tf([0, 0.5], [1, -0.5], 0.01), lam=0.8, n1=1)
    >>> Acl, Bcl, Ccl = closed_loop_matrices(d)
    >>> np.round(Acl, 9), np.round(Bcl, 9), Ccl
    (array([[0.8]]), array([0.2]), array([1.]))
    """
    A = np.asarray(design.A, dtype=float)
    B = np.asarray(design.B, dtype=float).reshape(-1)
    C = np.asarray(design.C, dtype=float).reshape(-1)
    K = np.asarray(design.K, dtype=float).reshape(-1)
    if observer is None:
        return A - np.outer(B, K), B * design.beta, C.copy()
    m = matrices(design, observer)
    L = np.asarray(m.Kob, dtype=float).reshape(-1)
    Acl = np.block([[A, -np.outer(B, m.K)], [np.outer(L, C), m.A - np.outer(m.B, m.K) - np.outer(L, m.C)]])
    return Acl, np.concatenate([B, m.B]) * design.beta, np.concatenate([C, np.zeros_like(m.C)])


# ------------------------------------------------------------- after the law
def input_map(u: Any, u0: Any, deadband_positive: Any, deadband_negative: Any, gain_positive: Any,
              gain_negative: Any) -> Any:
    """``v = f(u - u0)``: the static input map of a Hammerstein model (deadband, gain per direction).

    ::

        v = gain_positive (du - deadband_positive)    du >  deadband_positive
        v = gain_negative (du + deadband_negative)    du < -deadband_negative
        v = 0                                         otherwise,    du = u - u0

    Floats give a float; arrays (or float parameters with an array `u`) are
    mapped element-wise with the same operations. The one definition:
    :class:`pneusid.model.InputNonlinearity` calls it.

    Examples
    --------
    >>> input_map(255.0, 0.0, 10.0, 5.0, 1.0, 1.2), input_map(-3.0, 0.0, 10.0, 5.0, 1.0, 1.2)
    (245.0, 0.0)
    >>> input_map(np.array([-255.0, 8.0]), 0.0, 10.0, 5.0, 1.0, 1.2).tolist()
    [-300.0, 0.0]
    """
    du = u - u0
    if isinstance(du, np.ndarray):
        return np.where(du > deadband_positive, gain_positive * (du - deadband_positive),
                        np.where(du < -deadband_negative, gain_negative * (du + deadband_negative), 0.0))
    if du > deadband_positive:
        return gain_positive * (du - deadband_positive)
    if du < -deadband_negative:
        return gain_negative * (du + deadband_negative)
    return 0.0


def input_inverse(v: Any, u0: Any, deadband_positive: Any, deadband_negative: Any, gain_positive: Any,
                  gain_negative: Any) -> Any:
    """``u = u0 + f⁻¹(v)``: the command of least magnitude about u0 whose input map gives `v`.

    ``f⁻¹(v) = deadband_positive + v / gain_positive`` for v > 0,
    ``-deadband_negative + v / gain_negative`` for v < 0, 0 for v = 0;
    floats or arrays, as :func:`input_map`.

    Examples
    --------
    >>> input_inverse(245.0, 0.0, 10.0, 5.0, 1.0, 1.2), input_inverse(-300.0, 0.0, 10.0, 5.0, 1.0, 1.2)
    (255.0, -255.0)
    >>> input_inverse(0.0, 2.0, 10.0, 5.0, 1.0, 1.2)
    2.0
    """
    if isinstance(v, np.ndarray):
        return u0 + np.where(v > 0.0, deadband_positive + v / gain_positive,
                             np.where(v < 0.0, -deadband_negative + v / gain_negative, 0.0))
    if v > 0.0:
        return u0 + (deadband_positive + v / gain_positive)
    if v < 0.0:
        return u0 + (-deadband_negative + v / gain_negative)
    return u0 + 0.0


#: Widest hold band, mm: the ±2 % settling band of the paper's 100 mm step. A
#: wider band shuts the valves where the step is not yet settled (and one as
#: wide as the step never lets them open): it is a positioning tolerance, not a
#: way to stop the rod short of its setpoint.
MAX_HOLD_BAND_MM = 2.0


def hold(u: Any, y: Any, r: Any, band_mm: Any) -> Any:
    """The command with the valves shut (0) where the rod is within the hold band, |r - y| < band_mm.

    Floats or arrays (element-wise); a band of 0 never holds.

    Examples
    --------
    >>> hold(12.0, 99.97, 100.0, 0.05), hold(12.0, 99.9, 100.0, 0.05), hold(12.0, 100.0, 100.0, 0.0)
    (0.0, 12.0, 12.0)
    """
    inside = abs(r - y) < band_mm
    if isinstance(inside, np.ndarray):
        return np.where(inside, 0.0, u)
    return 0.0 if inside else u
