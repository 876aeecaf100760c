"""Linear least squares for the ARX regression, by a blocked Householder QR.

The estimate is the least-squares solution of the linear regression
``y(t) = phi(t)^T theta + e(t)`` over the samples ``t = n0 .. N-1`` for which every
regressor is inside the record (``n0 = max(na, nk + nb - 1)``), the same rows
MATLAB and sysidentpy use. The solver is a Householder QR factorisation of the
augmented matrix ``[Phi | y]``, computed block by block (tall-skinny QR) so that
a million-sample record is factored within cache; the normal equations are
never formed, so a near-integrating rig's ill-conditioned regression loses no
accuracy to squaring its condition number.

Only :func:`regressor_matrix` is this module's API (``__all__``); the other names
without a leading underscore are shared by the ARX estimator, the order search
and the Hammerstein model.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from pneusid.errors import IdentificationError

__all__ = ["regressor_matrix"]


def first_row(na: int, nb: int, nk: int) -> int:
    """n0 = max(na, nk + nb - 1): the first sample whose regressors are all inside the record."""
    return max(na, nk + nb - 1)


def regressor_matrix(u: np.ndarray, y: np.ndarray, na: int, nb: int, nk: int) -> np.ndarray:
    """The ARX regression matrix ``Phi`` (MATLAB/Ljung eq. (4.11)).

    Row ``t - n0`` is ``phi(t) = [-y(t-1) .. -y(t-na), u(t-nk) .. u(t-nk-nb+1)]``
    for ``t = n0 .. N-1``, ``n0 = max(na, nk + nb - 1)``. Built one lag (column)
    at a time; no loop over samples.

    Parameters
    ----------
    u, y : ndarray, shape (N,)
    na, nb, nk : int

    Returns
    -------
    ndarray, shape (N - n0, na + nb)

    Examples
    --------
    >>> regressor_matrix(np.arange(4.0), np.arange(10.0, 14.0), 1, 1, 1)
    array([[-10.,   0.],
           [-11.,   1.],
           [-12.,   2.]])
    """
    cols, signs, _ = regression_view(u, y, na, nb, nk)
    return np.column_stack([c * s for c, s in zip(cols, signs)]) if cols else np.empty((0, 0))


def r_factor(m: np.ndarray) -> np.ndarray:
    """Upper-triangular R (min(rows, cols) x cols) of the Householder QR of `m`
    (LAPACK geqrf; `m` is overwritten). scipy.linalg.qr(mode="r") would return
    an (rows x cols) R, i.e. a copy of the whole tall matrix."""
    geqrf = scipy.linalg.get_lapack_funcs("geqrf", (m,))
    qr, _, _, info = geqrf(m, overwrite_a=True)
    if info != 0:  # pragma: no cover - LAPACK argument error
        raise RuntimeError(f"LAPACK geqrf failed (info={info})")
    return np.triu(qr[: min(m.shape)])


# Rows per block of the tall-skinny QR: a block of [Phi | y] (<= 11 columns of
# float64) stays within the CPU's L2 cache, which the one-shot geqrf of a
# million-row matrix does not.
TSQR_BLOCK_ROWS = 32768


def r_factor_blocked(cols, signs, target, *, block_rows: int = TSQR_BLOCK_ROWS) -> np.ndarray:
    """R of the Householder QR of [Phi | y], by blocks (tall-skinny QR).

    Each block of rows is factored on its own and the stacked R factors are
    factored once more: R is the same as the one-shot QR's up to the signs of
    its rows (Demmel, Grigori, Hoemmen & Langou, "Communication-optimal parallel
    and sequential QR and LU factorizations", SIAM J. Sci. Comput. 34, 2012),
    with the same backward stability. Phi is never formed whole: each block is
    assembled from the lagged column views, so memory stays at one block. The
    loop runs over blocks (about N / 32768 of them), not over samples.
    """
    n, d = target.shape[0], len(cols)
    factors = []
    for start in range(0, n, block_rows):
        stop = min(start + block_rows, n)
        block = np.empty((stop - start, d + 1), order="F")
        for i in range(d):
            np.multiply(cols[i][start:stop], signs[i], out=block[:, i])
        block[:, d] = target[start:stop]
        factors.append(r_factor(block))
    if len(factors) == 1:
        return factors[0]
    return r_factor(np.asfortranarray(np.vstack(factors)))


def regression_view(u, y, na, nb, nk, *, n0=None, intercept=False):
    """Column views of [Phi | y] over the regression rows t = n0..N-1 (no copy).

    ``n0`` defaults to ``max(na, nk + nb - 1)``; `intercept` appends a column of ones.
    """
    n = y.shape[0]
    if n0 is None:
        n0 = first_row(na, nb, nk)
    cols = [y[n0 - i : n - i] for i in range(1, na + 1)]
    cols += [u[n0 - nk - j : n - nk - j] for j in range(nb)]
    signs = [-1.0] * na + [1.0] * nb
    if intercept:
        cols.append(np.broadcast_to(1.0, (n - n0,)))
        signs.append(1.0)
    return cols, np.asarray(signs), y[n0:]


def _rank_error(name, orders, rcond, tol):
    return IdentificationError(
        f"{name}: regression matrix for {orders} is rank-deficient (reciprocal "
        f"condition number {rcond:.1e} < {tol:.1e}): the input u is not persistently "
        "exciting for this order, or the order is too high for the data"
    )


def solve_regression(u, y, na, nb, nk, name, orders, *, n0=None, intercept=False):
    """Least squares for theta by QR; returns (theta, R11 with R11^T R11 = Phi^T Phi,
    the condition number of the column-scaled Phi)."""
    cols, signs, target = regression_view(u, y, na, nb, nk, n0=n0, intercept=intercept)
    d = len(cols)
    tol = max(target.shape[0], d) * np.finfo(float).eps
    r = r_factor_blocked(cols, signs, target)
    r11 = r[:d, :d]
    # Rank check on the column-equilibrated R: scaling-free (u in PWM counts, y in mm).
    col = np.linalg.norm(r11, axis=0)
    if np.any(col == 0.0):
        raise IdentificationError(
            f"{name}: regression matrix for {orders} has an all-zero column: "
            "the input is not persistently exciting"
        )
    sv = np.linalg.svd(r11 / col, compute_uv=False)
    rcond = sv[-1] / sv[0]
    if rcond < tol:
        raise _rank_error(name, orders, rcond, tol)
    theta = scipy.linalg.solve_triangular(r11, r[:d, d])
    return theta, r11, float(1.0 / rcond)


def increments(y: np.ndarray) -> np.ndarray:
    """w(t) = y(t) - y(t-1), with w(0) = 0 (never a regression row: n0 >= 1)."""
    w = np.empty_like(y)
    w[0] = 0.0
    np.subtract(y[1:], y[:-1], out=w[1:])
    return w
