"""``pneusid run``: the whole pipeline, notebooks in order, into a report folder."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run",
        help="execute the ordered notebooks headless and write the report",
        description="Execute notebooks/NN_*.ipynb in order on a folder of raw logs and write the report.",
    )
    p.add_argument("--data", default="data/experiments", help="folder of raw logs with manifest.json (read only)")
    p.add_argument("--out", default="reports", help="report folder (created if needed)")
    p.add_argument("--notebooks", default="notebooks", help="folder of the ordered notebooks")
    p.add_argument("--short", action="store_true", help="shorten simulation horizons (CI); no stage is skipped")
    p.add_argument("--timeout", type=float, default=600.0, help="per-cell time limit in seconds")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from pneusid.pipeline import run_pipeline

    run_pipeline(
        notebooks_dir=args.notebooks,
        data_dir=args.data,
        report_dir=args.out,
        short=args.short,
        timeout_s=args.timeout,
        progress=lambda line: print(line, flush=True),
    )
    return 0
