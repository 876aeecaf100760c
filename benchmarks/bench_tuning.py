"""Benchmark: the 19 x 30 lambda/n1 grid of saturated PFC-O simulations in one batch.

Ours: :func:`pneusid.simulate.pfco_batch` (all 570 designs, 1800 samples each,
saturated at ±255, observer in the loop) and the whole :func:`pneusid.tuning.tune_grid`
(gains, closed-loop poles, batch simulation, metrics, and the design gate of every
design: stability, dominant pole against lambda, ringing, Ms and delay margin from
one batched frequency sweep, :func:`pneusid.robustness.loop_robustness`).
Peer: a Python loop over the same 570 designs, each simulating its (unsaturated,
linear) PFC-O closed loop with ``control.forced_response`` -- less work than ours
(no saturation), in the same process.

Run: ``.venv/bin/python benchmarks/bench_tuning.py``
"""

from __future__ import annotations

import os
import time

import control
import numpy as np

from pneusid.controllers import closed_loop_matrices
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import design_pfc
from pneusid.simulate import pfco_batch
from pneusid.robustness import loop_robustness
from pneusid.tuning import DEFAULT_LAM_VALUES, tune_grid

N1_MAX = 30
N_SAMPLES = 1800
# The whole grid with its gate, for the interactive tuner: at most this long, and at
# least this many times faster than the loop of forced_response (same process).
GRID_TARGET_S = 0.050
GRID_TARGET_RATIO = 85.0
STEP_MM = 100.0


def _best_of(fn, repeats, clock=time.perf_counter):
    times = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return min(times)


def main() -> None:
    designs = [design_pfc(PAPER_EQ1, lam=lam, n1=n1)
               for lam in DEFAULT_LAM_VALUES for n1 in range(1, N1_MAX + 1)]
    obs = design_observer(designs[0].A, designs[0].C, PAPER_OBSERVER_POLES)
    A, B, C = designs[0].A, designs[0].B, designs[0].C
    K = np.array([d.K for d in designs])
    beta = np.array([d.beta for d in designs])
    r = np.full(N_SAMPLES, STEP_MM)
    t = np.arange(N_SAMPLES) * designs[0].ts_s

    ours_kernel = _best_of(lambda: pfco_batch(A, B, C, K, beta, obs.Kob, r), 5)
    ours_grid = _best_of(lambda: tune_grid(PAPER_EQ1, n1_max=N1_MAX), 5)
    ours_gate = _best_of(lambda: loop_robustness(A, B, C, K, obs.Kob, ts_s=designs[0].ts_s), 5)
    # the processor time of this process alone: on a busy machine the wall time above also
    # holds the time spent waiting for a core
    ours_grid_cpu = _best_of(lambda: tune_grid(PAPER_EQ1, n1_max=N1_MAX), 5, clock=time.process_time)

    def peer():
        out = np.empty((len(designs), N_SAMPLES))
        for i, d in enumerate(designs):
            Acl, Bcl, Ccl = closed_loop_matrices(d, obs)
            sys = control.ss(Acl, Bcl[:, None], Ccl[None, :], 0.0, d.ts_s)
            out[i] = control.forced_response(sys, t, r).outputs
        return out

    peer_time = _best_of(peer, 1)
    print(f"grid: {len(designs)} designs ({len(DEFAULT_LAM_VALUES)} lambda x {N1_MAX} n1), "
          f"{N_SAMPLES} samples each")
    print(f"ours  pfco_batch (saturated PFC-O, batch)      : {ours_kernel:.4f} s")
    print(f"ours  tune_grid (grid with gate: gains+poles+batch+metrics+gate): {ours_grid:.4f} s")
    print(f"ours  of which Ms + delay margin of all 570 (loop_robustness)   : {ours_gate:.4f} s")
    print(f"ours  tune_grid processor time of this process (no wait for a core): {ours_grid_cpu:.4f} s")
    print(f"peer  loop of control.forced_response (linear) : {peer_time:.4f} s")
    print(f"ratio peer / pfco_batch : {peer_time / ours_kernel:.1f}x")
    print(f"ratio peer / tune_grid  : {peer_time / ours_grid:.1f}x")
    print(f"targets: >= 25x and < 0.3 s -> kernel {'met' if peer_time / ours_kernel >= 25 and ours_kernel < 0.3 else 'NOT met'}, "
          f"grid {'met' if peer_time / ours_grid >= 25 and ours_grid < 0.3 else 'NOT met'}")
    grid_ok = peer_time / ours_grid >= GRID_TARGET_RATIO and ours_grid <= GRID_TARGET_S
    print(f"grid with gate: {ours_grid * 1e3:.1f} ms, {peer_time / ours_grid:.1f}x the forced_response loop "
          f"(target <= {GRID_TARGET_S * 1e3:.0f} ms and >= {GRID_TARGET_RATIO:.0f}x): {'met' if grid_ok else 'NOT met'}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine load (1-min average) {load:.2f} on {os.cpu_count()} cores: compare the ratios, "
          "which are measured in this one process run")


if __name__ == "__main__":
    main()
