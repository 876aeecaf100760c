"""The excitation on the twin: samples at an end stop, open loop against the stroke guard.

For each of the paper's eight load cases, on the shipped twin (switching valves, as the
shipped logs):

- today's plan, ``continuous_step(7000, seed=3)`` with the default speeds, played open loop
  (``Rig.run``, as a DAQ plays a file) and with the stroke guard in the loop (``run_guarded``);
- the exported plan, ``pneusid excite --rig paper_twin.rig.json --load-kg L --orientation O
  --seed 3``: its CSV played open loop, and its JSON (the plan and the guard of its C header)
  played with the guard.

It prints the samples within 2 mm of either stop (target: 0 with the guard) and how many
samples the guard commanded. Then, at 0 kg horizontal and 10 kg vertical, the identification:
the shipped identification log against a guarded run of the exported plan of the same length
and seed, each fitted with the paper's ARX(3,3,1) (mean removed) and the integrating
Hammerstein-OE (2, 1, 2), both validated on the same shipped validation log (target: the
guarded run's fit within 2 points of the shipped log's, or better). The same plan designed with
five other run-length seeds shows how far the fit moves by chance alone.

    .venv/bin/python benchmarks/bench_excitation.py
"""

from __future__ import annotations

import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from pneusid.cli import main
from pneusid.excitation import continuous_step, run_guarded
from pneusid.ident import arx, hammerstein
from pneusid.loadcases import LOAD_CASES
from pneusid.logs import read_log
from pneusid.planfile import read_plan
from pneusid.rig import PAPER_TWIN_FILE, Rig, paper_twin
from pneusid.rig.experiments import SHIPPED_RUNS, SHIPPED_VALVE_MODE

ROOT = Path(__file__).resolve().parents[1]
N, SEED, START_MM = 7000, 3, 100.0
SPREAD_SEEDS = (1, 2, 3, 4, 5)


def at_stop(y) -> int:
    y = np.asarray(y)
    return int(((y < 2.0) | (y > 198.0)).sum())


def excite(folder: Path, name: str, *args: str) -> Path:
    """Write a plan with the command line (its output kept quiet); the stem."""
    stem = folder / name
    with contextlib.redirect_stdout(io.StringIO()):
        rc = main(["excite", "--rig", str(PAPER_TWIN_FILE), "-o", str(stem), *args])
    if rc != 0:
        sys.exit(f"pneusid excite {' '.join(args)} failed with status {rc}")
    return stem


def stops_table(folder: Path) -> pd.DataFrame:
    twin = paper_twin()
    rows = []
    today = continuous_step(N, seed=SEED)
    for case in LOAD_CASES:
        kw = dict(load_kg=case.load_kg, orientation=case.orientation)
        stem = excite(folder, f"plan_{case.load_kg:g}kg_{case.orientation}", "--seed", str(SEED),
                      "--duration", str(N * twin.ts_s), "--load-kg", f"{case.load_kg:g}",
                      "--orientation", case.orientation)
        plan = read_plan(stem.with_suffix(".json"))
        csv_u = pd.read_csv(stem.with_suffix(".csv"))["u_pwm"].to_numpy(dtype=float)
        row = {"case": case.label()}
        for label, u, guarded_plan, guard in (("today", today.u_pwm, today, None),
                                              ("exported", csv_u, plan, plan.guard)):
            rig = Rig(twin, valve_mode=SHIPPED_VALVE_MODE, seed=SEED)
            open_loop = rig.run(u, kind="identification", run_id="x", position_mm=START_MM, **kw)
            log = run_guarded(guarded_plan, rig, guard=guard, position_mm=START_MM, **kw)
            row[f"{label} open loop"] = at_stop(open_loop.data["position_mm"])
            row[f"{label} guarded"] = at_stop(log.data["position_mm"])
            row[f"{label} samples guarded"] = int((log.data["guarded"] > 0).sum())
        rows.append(row)
    return pd.DataFrame(rows).set_index("case")


