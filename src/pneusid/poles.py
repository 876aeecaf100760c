"""Pole lists, as every module of the package orders and returns them.

The closed-loop poles of the PFC law (eq. 16 of Osman et al. 2015), the observer
poles and the design gate's loop poles are all sorted by decreasing modulus and
returned read-only, of real dtype when every pole is real. The design
(:mod:`pneusid.pfc`), the observer (:mod:`pneusid.observer`), the margins
(:mod:`pneusid.robustness`) and the gate (:mod:`pneusid.gate`) share these
helpers from here, below all of them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["by_decreasing_modulus", "real_if_real", "closed_loop_poles"]


def by_decreasing_modulus(p: np.ndarray) -> np.ndarray:
    """Eigenvalues sorted by decreasing modulus (ties: increasing imaginary part)
    along the last axis, as every pole list of the package is.

    Parameters
    ----------
    p : ndarray of complex, shape (..., n)

    Returns
    -------
    ndarray, the shape of `p`

    Examples
    --------
    >>> by_decreasing_modulus(np.array([0.1, -0.9, 0.5j, 0.3])).tolist()
    [(-0.9+0j), 0.5j, (0.3+0j), (0.1+0j)]
    """
    order = np.lexsort((np.imag(p), -np.abs(p)), axis=-1)
    return np.take_along_axis(p, order, axis=-1)


def real_if_real(p: np.ndarray) -> np.ndarray:
    """A read-only copy of the pole array `p`, of real dtype when every pole is real.

    Parameters
    ----------
    p : ndarray of complex

    Returns
    -------
    ndarray of float or complex, the shape of `p`, not writeable

    Examples
    --------
    >>> real_if_real(np.array([0.5 + 0j, 0.25])).dtype, real_if_real(np.array([0.5j])).dtype
    (dtype('float64'), dtype('complex128'))
    """
    out = np.array(p.real, dtype=float) if np.all(np.imag(p) == 0) else np.array(p, dtype=complex)
    out.setflags(write=False)
    return out


def closed_loop_poles(A, B, K) -> np.ndarray:
    """eig(A - B K) (eq. 16) of one gain (n,) or many (m, n), by decreasing modulus.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,)
    K : array_like, shape (n,) or (m, n)

    Returns
    -------
    ndarray of complex, shape (n,) or (m, n)

    Examples
    --------
    >>> closed_loop_poles([[0.5]], [0.5], [[-0.6], [0.0]]).real.tolist()
    [[0.8], [0.5]]
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1)
    K = np.asarray(K, dtype=float)
    p = np.linalg.eigvals(A - B[:, None] * K[..., None, :])
    return by_decreasing_modulus(p.astype(complex))
