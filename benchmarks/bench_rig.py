"""Simulated seconds per wall-clock second of the rig, in each valve mode.

An 18 s multi-step run (the paper's figs. 11/15 length): setpoints 50, 120, 80,
150, 30, 100 mm, 3 s each, under a saturated P controller on position
(u = 8 (r - y) PWM counts per mm), one ``Rig.step`` per 10 ms sample -- the
shape of a real-time DAQ loop. Also times ``Rig.run`` on an open-loop 18 s
continuous-step signal, and ``Rig.replay`` (the calibration's inner loop) on
the same signal. Targets: averaged >= 500x real time (the
calibration replays logs through it), switching >= 20x (a switching run stays usable for checks). There is no
peer simulator to compare with; the reference is real time itself.

Run: ``.venv/bin/python benchmarks/bench_rig.py``
"""

from __future__ import annotations

import time

import numpy as np

from pneusid.rig import Rig

SETPOINTS_MM = (50.0, 120.0, 80.0, 150.0, 30.0, 100.0)
SAMPLES_PER_STEP = 300
KP = 8.0


def closed_loop(rig: Rig) -> float:
    """Wall time of one 18 s P-controlled multi-step run."""
    y = rig.reset(position_mm=0.0).position_mm
    t0 = time.perf_counter()
    for r in SETPOINTS_MM:
        for _ in range(SAMPLES_PER_STEP):
            u = min(255.0, max(-255.0, KP * (r - y)))
            y = rig.step(u).position_mm
    return time.perf_counter() - t0


def best_of(fn, repeat: int = 5) -> float:
    return min(fn() for _ in range(repeat))


def main() -> None:
    sim_s = len(SETPOINTS_MM) * SAMPLES_PER_STEP * 0.01
    print(f"rig: {sim_s:g} s multi-step run, P control through Rig.step (best of 5)")
    for mode, target in (("averaged", 500.0), ("switching", 20.0)):
        rig = Rig(valve_mode=mode)
        wall = best_of(lambda: closed_loop(rig))
        ratio = sim_s / wall
        per_step_us = wall / (sim_s / 0.01) * 1e6
        print(f"  {mode:9s}: ours {wall * 1e3:7.1f} ms, real time {sim_s * 1e3:7.0f} ms, "
              f"ratio {ratio:7.0f}x real time ({per_step_us:.1f} us/step; target >= {target:g}x)"
              f" {'OK' if ratio >= target else 'BELOW TARGET'}")
    from pneusid.excitation import continuous_step

    u = continuous_step(1800, seed=1).u_pwm
    rig = Rig()
    rig.run(u, kind="identification", run_id="warm")  # imports pneusid.logs once
    # A PWM signal at intermediate duties exercises the switching segments.
    u_mid = np.clip(np.round(np.sin(np.arange(1800) * 0.01) * 200.0), -255, 255)
    for mode, signal, label in (("averaged", u, "continuous step"),
                                ("switching", u_mid, "sine, mid duties")):
        rig = Rig(valve_mode=mode)

        def once():
            t0 = time.perf_counter()
            rig.run(signal, kind="identification", run_id="bench")
            return time.perf_counter() - t0

        wall = best_of(once, 3)
        print(f"  Rig.run {mode:9s} ({label}): {wall * 1e3:7.1f} ms for {sim_s:g} s, "
              f"ratio {sim_s / wall:7.0f}x real time")
    from pneusid.excitation import comparator

    duty_a, duty_b = comparator(u)
    rig = Rig()

    def replay():
        t0 = time.perf_counter()
        rig.replay(duty_a, duty_b, position_mm=100.0)
        return time.perf_counter() - t0

    wall = best_of(replay, 3)
    ratio = sim_s / wall
    print(f"  Rig.replay averaged  (continuous step): {wall * 1e3:7.1f} ms for {sim_s:g} s, "
          f"ratio {ratio:7.0f}x real time (target >= 500x) {'OK' if ratio >= 500 else 'BELOW TARGET'}")


if __name__ == "__main__":
    main()