def identification_table(folder: Path) -> pd.DataFrame:
    twin = paper_twin()
    runs = {r.run_id: r for r in SHIPPED_RUNS}
    rows = []
    for case, ident_id, val_id in (("0 kg horizontal", "identification_0kg_horizontal_rig2",
                                    "validation_0kg_horizontal_rig2"),
                                   ("10 kg vertical", "identification_10kg_vertical_rig2",
                                    "validation_10kg_vertical_rig2")):
        run = runs[ident_id]
        shipped = read_log(ROOT / "data" / "experiments" / f"{ident_id}.csv")
        validation = read_log(ROOT / "data" / "experiments" / f"{val_id}.csv")
        stem = excite(folder, f"ident_{ident_id}", "--seed", str(run.seed), "--duration",
                      str(run.n_samples * twin.ts_s), "--load-kg", f"{run.load_kg:g}",
                      "--orientation", run.orientation)
        plan = read_plan(stem.with_suffix(".json"))
        guarded = run_guarded(plan, Rig(twin, valve_mode=SHIPPED_VALVE_MODE, seed=run.seed),
                              guard=plan.guard, position_mm=START_MM, load_kg=run.load_kg,
                              orientation=run.orientation, run_id=f"{ident_id}_guarded")
        spread = []  # the same plan with other run-length seeds: how much the fit moves by chance
        for seed in SPREAD_SEEDS:
            other = read_plan(excite(folder, f"spread_{ident_id}_{seed}", "--seed", str(seed), "--duration",
                                     str(run.n_samples * twin.ts_s), "--load-kg", f"{run.load_kg:g}",
                                     "--orientation", run.orientation).with_suffix(".json"))
            spread.append(run_guarded(other, Rig(twin, valve_mode=SHIPPED_VALVE_MODE, seed=seed),
                                      guard=other.guard, position_mm=START_MM, load_kg=run.load_kg,
                                      orientation=run.orientation))
        for structure, fit in (
            ("ARX(3,3,1), mean removed",
             lambda log: arx(log, na=3, nb=3, nk=1, detrend="mean", validation=validation).fit_percent),
            ("Hammerstein-OE (2,1,2), integrator",
             lambda log: hammerstein(log, na=2, nb=1, nk=2, integrator=True,
                                     validation=validation).fit_percent),
        ):
            ship, guard = fit(shipped), fit(guarded)
            others = [fit(log) for log in spread]
            rows.append({"case": case, "structure": structure, "shipped log fit %": round(ship, 2),
                         "guarded run fit %": round(guard, 2), "difference": round(guard - ship, 2),
                         f"guarded, seeds {SPREAD_SEEDS[0]}-{SPREAD_SEEDS[-1]}":
                             f"{min(others):.1f}..{max(others):.1f}",
                         "samples guarded": int((guarded.data["guarded"] > 0).sum()),
                         "within 2 points": "met" if guard >= ship - 2.0 else "NOT MET"})
    return pd.DataFrame(rows)


def main_() -> None:
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        stops = stops_table(folder)
        print("samples at a stop (< 2 mm from either end) of 7000, shipped twin, switching valves, seed 3;")
        print("'today' = continuous_step(7000, seed=3) with the default speeds; 'exported' = pneusid excite "
              "--rig (speeds measured at the case)")
        with pd.option_context("display.width", 200, "display.max_columns", 20):
            print(stops.to_string())
        worst = int(stops[["today guarded", "exported guarded"]].to_numpy().max())
        print(f"guarded, worst case: {worst} samples at a stop (target 0: {'met' if worst == 0 else 'NOT MET'})")
        print()
        ident = identification_table(folder)
        print("identification, validated on the shipped validation log of the case:")
        with pd.option_context("display.width", 200, "display.max_columns", 20):
            print(ident.to_string(index=False))
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main_()
