"""The batched twin against a loop over ``Rig.step``: 1000 scenarios × 5 s.

The scenarios are those of a Monte Carlo study (``pneusid.montecarlo``): the
paper's 8 load cases × 125 draws of the twin's parameters
(``DEFAULT_SPREADS``), each run a 100 mm step under the paper's PFC-O.

1. Twin only: the commands of those runs replayed through
   ``BatchRig.step`` (all 1000 rigs at once) and through a loop of
   ``Rig.step`` per scenario.
2. Closed loop: ``closed_loop_batch`` + its step metrics against, per
   scenario, the loop a study without the engine runs --
   ``PFCOController.step`` and ``Rig.step`` per sample, then the metrics --
   and against ``simulate.closed_loop`` + ``metrics.run_step_metrics`` (the
   path of ``run_load_cases``).
3. ``montecarlo.evaluate_scenarios`` with its default process pool over the cores.

The loops are timed on every 20th scenario (50 of 1000) and scaled to 1000,
as printed. Each figure is the best of 3 alternating repeats (the machine is
shared: the load average is printed before and after). Target (what robust tuning needs to run its scenarios in seconds):
batched ≥ 20× the loop over ``Rig.step``. The batched twin's kernel is compiled
by numba on first use and cached on disk; the time to have it ready (import
numba, then load it from the cache or compile it) is printed first and is
not in the ratios -- a process pays it once.

Run: ``.venv/bin/python benchmarks/bench_montecarlo.py``
"""

from __future__ import annotations

import os
import time

import numpy as np

from pneusid.metrics import batch_step_metrics, run_step_metrics
from pneusid.montecarlo import ScenarioSet, closed_loop_batch, evaluate_scenarios
from pneusid.rig import Rig, RigParameters
from pneusid.rig.batch import BatchRig, _kernel
from pneusid.calibration import paper_gains
from pneusid.simulate import closed_loop, single_step

N_DRAWS = 125          # × 8 load cases = 1000 scenarios
DURATION_S = 5.0
SUBSET = 20            # the loops run every 20th scenario
TARGET = 20.0
REPEATS = 3


def _load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def _kernel_ready() -> str:
    """Have the compiled kernel ready (as a process's first BatchRig.step does); say how long it took."""
    t0 = time.perf_counter()
    rig = BatchRig(RigParameters())
    rig.reset()
    rig.step([0.0])
    seconds = time.perf_counter() - t0
    stats = _kernel().advance_rigs.stats
    how = "loaded from the cache" if sum(stats.cache_hits.values()) else "compiled (nothing cached)"
    return f"compiled kernel ready in {seconds:.2f} s ({how}; numba import included)"


def main() -> None:
    print(f"machine: {_load()} (1, 5, 15 min; {os.cpu_count()} cores); {_kernel_ready()}")
    gains = paper_gains()
    scen = ScenarioSet(n_draws=N_DRAWS, seed=1)
    sc = [scen.scenario(i) for i in range(len(scen))]
    sub = sc[::SUBSET]
    scale = len(sc) / len(sub)
    r = single_step(100.0, duration_s=DURATION_S)
    n = len(sc)
    params, seeds = [s.params for s in sc], [s.seed for s in sc]
    loads, orients = [s.load_kg for s in sc], [s.orientation for s in sc]

    def batch_closed_loop():
        t0 = time.perf_counter()
        runs = closed_loop_batch([gains] * n, BatchRig(params, seeds=seeds), r, load_kg=loads,
                                 orientation=orients)
        runs.step_metrics()
        return time.perf_counter() - t0, runs

    wall, runs = batch_closed_loop()
    commands = runs.u_pwm.T.copy()  # (samples, scenarios)

    def batch_twin():
        rig = BatchRig(params, seeds=seeds)
        rig.reset(load_kg=loads, orientation=orients)
        t0 = time.perf_counter()
        for k in range(commands.shape[0]):
            rig.step(commands[k])
        return time.perf_counter() - t0

    def loop_twin():
        t0 = time.perf_counter()
        for j in range(0, n, SUBSET):
            s = sc[j]
            rig = Rig(s.params, seed=s.seed)
            rig.reset(load_kg=s.load_kg, orientation=s.orientation)
            for u in commands[:, j].tolist():
                rig.step(u)
        return (time.perf_counter() - t0) * scale

    def loop_closed():
        t0 = time.perf_counter()
        for s in sub:
            ctrl = gains.controller()
            rig = Rig(s.params, seed=s.seed)
            m = rig.reset(load_kg=s.load_kg, orientation=s.orientation)
            y = np.empty(r.size)
            u = np.empty(r.size)
            for k in range(r.size):
                y[k] = m.position_mm
                u[k] = ctrl.step(m.position_mm, r[k])
                m = rig.step(u[k])
            batch_step_metrics(runs.time_s, y, r_final=r[-1], y_initial=y[0], u=u)
        return (time.perf_counter() - t0) * scale

    def loop_logs():
        t0 = time.perf_counter()
        for s in sub:
            log = closed_loop(gains.controller(), Rig(s.params, seed=s.seed), r, load_kg=s.load_kg,
                              orientation=s.orientation)
            run_step_metrics(log)
        return (time.perf_counter() - t0) * scale

    best = {"batch twin": [], "loop twin": [], "batch closed": [], "loop closed": [], "loop logs": []}
    for _ in range(REPEATS):
        best["batch twin"].append(batch_twin())
        best["loop twin"].append(loop_twin())
        best["batch closed"].append(batch_closed_loop()[0])
        best["loop closed"].append(loop_closed())
        best["loop logs"].append(loop_logs())
    t = {k: min(v) for k, v in best.items()}

    print(f"montecarlo: {n} scenarios ({N_DRAWS} parameter draws × 8 load cases) × {DURATION_S:g} s, "
          f"PFC-O 100 mm step; loops timed on {len(sub)} scenarios and scaled ×{scale:g}; best of {REPEATS}")
    ratio = t["loop twin"] / t["batch twin"]
    print(f"  twin only  : BatchRig.step {t['batch twin']:6.2f} s, loop over Rig.step {t['loop twin']:6.2f} s, "
          f"ratio {ratio:5.1f}x (target >= {TARGET:g}x) {'OK' if ratio >= TARGET else 'BELOW TARGET'}")
    ratio_cl = t["loop closed"] / t["batch closed"]
    print(f"  closed loop: closed_loop_batch + metrics {t['batch closed']:6.2f} s, loop over "
          f"PFCOController.step + Rig.step {t['loop closed']:6.2f} s, ratio {ratio_cl:5.1f}x "
          f"(target >= {TARGET:g}x) {'OK' if ratio_cl >= TARGET else 'BELOW TARGET'}")
    print(f"               against simulate.closed_loop + run_step_metrics {t['loop logs']:6.2f} s: "
          f"ratio {t['loop logs'] / t['batch closed']:5.1f}x")
    t0 = time.perf_counter()
    res = evaluate_scenarios([gains], scen, duration_s=DURATION_S, chunk_size=500)
    wall = time.perf_counter() - t0
    print(f"  evaluate_scenarios, {res.conditions['executor']}, {res.conditions['n_chunks']} chunks: {wall:6.2f} s "
          f"(ratio {t['loop closed'] / wall:5.1f}x the closed loop's loop on one core; starting the pool "
          f"included)")
    print(f"  after: {_load()}")


if __name__ == "__main__":
    main()
