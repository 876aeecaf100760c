"""The IIR filter of the identification path, without importing scipy.signal.

``y = B(q)/A(q) x`` with an optional initial state is what
:func:`scipy.signal.lfilter` computes, and that is the function this module
replaces -- for one reason only: ``import scipy.signal`` costs about 0.8 s
here (it pulls in scipy.stats, scipy.interpolate and scipy.optimize), more than
half of the 1.5 s in which ``pneusid identify`` must answer on a shipped log
(the command line's start-up target). The
difference equation ``A(q) y = B(q) x`` over N samples is a banded
lower-triangular Toeplitz system with a unit diagonal; BLAS's ``dtbsv``
(from :mod:`scipy.linalg`, which identification imports anyway) solves it by
forward substitution -- the same recursion ``lfilter`` runs, summed in another
order, so the two agree to rounding (``tests/test_lfilter.py`` checks it
against scipy.signal on stable, integrating and unstable filters, with and
without an initial state). The initial and final states are scipy's: the
transposed-direct-form-II state ``zi`` of :func:`scipy.signal.lfiltic`.

Modules off the command line's identify path (OE, Hammerstein, excitation)
keep calling scipy.signal itself.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg.blas

__all__ = ["lfilter"]


def lfilter(b, a, x, zi=None):
    """Filter a 1-D signal through ``B(q)/A(q)``: :func:`scipy.signal.lfilter` for 1-D data.

    Parameters
    ----------
    b, a : array_like, 1-D
        Numerator and denominator in powers of ``q^-1``; ``a[0] != 0``.
    x : array_like, 1-D
        The input.
    zi : array_like, optional
        The initial state, length ``max(len(a), len(b)) - 1`` (scipy's
        transposed-direct-form-II state).

    Returns
    -------
    y : ndarray
        The output, ``len(x)`` samples.
    zf : ndarray
        The final state (only when `zi` is given, as scipy returns it).

    Examples
    --------
    >>> lfilter([1.0], [1.0, -0.5], [1.0, 0.0, 0.0])
    array([1.  , 0.5 , 0.25])
    >>> y, zf = lfilter([0.0, 1.0], [1.0, -1.0], [1.0, 1.0, 1.0], zi=[2.0])
    >>> y.tolist(), zf.tolist()
    ([2.0, 3.0, 4.0], [5.0])
    """
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    x = np.asarray(x, dtype=float)
    if a[0] != 1.0:
        b, a = b / a[0], a / a[0]
    m = max(a.size, b.size) - 1
    n = x.size
    a_full = np.concatenate([a, np.zeros(m + 1 - a.size)])
    b_full = np.concatenate([b, np.zeros(m + 1 - b.size)])
    rhs = np.convolve(x, b_full)[:n] if n else np.zeros(0)
    state = None
    if zi is not None:
        state = np.asarray(zi, dtype=float).reshape(-1)
        if state.size != m:
            raise ValueError(f"zi must have length {m}; got {state.size}")
        k = min(m, n)
        rhs[:k] += state[:k]
    na = a.size - 1
    if na and n:
        # BLAS band storage of the lower triangle, ab[k, j] = A[j + k, j] = a[k], built
        # Fortran-ordered (as the transpose of a C array) so the wrapper does not copy it;
        # the entries past the matrix's end are never read. dtbsv with a unit diagonal
        # is the forward substitution (dtbtrs calls it, with a copy of the right side more).
        ab = np.empty((n, na + 1))
        ab[:] = a
        y = scipy.linalg.blas.dtbsv(na, ab.T, rhs, lower=1, diag=1, overwrite_x=1)
    else:
        y = rhs
    if state is None:
        return y
    # zf[i] = zi[i + n] + sum_{k > i, n + i - k >= 0} (b_k x[n + i - k] - a_k y[n + i - k])
    zf = np.zeros(m)
    for i in range(m):  # the m entries of the state
        if i + n < m:
            zf[i] = state[i + n]
        for k in range(i + 1, m + 1):
            j = n + i - k
            if j >= 0:
                zf[i] += b_full[k] * x[j] - a_full[k] * y[j]
    return y, zf
