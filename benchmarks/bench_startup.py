"""Start-up time of ``pneusid --help`` and of ``import pneusid`` against its target.

    .venv/bin/python benchmarks/bench_startup.py [--repeat N] [--against SRC]

Each is run N times as a fresh subprocess of this one (``python -m pneusid --help``,
``python -c "import pneusid"``, and an empty ``python -c pass`` for the interpreter's own
start-up), and the best time is printed: the best of N is the least disturbed by other work
on the machine. The target is that ``pneusid --help`` is no slower than before the package
had its one namespace (0.13 s). With ``--against SRC`` the same commands also run with
another source tree first on the path (e.g. an older checkout's ``src``), interleaved with
ours so both see the same load, and the ratio is printed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_HELP_S = 0.13
COMMANDS = {
    "python (empty)": ["-c", "pass"],
    "import pneusid": ["-c", "import pneusid"],
    "pneusid --help": ["-m", "pneusid", "--help"],
}


def _once(args: list[str], src: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(src))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="runs of each command (default %(default)s)")
    parser.add_argument("--against", type=Path, default=None, metavar="SRC",
                        help="another source tree to time beside this one (its src folder)")
    args = parser.parse_args()
    trees = {"this tree": ROOT / "src"}
    if args.against is not None:
        trees["against"] = args.against.resolve()
    best = {(tree, name): float("inf") for tree in trees for name in COMMANDS}
    for _ in range(args.repeat):
        for name, cmd in COMMANDS.items():
            for tree, src in trees.items():
                best[tree, name] = min(best[tree, name], _once(cmd, src))
    for name in COMMANDS:
        line = f"{name:16s} {best['this tree', name]:6.3f} s"
        if "against" in trees:
            line += f"   against {best['against', name]:6.3f} s   ratio {best['against', name] / best['this tree', name]:.2f}x"
        print(line)
    help_s = best["this tree", "pneusid --help"]
    verdict = "meets" if help_s <= TARGET_HELP_S else "MISSES"
    print(f"pneusid --help   best of {args.repeat}: {help_s:.3f} s   target {TARGET_HELP_S:.2f} s   {verdict} "
          f"(ratio target/actual {TARGET_HELP_S / help_s:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
