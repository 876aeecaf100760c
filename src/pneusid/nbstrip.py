"""Keep committed notebooks reviewable: strip outputs except the checked cells.

A cell tagged ``keep_output`` holds a small text output that nbval compares
(``# NBVAL_CHECK_OUTPUT``); every other output is removed before commit.
``python -m pneusid.nbstrip notebooks/*.ipynb`` strips in place (atomically);
``--check`` only reports, exiting 1 when a notebook carries stray output.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from pneusid._files import atomic_write_text

__all__ = ["KEEP_TAG", "stray_outputs", "strip_outputs"]

KEEP_TAG = "keep_output"


def _keeps(cell) -> bool:
    return KEEP_TAG in cell.get("metadata", {}).get("tags", [])


def stray_outputs(path: str | os.PathLike) -> list[int]:
    """Indices of code cells that carry outputs, execution counts or execution
    timestamps (``metadata.execution``) but are not kept."""
    # the notebook extra (nbformat, nbclient, nbconvert, jupyter): the core library imports without it
    import nbformat

    nb = nbformat.read(path, as_version=4)
    return [
        i
        for i, cell in enumerate(nb.cells)
        if cell.cell_type == "code"
        and (
            (not _keeps(cell) and (cell.outputs or cell.execution_count))
            or "execution" in cell.get("metadata", {})
        )
    ]


def strip_outputs(path: str | os.PathLike) -> bool:
    """Strip stray outputs in place; return True if the file changed."""
    # the notebook extra (nbformat, nbclient, nbconvert, jupyter): the core library imports without it
    import nbformat

    nb = nbformat.read(path, as_version=4)
    changed = False
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        if "execution" in cell.get("metadata", {}):
            # Per-run timestamps: noise in every diff.
            del cell.metadata["execution"]
            changed = True
        if _keeps(cell):
            # Keep only plain-text stream/result output: images would bloat diffs.
            kept = [o for o in cell.outputs if o.get("output_type") == "stream"
                    or "text/plain" in o.get("data", {})]
            for o in kept:
                if "data" in o:
                    o["data"] = {"text/plain": o["data"]["text/plain"]}
                    o["metadata"] = {}
            if kept != cell.outputs:
                cell.outputs, changed = kept, True
            continue
        if cell.outputs or cell.execution_count:
            cell.outputs, cell.execution_count, changed = [], None, True
    if changed:
        atomic_write_text(path, nbformat.writes(nb) + "\n")
    return changed


if __name__ == "__main__":  # pragma: no cover
    # the command line (src/pneusid/cli/nbstrip.py) reports what it stripped; this module does not print
    from pneusid.cli.nbstrip import main

    sys.exit(main())
