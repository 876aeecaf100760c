"""Benchmark pneusid.identify against sysidentpy (run as a plain script).

1. ARX(3,3,1) on 1,000,000 samples: pneusid.identify.arx (the estimate, by
   blocked Householder QR; and the estimate plus every figure:
   free-run fit with estimated initial state, 1-step fit, criteria, residual
   tests), vs sysidentpy FROLS (degree-1 polynomial, least squares, all lags
   forced in; its fit computes no figures) on the same data, same process.
2. The order grid na, nb in 1..10, nk in 1..5 (500 structures) on 10,000 samples
   with arxstruc (target < 1 s).

    .venv/bin/python benchmarks/bench_identify.py
"""

from __future__ import annotations

import os

# One BLAS thread for both libraries: on this shared 2-core machine OpenBLAS's
# thread pool makes small products (the 24-column Gram of the grid) stall
# erratically. Override by setting the variable before running.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402

from pneusid.identify import arx, arxstruc, selstruc  # noqa: E402

A = np.array([1.0, -1.5, 0.7, -0.1])
B = np.array([0.0, 1.0, 0.5, -0.3])


def _data(n, seed):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = scipy.signal.lfilter(B, A, u) + scipy.signal.lfilter([1.0], A, 0.1 * rng.standard_normal(n))
    return u, y


def _best_of(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _sysidentpy(u, y):
    from sysidentpy.basis_function import Polynomial
    from sysidentpy.model_structure_selection import FROLS
    from sysidentpy.parameter_estimation import LeastSquares

    m = FROLS(order_selection=False, n_terms=6, ylag=3, xlag=[1, 2, 3],
              estimator=LeastSquares(), basis_function=Polynomial(degree=1))
    m.fit(X=u.reshape(-1, 1), y=y.reshape(-1, 1))
    return m


def main() -> None:
    n = 1_000_000
    u, y = _data(n, 0)
    print(f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}; best of 3-5 runs")
    print(f"ARX(3,3,1) on N = {n:,} samples")
    t_fit, res = _best_of(lambda: arx(u, y, 3, 3, 1, 0.01), 5)
    t_all, _ = _best_of(lambda: arx(u, y, 3, 3, 1, 0.01).estimation, 3)
    t_sid, sid = _best_of(lambda: _sysidentpy(u, y), 3)
    theta = dict(zip((int(c) for c in sid.final_model[:, 0]), sid.theta.ravel()))
    theirs = np.array([-theta[1001], -theta[1002], -theta[1003], theta[2001], theta[2002], theta[2003]])
    rel = np.max(np.abs(res.parameters - theirs) / np.abs(theirs))
    print(f"  pneusid arx (QR)                      {t_fit * 1e3:9.1f} ms   (max rel. diff to sysidentpy {rel:.1e})")
    print(f"  pneusid arx + all figures (fit %, k-step, criteria, resid) {t_all * 1e3:9.1f} ms")
    print(f"  sysidentpy FROLS fit                  {t_sid * 1e3:9.1f} ms")
    print(f"  ratio sysidentpy / pneusid            {t_sid / t_fit:9.1f} x   (target >= 20 x)")

    n = 10_000
    u, y = _data(n, 1)
    uv, yv = _data(n, 2)
    print(f"\narxstruc grid na 1..10, nb 1..10, nk 1..5 (500 structures), N = {n:,} (+ {n:,} validation)")
    t_grid, tab = _best_of(lambda: arxstruc(u, y, validation=(uv, yv)), 3)
    t_loss, _ = _best_of(lambda: arxstruc(u, y, validation=(uv, yv), free_run=False), 3)
    best = selstruc(tab, "aic")
    print(f"  with free-run fits                {t_grid * 1e3:9.1f} ms   (target < 1000 ms)")
    print(f"  losses only (MATLAB arxstruc)     {t_loss * 1e3:9.1f} ms")
    print(f"  structures: {len(tab)}; AIC choice na={int(best.na)}, nb={int(best.nb)}, nk={int(best.nk)}")


if __name__ == "__main__":
    main()
