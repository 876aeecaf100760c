"""Wall time of the two entry points against their targets.

    .venv/bin/python benchmarks/bench_pipeline.py [--skip-tests]

Times `pneusid run` (what `make run` runs, into a temporary report folder) and
`pytest` (what `make test` runs, the notebooks under nbval included), each as a
subprocess of this one, and prints each time next to its target.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: `make run` on a warm .venv: within half a minute, so an engineer reruns the whole report after
#: each change; `make test`, every test and notebook, within five minutes.
TARGETS_S = {"make run": 30.0, "make test": 300.0}


def _timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-tests", action="store_true", help="time only the pipeline run")
    args = parser.parse_args()
    bin_dir = Path(sys.executable).parent
    with tempfile.TemporaryDirectory(prefix="pneusid-bench-") as out:
        times = {"make run": _timed([str(bin_dir / "pneusid"), "run", "--out", out])}
    if not args.skip_tests:
        times["make test"] = _timed([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"])
    for name, seconds in times.items():
        target = TARGETS_S[name]
        verdict = "meets" if seconds <= target else "MISSES"
        print(f"{name:10s} {seconds:7.1f} s   target {target:5.0f} s   {verdict} (ratio target/actual {target / seconds:.1f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
