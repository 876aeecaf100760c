"""``pneusid run``: the whole pipeline, notebooks in order, into a report folder."""

from __future__ import annotations

import argparse

__all__ = ["HELP", "MAX_TIMEOUT_S", "register"]

HELP = "execute the ordered notebooks headless and write the report"

#: Longest per-cell time limit: a day (the slowest cell takes seconds).
MAX_TIMEOUT_S = 86_400.0


def register(subparsers) -> None:
    """Add the ``run`` subcommand to `subparsers` (argparse sub-parsers action)."""
    p = subparsers.add_parser(
        "run",
        help=HELP,
        description="Execute notebooks/NN_*.ipynb in order on a folder of raw logs and write the report. "
        "Works from any folder: the notebooks and the shipped logs are found from the package. The run "
        "stops at the notebook whose model is rejected by identification or whose design is unsafe, "
        "naming the stage and the reasons, unless --keep-going (then every page is bannered 'not fit "
        "for the target').",
    )
    p.add_argument("--data", default=None,
                   help="folder of raw logs with manifest.json (read only; default: the shipped logs)")
    p.add_argument("--out", default="reports",
                   help="report folder (created if needed; never inside a data folder)")
    p.add_argument("--notebooks", default=None,
                   help="folder of the ordered notebooks (default: the repository's notebooks/)")
    p.add_argument("--keep-going", action="store_true",
                   help="finish on a rejected model or an unsafe design, every page bannered")
    p.add_argument("--jobs", type=int, default=2,
                   help="kernels at once: 1 runs every notebook in turn, 2 (default) runs 01 and 05 (which read "
                        "no other notebook's files) and then 07 (once 03 has written the design) beside the "
                        "chain 02-03-04-06")
    p.add_argument("--timeout", type=float, default=600.0,
                   help=f"per-cell time limit, s, 0 < TIMEOUT <= {MAX_TIMEOUT_S:g} (default %(default)g)")
    p.add_argument("--rig", default=None, metavar="RIG.json",
                   help="rig file the load cases run on (pneusid rig calibrate); default: the shipped "
                        "twin calibrated to the paper's Tables 2-4")
    p.add_argument(
        "--set", action="append", default=[], metavar="NOTEBOOK.NAME=VALUE", dest="overrides",
        help="override a parameter of a notebook's first cell, e.g. --set 03_pfc_o_tuning.CHOSEN_LAM=0.9 "
        "(VALUE is a Python literal; unknown notebooks and names are refused)",
    )
    p.set_defaults(func=_run)


def _overrides(items: list[str]) -> dict[str, dict[str, object]]:
    import ast

    from pneusid.errors import PipelineError

    out: dict[str, dict[str, object]] = {}
    for item in items:
        target, sep, text = item.partition("=")
        notebook, dot, name = target.partition(".")
        if not (sep and dot and notebook and name):
            raise PipelineError(f"--set {item!r}: expected NOTEBOOK.NAME=VALUE, e.g. 03_pfc_o_tuning.CHOSEN_LAM=0.9")
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            raise PipelineError(f"--set {item!r}: VALUE {text!r} is not a Python literal") from None
        out.setdefault(notebook, {})[name] = value
    return out


def _run(args: argparse.Namespace) -> int:
    from pneusid import _validate as v
    from pneusid._files import check_output_folder
    from pneusid.pipeline import run_pipeline

    timeout_s = v.positive(args.timeout, "--timeout", maximum=MAX_TIMEOUT_S)
    check_output_folder(args.out, name="--out")
    run_pipeline(
        notebooks_dir=args.notebooks,
        data_dir=args.data,
        report_dir=args.out,
        timeout_s=timeout_s,
        progress=lambda line: print(line, flush=True),
        parameters=_overrides(args.overrides),
        rig_file=args.rig,
        keep_going=args.keep_going,
        jobs=v.integer(args.jobs, "--jobs", minimum=1, maximum=2),
    )
    return 0
