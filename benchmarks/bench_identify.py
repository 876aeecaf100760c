"""Benchmark pneusid's identification against sysidentpy and its own targets (run as a plain script).

1. ARX(3,3,1) on 1,000,000 samples: pneusid.ident.regression.arx (the estimate, by
   blocked Householder QR) vs sysidentpy FROLS (degree-1 polynomial, least
   squares, all lags forced in; its fit computes no figures) on the same data,
   same process: the ratio.
2. ARX with all its figures on 10^6 samples (target < 150 ms): the fit plus the
   estimation figures (free-run fit with estimated initial state, k-step fit,
   loss/FPE/AIC/BIC, the residual tests); and the full validated fit -- 10^6
   samples split half for estimation, half for validation, both sets of figures
   and the verdict.
3. OE and Hammerstein-OE (integrator) on the shipped rig logs, 7,000 + 3,000
   samples (target < 2 s each), with their figures and verdict.
4. The order grid na, nb in 1..10, nk in 1..5 (500 structures) on 10,000 samples
   with arxstruc (target < 1 s).
5. The command line: ``pneusid identify`` on a shipped log, wall time of the
   whole process (target < 1.5 s), and whether python-control or jsonschema's
   IRI grammar were imported.

    .venv/bin/python benchmarks/bench_identify.py
"""

from __future__ import annotations

import os

# One BLAS thread for both libraries: on this shared 2-core machine OpenBLAS's
# thread pool makes small products (the 24-column Gram of the grid) stall
# erratically. Override by setting the variable before running.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402

from pneusid.ident import arx, arxstruc, selstruc  # noqa: E402

A = np.array([1.0, -1.5, 0.7, -0.1])
B = np.array([0.0, 1.0, 0.5, -0.3])
DATA = Path(__file__).resolve().parents[1] / "data" / "experiments"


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


def _validated(u, y):
    m = arx(u, y, 3, 3, 1, 0.01, split=0.5)
    return m.estimation, m.validation, m.verdict


def main() -> None:
    n = 1_000_000
    u, y = _data(n, 0)
    print(f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}; best of 3-5 runs")
    print(f"ARX(3,3,1) on N = {n:,} samples")
    t_fit, res = _best_of(lambda: arx(u, y, 3, 3, 1, 0.01), 5)
    t_all, _ = _best_of(lambda: arx(u, y, 3, 3, 1, 0.01).estimation, 5)
    t_val, _ = _best_of(lambda: _validated(u, y), 5)
    t_sid, sid = _best_of(lambda: _sysidentpy(u, y), 3)
    theta = dict(zip((int(c) for c in sid.final_model[:, 0]), sid.theta.ravel()))
    theirs = np.array([-theta[1001], -theta[1002], -theta[1003], theta[2001], theta[2002], theta[2003]])
    rel = np.max(np.abs(res.parameters - theirs) / np.abs(theirs))
    print(f"  pneusid arx (QR)                                  {t_fit * 1e3:8.1f} ms   (max rel. diff to sysidentpy {rel:.1e})")
    print(f"  sysidentpy FROLS fit (no figures)                 {t_sid * 1e3:8.1f} ms")
    print(f"  ratio sysidentpy / pneusid arx                    {t_sid / t_fit:8.1f} x   (target >= 20 x)")
    print(f"  arx + all estimation figures (fit %, k-step, criteria, resid)  {t_all * 1e3:8.1f} ms   (target < 150 ms)")
    print(f"  full validated fit: 5e5 + 5e5 samples, both figures, verdict   {t_val * 1e3:8.1f} ms   (target < 150 ms)")
    print(f"  ratio sysidentpy fit / pneusid fit with all figures            {t_sid / t_all:8.1f} x")

    from pneusid.ident.block_oriented import hammerstein
    from pneusid.logs import find_run
    from pneusid.ident.output_error import oe

    est, val = find_run("identification_0kg_horizontal_rig2", DATA), find_run("validation_0kg_horizontal_rig2", DATA)
    print(f"\nPrediction-error fits on the shipped logs ({len(est):,} + {len(val):,} samples), figures and verdict")
    for name, fit in (("OE, integrator [2 1 2]", lambda: oe(est, nf=2, nb=1, nk=2, integrator=True, validation=val)),
                      ("Hammerstein-OE, integrator [2 1 2]",
                       lambda: hammerstein(est, na=2, nb=1, nk=2, integrator=True, validation=val))):
        t, m = _best_of(lambda: (lambda r: (r, r.verdict))(fit())[0], 3)
        print(f"  {name:36s} {t * 1e3:8.1f} ms   (target < 2000 ms; validation fit {m.validation.fit_percent:.1f} %, "
              f"{m.verdict.status})")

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

    log = DATA / "identification_0kg_horizontal_rig2.csv"
    with tempfile.TemporaryDirectory() as tmp:
        probe = ("import sys; from pneusid.cli import main; rc = main(sys.argv[1:]); "
                 "print('control' in sys.modules, sys.modules.get('rfc3987_syntax') is not None)")
        cmd = [sys.executable, "-c", probe, "identify", str(log), "--na", "3", "--nb", "3", "--nk", "1", "--force",
               "-o", str(Path(tmp) / "m.json")]
        times, out = [], ""
        for _ in range(3):
            t0 = time.perf_counter()
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            times.append(time.perf_counter() - t0)
    imported = out.strip().splitlines()[-1].split()
    print(f"\npneusid identify {log.name} (whole process, best of 3)   {min(times):6.2f} s   (target < 1.5 s; "
          f"python-control imported: {imported[0]}, jsonschema's IRI grammar imported: {imported[1]})")


if __name__ == "__main__":
    main()
