"""Benchmark: the offset-free targets — today's PFC-O vs the offset-free PFC-O on the calibrated twin.

Today's PFC-O: the paper's design (eq. (1), λ 0.95, n1 2, observer poles 0.05, 0.04,
0.001; :func:`pneusid.calibration.paper_gains`), the controller the shipped twin
(``rig/paper_twin.rig.json``) is calibrated against.

Offset-free PFC-O (:mod:`pneusid.law`, :func:`pneusid.gains.design_gains` with
``disturbance_observer=True``), the same λ and n1:

- "offset-free": the paper's observer poles and the default disturbance pole
  (:data:`pneusid.observer.DEFAULT_DISTURBANCE_POLE`), nothing else: the construction alone;
- "offset-free, hold band": observer poles 0.5, 0.4, 0.3, disturbance pole 0.99, hold
  band 0.5 mm -- the settings chosen from the grid ``--sweep`` prints (observer poles ×
  disturbance pole × hold band, on the 0 kg horizontal and 10 kg vertical cases),
  as the one whose every case had no sign change of u after settling, with the
  largest 10 kg vertical steady-state error below 0.1 %.

With ``--gains GAINS.json --model MODEL.json`` (e.g. ``reports/gains.json`` and
``reports/model.json`` of ``pneusid run``) today's PFC-O is that gains file instead, and
both offset-free designs are built on that model with its λ and n1.

Every case runs :func:`pneusid.loadcases.compare_designs` (the single 100 mm step of
``run_load_cases``, 5 s, seed 0, :data:`pneusid.loadcases.METRIC_OPTIONS`), and
:func:`pneusid.loadcases.offset_free_targets` computes each target from the table.

With ``--draws N`` (default 20) the targets are also counted over N twins -- the nominal one
and N - 1 draws of its parameters (:class:`pneusid.montecarlo.ScenarioSet`, seed 0) -- with
:func:`pneusid.loadcases.target_rates`: a steady-state error decided by where the rod sticks
can meet its target on one twin by chance.

Run: ``.venv/bin/python benchmarks/bench_offset_free.py [--sweep] [--draws N] [--gains G.json --model M.json]``
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np
import pandas as pd

from pneusid.gains import design_gains
from pneusid.loadcases import METRIC_OPTIONS, PAPER_TABLE4_VERTICAL, compare_designs, offset_free_targets, target_rates
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.observer import PAPER_OBSERVER_POLES
from pneusid.calibration import paper_gains

LAM, N1 = 0.95, 2
TUNED = {"observer_poles": (0.5, 0.4, 0.3), "disturbance_pole": 0.99, "hold_band_mm": 0.5}

SWEEP_OBSERVER_POLES = (PAPER_OBSERVER_POLES, (0.5, 0.4, 0.3), (0.8, 0.7, 0.6))
SWEEP_DISTURBANCE_POLES = (0.8, 0.9, 0.95, 0.97, 0.98, 0.99)
SWEEP_HOLD_BANDS_MM = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5)


def designs(gains_path=None, model_path=None) -> dict:
    if gains_path is None:
        today, model, lam, n1, poles = paper_gains(), PAPER_EQ1, LAM, N1, PAPER_OBSERVER_POLES
    else:
        from pneusid.gains import read_gains
        from pneusid.ident.modelfile import read_model

        today, model = read_gains(gains_path), read_model(model_path)
        lam, n1 = today.design.lam, today.design.n1
        poles = np.real(today.observer.requested_poles).tolist()
    return {
        "today": today,
        "offset-free": design_gains(model, lam=lam, n1=n1, observer_poles=poles, disturbance_observer=True),
        "offset-free, hold band": design_gains(model, lam=lam, n1=n1, disturbance_observer=True, **TUNED),
    }


def sweep() -> pd.DataFrame:
    """The grid the tuned settings came from: 0 kg horizontal and 10 kg vertical per setting."""
    rows = []
    grid = list(itertools.product(SWEEP_OBSERVER_POLES, SWEEP_DISTURBANCE_POLES, SWEEP_HOLD_BANDS_MM))
    t0 = time.perf_counter()
    for k, (poles, dp, band) in enumerate(grid):
        g = design_gains(PAPER_EQ1, lam=LAM, n1=N1, observer_poles=poles, disturbance_observer=True,
                         disturbance_pole=dp, hold_band_mm=band)
        t = compare_designs({"x": g}, loads_kg=[0.0, 10.0])
        h0 = t[(t.load_kg == 0.0) & (t.orientation == "horizontal")].iloc[0]
        v10 = t[(t.load_kg == 10.0) & (t.orientation == "vertical")].iloc[0]
        rows.append({"observer_poles": poles, "disturbance_pole": dp, "hold_band_mm": band,
                     "max_sign_changes": float(t.u_sign_changes_settled.max()),
                     "iae_0h": h0.iae_mm_s, "rms_0h": h0.u_rms_settled_pwm, "ess_10v": v10.steady_state_error_percent})
        if (k + 1) % 21 == 0:
            print(f"  sweep {k + 1}/{len(grid)} settings, {time.perf_counter() - t0:.0f} s", flush=True)
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", action="store_true", help="also print the grid the tuned settings came from")
    ap.add_argument("--gains", default=None, help="today's PFC-O: this gains file (default the paper's design)")
    ap.add_argument("--model", default=None, help="with --gains: the model the offset-free designs are built on")
    ap.add_argument("--draws", type=int, default=20,
                    help="also count the targets over this many twins (nominal + draws; 1: nominal only)")
    args = ap.parse_args()
    if (args.gains is None) != (args.model is None):
        ap.error("--gains and --model go together")
    print(f"metric definitions: {METRIC_OPTIONS.as_dict()}")
    t0 = time.perf_counter()
    d = designs(args.gains, args.model)
    # one run of every twin; draw 0 is the nominal twin (bit for bit compare_designs(d), tests/test_offset_free.py)
    many = compare_designs(d, n_draws=max(args.draws, 1), seed=0)
    table = many[many["draw"] == 0]
    seconds = time.perf_counter() - t0
    for name, g in d.items():
        print(f"{name}: {g.label}, observer poles {np.round(np.real(g.observer.requested_poles), 4).tolist()}")
    cols = ["design", "load_kg", "orientation", "iae_mm_s", "steady_state_error_percent", "settling_time_s",
            "u_sign_changes_settled", "u_rms_settled_pwm"]
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(table[cols].round({"iae_mm_s": 1, "steady_state_error_percent": 2, "settling_time_s": 2,
                                 "u_rms_settled_pwm": 1}).to_string(index=False))
        print(f"\n(8 cases x {len(d)} designs x {max(args.draws, 1)} twin(s) in {seconds:.1f} s; paper Table 4, "
              f"10 kg vertical: "
              f"ess {PAPER_TABLE4_VERTICAL[10.0]['steady_state_error_percent']} %, "
              f"IAE {PAPER_TABLE4_VERTICAL[10.0]['iae_mm_s']} mm·s)")
        for candidate in list(d)[1:]:
            print(f"\nissue 12 targets, today vs {candidate!r}:")
            t = offset_free_targets(table, baseline="today", candidate=candidate)
            print(t.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
        if args.draws > 1:
            print(f"\nthe targets over {args.draws} twins (draw 0 nominal; seed 0; {len(many)} runs):")
            for candidate in list(d)[1:]:
                r = target_rates(many, offset_free_targets, baseline="today", candidate=candidate)
                print(f"\ntoday vs {candidate!r}:")
                print(r.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
        if args.sweep:
            print("\nsweep (offset-free, lambda 0.95, n1 2):")
            print(sweep().to_string(index=False, float_format=lambda x: f"{x:.3g}"))


if __name__ == "__main__":
    main()
