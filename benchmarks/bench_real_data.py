"""Every structure on every real benchmark record, on the published protocols.

The records and their splits are :mod:`pneusid.ident.benchmarksets` (cascaded
tanks, EMPS, Silverbox; read from ``shared/data/benchmarks`` beside the
checkout, or ``$PNEUSID_BENCHMARK_DATA``). For each structure
(:mod:`pneusid.ident.search`) every candidate order is fitted on the training
part and the one of least simulation RMSE on the selection part is kept; that
candidate is fitted again on the whole estimation record (as the published
baselines make their final estimate once the order is chosen) and only that
model is run on the test record, scored as the publications score it: the
free-run RMSE after the state-initialisation window.

The published figures of the same class (Champneys, Beintema, Toth, Schoukens,
Rogers, "Baseline Results for Selected Nonlinear System Identification
Benchmarks", arXiv:2405.10779, 2024, its results table): a linear structure is
compared with their LTI state-space result (and ARX also with their LTI ARX),
a nonlinear one (NARX, Hammerstein, the friction integrator) with their
polynomial NARX, and on EMPS also with the best result of their table (SOTA). Targets: ratio <= 1 (at least as good),
ARX within 5 % of the published ARX, each fit under 60 s (linear ones 5 s:
every candidate's fit in the search and the refit, "slowest fit s" against
its target, the kept model's own in "fit s", the whole search in "search s");
on EMPS, the structures with an imposed integrator at least as good as plain
ARX. A target not met is printed as such, never tuned on the test record (the
README's "Identification on real measured data" says what was measured for each:
on EMPS the Hammerstein model's input deadband takes the rod's Coulomb friction
for an input threshold; the friction integrator, whose friction opposes the
simulated speed, is the structure for a friction-dominated rod).

Two kinds of line are diagnostics, labelled so and never used to choose: the
least test RMSE of any candidate of a structure's grid, each refitted on the
estimation record (the floor the choice on the selection part could reach at
best: ``--floor``, the linear structures by default); and, on the cascaded
tanks, the publication's own ARX and polynomial-NARX procedure replicated on
the CSV record and on its input rebuilt from the multisine lines
(:mod:`pneusid.ident.published_baselines`: the CSV rounds the input to five
significant digits, the publication read the full-precision MATLAB file); on
EMPS, the reference grey box (its published mass, frictions and offset) as a
friction integrator, scored as the kept models are.

Run: ``.venv/bin/python benchmarks/bench_real_data.py [--only EMPS] [--structures arx,oe] [--floor all]``
"""

from __future__ import annotations

import os

# One BLAS thread, as bench_identify.py: the fits' products are tall and a few
# columns wide, where OpenBLAS's thread pool gains nothing and, on this shared
# 2-core machine, stalls (a 52 000 x 9 matrix-vector product: 0.9 ms on one
# thread, 33 ms on two with the other cores busy). Override by setting the
# variable before running.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from pneusid.errors import IdentificationError  # noqa: E402
from pneusid.ident import benchmarksets, published_baselines  # noqa: E402
from pneusid.ident.search import SEARCH_STRUCTURES, candidates, rank, search  # noqa: E402
from pneusid.model import Offsets  # noqa: E402

PUBLISHED = benchmarksets.PUBLISHED
LINEAR_TARGET_S, ANY_TARGET_S = 5.0, 60.0
# Structures run on an integrating record only (EMPS: a rod's position integrates its speed).
INTEGRATING = {"EMPS"}
# The nonlinear structures (the others are linear: their class is LTI SS, their fit target 5 s).
NONLINEAR = ("narx", "hammerstein", "friction")


def _published_class(structure: str) -> str:
    return "pNARX" if structure.startswith(NONLINEAR) else "LTI SS"


def _is_linear(structure: str) -> bool:
    return not structure.startswith(NONLINEAR)


def _fit_target_s(structure: str) -> float:
    return LINEAR_TARGET_S if _is_linear(structure) else ANY_TARGET_S


def grid_floor(structure: str, data: benchmarksets.BenchmarkSet) -> tuple[float, str, float]:
    """Diagnostic, never used to choose: the least test RMSE of any candidate of `structure`'s
    grid refitted on the estimation record (a NARX's terms chosen as in the search, on the
    selection part). Returns (RMSE, that candidate's label, seconds taken)."""
    t0 = time.perf_counter()
    best = (math.inf, "none could be fitted")
    for cand in candidates(structure):
        try:
            chosen = cand.fit_on(data.train, data.select, data.n_init) if cand.on_select else None
            model = cand.refit_on(chosen, data.estimation)
        except IdentificationError:
            continue
        best = min(best, (benchmarksets.simulation_rmse(model, data.test, data.n_init), cand.label))
    return best[0], best[1], time.perf_counter() - t0


