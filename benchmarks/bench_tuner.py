"""Time from a moved tuner control to the updated figure (target <= 150 ms).

A slider feels live when the figure follows it within about 150 ms. This moves the
controls of :func:`pneusid.tunerpanel.tuner_panel` as a user does -- the λ slider
through grid steps not seen before (a new design and both runs each time), n1, and
the load case (the twin's run only) -- and times each move from the control's new
value to the panel's new figure bytes (the Image widget's value, sent to the browser
as it is set), and to the end of the update (the verdict, margins and metrics after it). It prints the median
and the 90th percentile against the target, per kind of move and in all, and
beside them, in the same process, the peer: the same moves through :func:`tune`
and a figure drawn anew and saved as PNG (the panel before it kept its figure and
its caches), with the ratio.

    PYTHONPATH=src python benchmarks/bench_tuner.py
"""

from __future__ import annotations

import asyncio
import io
import os
import time

import numpy as np

TARGET_S = 0.150

#: The moves: (control, value), in order; every λ here is new to the panel when it is moved to.
MOVES = (("lam", 0.9), ("lam", 0.85), ("load_kg", 5.0), ("lam", 0.8), ("n1", 3), ("lam", 0.75),
         ("load_kg", 1.0), ("lam", 0.7), ("n1", 2), ("lam", 0.65), ("load_kg", 10.0), ("lam", 0.6),
         ("orientation", "vertical"), ("lam", 0.55), ("n1", 4), ("lam", 0.5), ("load_kg", 0.0),
         ("lam", 0.45), ("orientation", "horizontal"), ("lam", 0.4))


#: The pause a person makes between two moves of a slider, in the second pass (s).
PAUSE_S = 1.5


def _stats(times) -> str:
    med, p90 = float(np.median(times)), float(np.percentile(times, 90))
    return (f"median {1e3 * med:6.1f} ms, p90 {1e3 * p90:6.1f} ms (n = {len(times)}); target "
            f"{1e3 * TARGET_S:.0f} ms: median/target {med / TARGET_S:.2f}, p90/target {p90 / TARGET_S:.2f} "
            f"({'met' if p90 <= TARGET_S else 'NOT met'})")


def main() -> None:
    from pneusid.ident.modelfile import PAPER_EQ1
    from pneusid.tuner import TunerSettings, tune, tuner_figure
    from pneusid.tunerpanel import tuner_panel

    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} "
          f"on {os.cpu_count()} cores")
    t0 = time.perf_counter()
    panel = tuner_panel(PAPER_EQ1)
    print(f"panel built (twin read, lambda/n1 map, first design and figure): {time.perf_counter() - t0:.2f} s")
    png = panel.figure.value
    shown: list = []  # when the figure widget got its new bytes (it sends them to the browser then)
    panel.figure.observe(lambda _: shown.append(time.perf_counter()), names="value")
    by_kind: dict[str, list] = {}
    results, complete = [], []
    for name, value in MOVES:
        shown.clear()
        t0 = time.perf_counter()
        panel.controls[name].value = value  # the observers run the update before this returns
        complete.append(time.perf_counter() - t0)
        assert panel.figure.value != png and panel.result is not None, f"{name} = {value} did not redraw"
        png = panel.figure.value
        results.append(panel.result)
        by_kind.setdefault(f"{name} (new design)" if name in ("lam", "n1") else f"{name} (same design)",
                           []).append(shown[0] - t0)
    every = [t for times in by_kind.values() for t in times]
    print(f"figure full draws: {panel._figure.full_draws} of {len(MOVES) + 1} updates (the rest blitted)")
    for kind, times in by_kind.items():
        print(f"  {kind:<24} {_stats(times)}")
    print(f"panel, every move        {_stats(every)}")
    print(f"  texts too (verdict, margins, metrics with today's design): median "
          f"{1e3 * float(np.median(complete)):5.1f} ms, p90 {1e3 * float(np.percentile(complete, 90)):5.1f} ms")
    drawn = []
    for res in results:  # the kept figure alone: what a widget-native plot could save at most
        t0 = time.perf_counter()
        panel._figure.update(res)
        panel._figure.png()
        drawn.append(time.perf_counter() - t0)
    print(f"  of which the kept figure (blit + PNG): median {1e3 * float(np.median(drawn)):5.1f} ms")

    # a person pausing between moves: the panel computes the neighbours while idle (an event loop runs)
    async def paused() -> list:
        out = []
        panel.update()  # as the last move would have, had an event loop run: queues its neighbours
        for value in (0.35, 0.3, 0.25, 0.3, 0.35, 0.4):  # one grid step at a time, down and up again
            await asyncio.sleep(PAUSE_S)
            shown.clear()
            t0 = time.perf_counter()
            panel.controls["lam"].value = value
            out.append(shown[0] - t0)
        return out

    print(f"λ one grid step after a {PAUSE_S:g} s pause (its design and runs computed while idle):")
    print(f"  {'λ (prefetched)':<24} {_stats(asyncio.run(paused()))}")

    # the peer, in the same process: tune() from scratch and a figure drawn and saved anew per move
    s = panel.result.settings
    peer = []
    for name, value in MOVES[:8]:
        s = TunerSettings(**{**s.__dict__, name: value})
        t0 = time.perf_counter()
        fig = tuner_figure(tune(PAPER_EQ1, s, grid=panel.result.grid))
        fig.savefig(io.BytesIO(), format="png", dpi=72)
        peer.append(time.perf_counter() - t0)
    med, peer_med = float(np.median(every)), float(np.median(peer))
    print(f"peer: tune() + new figure as PNG, median {1e3 * peer_med:6.1f} ms (n = {len(peer)}); "
          f"panel {peer_med / med:.1f}x faster")


if __name__ == "__main__":
    main()
