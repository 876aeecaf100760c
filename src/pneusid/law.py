"""The PFC-O law of one sample, written once.

Osman et al. (2015), eqs. (12)-(13), with the command saturated and the
saturated value fed to the observer (the command the valves receive):

    v(k)     = beta r(k) - K x̂(k)                              (eq. 12)
    u(k)     = sat(v(k)) = min(max(v(k), -u_limit), u_limit)
    x̂(k+1)  = (A x̂(k) + B u(k)) + Kob (y(k) - C x̂(k))         (eq. 13)

and, when the sample is a sensor fault (see :mod:`pneusid.controllers`),
u(k) = 0 (both valves shut) and x̂(k+1) = A x̂(k): the estimate is predicted
without the bad measurement, with the command actually applied.

Who follows this definition:

- the runtime controllers (:class:`pneusid.controllers.PFCOController`, and
  :class:`~pneusid.controllers.PFCController` for its internal model) call
  these functions on one design, with Python floats;
- the batch kernel :func:`pneusid.simulate.pfco_batch` calls
  :func:`unsaturated_command` and :func:`saturate` on arrays of designs (a
  state of shape (n, m): the same function, one row per state, m designs per
  row) and gets the observer from the same equation, see its comment;
- the C generator (:mod:`pneusid.codegen`, template
  ``templates/pfco_gains.h.j2``) writes these operations in this order.

Every sum is written left to right, ``((a0 x0 + a1 x1) + a2 x2) + ...``, and
nothing is fused: Python floats, NumPy's element-wise ufuncs and C compiled
with ``-ffp-contract=off`` then give the same IEEE-754 result, so the C header
reproduces the Python controller bit for bit (``tests/test_codegen.py``).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

__all__ = ["dot", "unsaturated_command", "saturate", "advance", "observe", "predict"]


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
    return u_limit if v > u_limit else (-u_limit if v < -u_limit else v)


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


def predict(A: Sequence, xhat: Sequence) -> list:
    """``x̂(k+1) = A x̂``: the fault branch (no measurement, command 0).

    Examples
    --------
    >>> predict([[0.5, 1.0], [0.0, 0.2]], [1.0, 2.0])
    [2.5, 0.4]
    """
    return [dot(A[i], xhat) for i in range(len(A))]
