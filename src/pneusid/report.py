"""Write the report: figures, tables and ``index.html``, all atomically.

The notebooks call :func:`save_figure` and :func:`save_table`; the pipeline ends
with :func:`write_index`, which links every file of the report folder and opens
with a one-paragraph summary computed from the files themselves (the model JSON,
the gains JSON and the load-case table), so it cannot drift from them.
"""

from __future__ import annotations

import html
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pneusid._files import atomic_path, atomic_write_text

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "MODEL_FILE",
    "GAINS_FILE",
    "LOAD_CASES_STEM",
    "REPRODUCTION_STEM",
    "SIMULATED_TAG",
    "ReportSummary",
    "save_figure",
    "save_table",
    "summarise",
    "write_index",
]

#: File names inside the report folder that the notebooks and the index share.
MODEL_FILE = "model.json"
GAINS_FILE = "gains.json"
LOAD_CASES_STEM = "load_cases"
REPRODUCTION_STEM = "reproduction"
#: Appended to every title of a figure or table whose data came from the simulator.
SIMULATED_TAG = "[simulated]"


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG atomically and return the path."""
    target = Path(path)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight")
    return target


def save_table(df: "pd.DataFrame", report_dir: str | os.PathLike, stem: str) -> tuple[Path, Path]:
    """Write a table as ``<stem>.csv`` and ``<stem>.json`` (records) atomically.

    Returns
    -------
    (csv_path, json_path) : tuple of Path
    """
    folder = Path(report_dir)
    csv_path = atomic_write_text(folder / f"{stem}.csv", df.to_csv(index=False))
    records = json.loads(df.to_json(orient="records", double_precision=15))
    json_path = atomic_write_text(folder / f"{stem}.json", json.dumps(records, indent=2) + "\n")
    return csv_path, json_path


@dataclass(frozen=True)
class ReportSummary:
    """The numbers the index page opens with, read from the report's own files."""

    fit_percent: float | None
    model_structure: str | None
    lam: float | None
    n1: int | None
    worst_case: str | None
    worst_iae_mm_s: float | None
    simulated: bool

    def sentence(self) -> str:
        """The summary paragraph, in plain words."""
        parts = []
        if self.fit_percent is not None:
            parts.append(
                f"The identified ARX{self.model_structure or ''} model reproduces the validation run "
                f"with a free-run fit of {self.fit_percent:.1f} %."
            )
        if self.lam is not None:
            parts.append(f"The tuned PFC-O uses λ = {self.lam:.2f} and coincidence point n1 = {self.n1}.")
        if self.worst_case is not None:
            from pneusid.loadcases import METRIC_OPTIONS
            from pneusid.metrics import format_metric

            iae = format_metric("iae_mm_s", self.worst_iae_mm_s, options=METRIC_OPTIONS)
            parts.append(f"The worst load case is {self.worst_case}: IAE {iae}.")
        if self.simulated:
            parts.append("All rig results in this report come from the simulated rig, not a measured one.")
        return " ".join(parts) or "No results were found in this report folder."


def summarise(report_dir: str | os.PathLike) -> ReportSummary:
    """Read the summary numbers from the model, gains and load-case files."""
    folder = Path(report_dir)
    fit = structure = lam = n1 = worst = worst_iae = None
    simulated = False
    model_path = folder / MODEL_FILE
    if model_path.exists():
        from pneusid.modelfile import read_model

        model = read_model(model_path)
        fit = model.fit_percent  # validation_fit_percent, else estimation_ (model files version 2)
        structure = f"({model.na},{model.nb},{model.nk})"
        simulated = simulated or "simulated" in json.dumps(model.provenance)
    gains_path = folder / GAINS_FILE
    if gains_path.exists():
        from pneusid.gains import read_gains

        gains = read_gains(gains_path)
        lam, n1 = float(gains.design.lam), int(gains.design.n1)
    cases_path = folder / f"{LOAD_CASES_STEM}.csv"
    if cases_path.exists():
        import pandas as pd

        cases = pd.read_csv(cases_path)
        single = cases[cases["profile"] == "single-step"] if "profile" in cases else cases
        row = single.loc[single["iae_mm_s"].idxmax()]
        worst = f"{row['load_kg']:g} kg {row['orientation']}"
        worst_iae = float(row["iae_mm_s"])
        simulated = simulated or bool((cases.get("provenance", pd.Series(dtype=str)) == "simulated").any())
    return ReportSummary(
        fit_percent=None if fit is None else float(fit),
        model_structure=structure,
        lam=lam,
        n1=n1,
        worst_case=worst,
        worst_iae_mm_s=worst_iae,
        simulated=simulated,
    )


def _link_list(folder: Path, files: list[Path]) -> str:
    items = []
    for f in files:
        rel = f.relative_to(folder).as_posix()
        items.append(f'<li><a href="{html.escape(rel)}">{html.escape(rel)}</a> '
                     f'<small>({f.stat().st_size:,} bytes)</small></li>')
    return "<ul>\n" + "\n".join(items) + "\n</ul>"


def write_index(report_dir: str | os.PathLike, *, notebooks=()) -> Path:
    """Write ``index.html`` linking every file of the report, summary first.

    Parameters
    ----------
    report_dir : path-like
        The report folder.
    notebooks : sequence of pneusid.pipeline.NotebookRun, keyword-only
        Executed notebooks, listed first with their run time.

    Returns
    -------
    Path
        The index file.
    """
    folder = Path(report_dir)
    summary = summarise(folder)
    index = folder / "index.html"
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p != index and not p.name.startswith("."))
    nb_html = {Path(run.html_path).resolve() for run in notebooks}
    nb_items = "\n".join(
        f'<li><a href="{html.escape(Path(run.html_path).relative_to(folder).as_posix())}">{html.escape(run.name)}</a>'
        f" <small>(executed in {run.seconds:.1f} s)</small></li>"
        for run in notebooks
    )
    groups = {
        "Tables": [f for f in files if f.suffix in {".csv", ".json"} and f.parent == folder],
        "Figures": [f for f in files if f.suffix == ".png"],
        # every file under runs/, at any depth (one run folder per producing notebook)
        "Runs (raw-log format)": [f for f in files if "runs" in f.relative_to(folder).parts[:-1]],
        "Other files": [],
    }
    listed = {f for g in groups.values() for f in g} | nb_html
    groups["Other files"] = [f for f in files if f not in listed and f.resolve() not in nb_html]
    sections = "".join(
        f"<h2>{html.escape(title)}</h2>\n{_link_list(folder, items)}\n" for title, items in groups.items() if items
    )
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>pneusid report</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}}
.sim{{background:#fff3cd;padding:.5em;border:1px solid #e0c36c}}</style></head>
<body>
<h1>pneusid report</h1>
<p class="summary">{html.escape(summary.sentence())}</p>
{'<p class="sim">Simulated results are labelled ' + html.escape(SIMULATED_TAG) + ' on every figure and table.</p>' if summary.simulated else ''}
<h2>Notebooks</h2>
<ul>
{nb_items}
</ul>
{sections}
</body></html>
"""
    return atomic_write_text(index, page)
