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
    p.add_argument("--rig", default=None, metavar="RIG.json",
                   help="rig file the load cases run on (pneusid rig calibrate); default: the shipped "
                        "twin calibrated to the paper's Tables 2-4")
    p.add_argument(
        "--set", action="append", default=[], metavar="NOTEBOOK.NAME=VALUE", dest="overrides",
        help="override a notebook parameter, e.g. --set 03_pfc_o_tuning.CHOSEN_LAM=0.9 (VALUE is a Python literal)",
    )
    p.set_defaults(func=_run)


def _overrides(items: list[str]) -> dict[str, dict[str, object]]:
    import ast

    from pneusid.pipeline import PipelineError

    out: dict[str, dict[str, object]] = {}
    for item in items:
        target, sep, text = item.partition("=")
        notebook, dot, name = target.partition(".")
        if not (sep and dot and notebook and name):
            raise PipelineError(f"--set {item!r}: expected NOTEBOOK.NAME=VALUE, e.g. 03_pfc_o_tuning.CHOSEN_LAM=0.9")
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            raise PipelineError(f"--set {item!r}: VALUE {text!r} is not a Python literal") from None
        out.setdefault(notebook, {})[name] = value
    return out


def _run(args: argparse.Namespace) -> int:
    from pneusid.pipeline import run_pipeline

    run_pipeline(
        notebooks_dir=args.notebooks,
        data_dir=args.data,
        report_dir=args.out,
        short=args.short,
        timeout_s=args.timeout,
        progress=lambda line: print(line, flush=True),
        parameters=_overrides(args.overrides),
        rig_file=args.rig,
    )
    return 0
