"""Time from a changed tuner control to the updated result and figure (target <= 150 ms).

Moves the λ slider of :func:`pneusid.tuner.tuner_panel` (and the load case) as a
user does, and prints the median and worst time of the recomputation (design, gate,
margins, the step on the twin and on the linear model, metrics) with and without
drawing the figure, against the 150 ms target.

    PYTHONPATH=src python benchmarks/bench_tuner.py
"""

from __future__ import annotations

import time

import numpy as np

TARGET_S = 0.150


def main() -> None:
    from pneusid.ident.modelfile import PAPER_EQ1
    from pneusid.tuner import TunerSettings, tune, tuner_grid
    from pneusid.tuner import tuner_figure
    from pneusid.tunerpanel import _png

    t0 = time.perf_counter()
    grid = tuner_grid(PAPER_EQ1)
    print(f"lambda/n1 grid (once per observer poles or step size): {time.perf_counter() - t0:.3f} s")
    tune(PAPER_EQ1, TunerSettings(), grid=grid)  # warm caches and imports
    compute, drawn = [], []
    for lam, load in zip((0.9, 0.85, 0.8, 0.75, 0.7, 0.65, 0.6, 0.95), (0.0, 1.0, 2.0, 5.0, 0.0, 1.0, 2.0, 0.0)):
        t0 = time.perf_counter()
        res = tune(PAPER_EQ1, TunerSettings(lam=lam, load_kg=load), grid=grid)
        t1 = time.perf_counter()
        _png(tuner_figure(res))
        t2 = time.perf_counter()
        compute.append(t1 - t0)
        drawn.append(t2 - t0)
    for what, times in (("result (no figure)", compute), ("result + figure PNG", drawn)):
        med = float(np.median(times))
        print(f"{what:<22} median {1e3 * med:6.1f} ms, worst {1e3 * max(times):6.1f} ms; "
              f"target {1e3 * TARGET_S:.0f} ms: ratio {med / TARGET_S:.2f} ({'met' if med <= TARGET_S else 'NOT met'})")


if __name__ == "__main__":
    main()