#: The EMPS reference grey box (Janot, Gautier, Brunot 2019, IDIM-LS, sect. 3.4): mass kg, viscous
#: friction N s/m, Coulomb friction N, offset N, and the drive's force per controller volt N/V.


def _emps_reference_line(kept, data: benchmarksets.BenchmarkSet) -> str:
    """Diagnostic line: the EMPS reference grey box in the friction integrator's form
    (``a = exp(-Ts Fv / M)``, ``B(1) = Ts^2 K / M`` in mm, ``uc = Fc / K``, ``u0 = offset / K``),
    scored on the test record as every kept model is (its state fitted on the window)."""
    model = kept.model
    if model.nb != 1 or len(model.parameters) != 5:
        return f"{data.name}: (diagnostic) the reference grey box is shown beside a kept friction-integrator [1 1 1] only"
    a, b, uc, u0 = benchmarksets.emps_reference_friction(data.test.ts_s)
    linear = dataclasses.replace(model.model, a=[1.0, -1.0 - a, a], b=[0.0, b],
                                 offsets=Offsets(u0, model.offsets.y0))
    reference = dataclasses.replace(model, model=linear,
                                    parameters=np.array([a, b, uc, u0 - model.trend.u_offset, 0.0]))
    test = benchmarksets.simulation_rmse(reference, data.test, data.n_init)
    return (f"{data.name}: (diagnostic, never used to choose) the reference grey box (IDIM-LS: a {a:.6f}, B(1) "
            f"{b:.4g}, uc {uc:.4g} V, u0 {u0:.4g} V) as a friction integrator: test {test:.4g} {data.unit} (the kept "
            f"one's fit: a {model.viscous_pole:.6f}, B(1) {model.speed_gain:.4g}, uc {model.coulomb_level:.4g} V, "
            f"u0 {model.input_offset:.4g} V)")


#: The publication's stored result for the cascaded tanks (its lags and ARX coefficients), in the benchmark folder.
TANKS_PUBLISHED_ARX = "cascaded_tanks_champneys_arx_result.json"


def _published_replication_lines(data: benchmarksets.BenchmarkSet, folder) -> list[str]:
    """Diagnostic lines: the publication's ARX / pNARX procedure on the CSV input and on the rebuilt input."""
    path = folder / TANKS_PUBLISHED_ARX
    if not path.is_file():
        return [f"{data.name}: (diagnostic) {path} absent: the publication's procedure not replicated"]
    stored = json.loads(path.read_text(encoding="utf-8"))
    lags = dict(input_lags=tuple(stored["lags_u"]), output_lags=tuple(stored["lags_y"]))
    pub = PUBLISHED[data.name]
    lines = []
    for rebuilt, what in ((False, "the CSV input (5 significant digits)"),
                          (True, "the input rebuilt from its multisine lines")):
        r = published_baselines.replicate(data, rebuild_input=rebuilt, **lags)
        lines.append(f"{data.name}: (diagnostic, never used to choose) the publication's own procedure on {what}: "
                     f"ARX {r.arx_test_rmse:.4g} {data.unit} (published {pub['LTI ARX']:g}), pNARX order {r.order} "
                     f"{r.test_rmse:.4g} {data.unit} (published {pub['pNARX']:g}); RMSE from sample "
                     f"{max(max(r.input_lags), max(r.output_lags))} as theirs")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", help="one record: " + ", ".join(benchmarksets.BENCHMARKS))
    p.add_argument("--structures", default=",".join(SEARCH_STRUCTURES),
                   help="comma-separated structures (default: all)")
    p.add_argument("--verbose", action="store_true", help="print every candidate's selection score")
    p.add_argument("--floor", choices=("linear", "all", "none"), default="linear",
                   help="structures whose grid floor (diagnostic: the least test RMSE of any candidate refitted "
                        "on the estimation record) is printed; default the linear ones")
    args = p.parse_args(argv)
    folder = benchmarksets.find_folder()
    if folder is None:
        print(f"SKIP: no benchmark records (no shared/data/benchmarks beside the checkout, nor "
              f"${benchmarksets.FOLDER_VARIABLE}); nothing measured")
        return 0
    structures = [s for s in args.structures.split(",") if s]
    rows, diagnostics = [], []
    for name in benchmarksets.BENCHMARKS:
        if args.only and name != args.only:
            continue
        data = benchmarksets.load(name, folder)
        kept = []
        for structure in structures:
            if "integrator" in structure and name not in INTEGRATING:
                continue
            progress = (lambda line: print("   ", line, file=sys.stderr)) if args.verbose else None
            result = search(structure, data.train, data.select, n_init=data.n_init, refit=data.estimation,
                            progress=progress)
            test = benchmarksets.simulation_rmse(result.model, data.test, data.n_init)
            kept.append(result)
            cls = _published_class(structure)
            published = PUBLISHED[name][cls]
            rows.append((name, f"{structure} {result.label}", result.select_rmse, test, cls, published,
                         test / published, result.fit_time_s, result.search_time_s, data.unit,
                         result.slowest_fit_s, _fit_target_s(structure)))
            extra = ["LTI ARX"] if structure == "arx" else []
            extra += ["SOTA"] if structure.startswith(NONLINEAR) and "SOTA" in PUBLISHED[name] else []
            for other in extra:
                rows.append((name, f"{structure} {result.label}", result.select_rmse, test, other,
                             PUBLISHED[name][other], test / PUBLISHED[name][other], result.fit_time_s,
                             result.search_time_s, data.unit, result.slowest_fit_s, _fit_target_s(structure)))
            print(f"{name}: {structure} {result.label} test RMSE {test:.4g} {data.unit} "
                  f"(search {result.search_time_s:.1f} s)", file=sys.stderr, flush=True)
            if args.floor == "all" or (args.floor == "linear" and _is_linear(structure)):
                floor, label, took = grid_floor(structure, data)
                diagnostics.append(f"{name}: {structure} (diagnostic, never used to choose) least test RMSE of any "
                                   f"candidate of its grid refitted on the estimation record: {floor:.4g} "
                                   f"{data.unit} ({label}; kept by selection {test:.4g}; {cls} {published:g}; "
                                   f"{took:.1f} s)")
        if name == "cascaded tanks":
            diagnostics.extend(_published_replication_lines(data, folder))
        diagnostics.extend(_emps_reference_line(r, data) for r in kept
                           if name == "EMPS" and r.structure == "friction-integrator")
        ranked = rank(kept)
        print(f"{name}: ranked by selection RMSE: " + ", ".join(f"{r.structure} {r.select_rmse:.4g}"
                                                                  for r in ranked), file=sys.stderr)
    header = ("data set", "structure (kept on the selection part)", "select RMSE", "test RMSE", "published",
              "ratio", "fit s", "slowest fit s / target", "search s")
    table = [header]
    for name, label, sel, test, cls, pub, ratio, fit_s, search_s, unit, slowest_s, target_s in rows:
        table.append((name, label, f"{sel:.4g} {unit}", f"{test:.4g} {unit}", f"{cls} {pub:g} {unit}",
                      f"{ratio:.3f}", f"{fit_s:.2f}", f"{slowest_s:.2f} / {target_s:g}", f"{search_s:.1f}"))
    widths = [max(len(r[i]) for r in table) for i in range(len(header))]
    for r in table:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    # the targets, judged on the figures just printed
    print()
    for name in {r[0] for r in rows}:
        own = [r for r in rows if r[0] == name]
        linear = [r for r in own if _is_linear(r[1]) and r[4] == "LTI SS"]
        if linear:
            best_linear = min(linear, key=lambda r: r[2])  # chosen on the selection part
            print(f"{name}: best linear by selection ({best_linear[1]}) test {best_linear[3]:.4g} vs LTI SS "
                  f"{best_linear[5]:g}: {'met' if best_linear[6] <= 1 else 'NOT met'} (ratio {best_linear[6]:.3f})")
        for r in own:
            if r[4] == "LTI ARX":
                print(f"{name}: ARX within 5 % of the published LTI ARX: {'met' if r[6] <= 1.05 else 'NOT met'} "
                      f"(ratio {r[6]:.3f})")
            if r[4] == "pNARX":
                print(f"{name}: {r[1].split()[0]} <= published pNARX: {'met' if r[6] <= 1 else 'NOT met'} "
                      f"(ratio {r[6]:.3f})")
            if r[4] == "SOTA":
                print(f"{name}: {r[1].split()[0]} vs the table's best (SOTA {r[5]:g}): ratio {r[6]:.3f}")
        if name in INTEGRATING:
            arx_rows = [r for r in own if r[1].startswith("arx ") and r[4] == "LTI SS"]
            for r in own:
                if "integrator" in r[1] and arx_rows and r[4] != "SOTA":
                    ok = r[3] <= arx_rows[0][3]
                    print(f"{name}: {r[1].split()[0]} at least as good as plain ARX on test: "
                          f"{'met' if ok else 'NOT met'} ({r[3]:.4g} vs {arx_rows[0][3]:.4g})")
        for r in own:
            if r[4] in ("LTI ARX", "SOTA"):
                continue  # the same search as its first row
            print(f"{name}: {r[1].split()[0]} every fit under {r[11]:g} s: {'met' if r[10] <= r[11] else 'NOT met'} "
                  f"(slowest {r[10]:.2f} s, the kept model's {r[7]:.2f} s)")
    if diagnostics:
        print()
    for line in diagnostics:
        print(line)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores; "
          f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
