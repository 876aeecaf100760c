"""Write the report: figures, tables and ``index.html``, all atomically.

The notebooks call :func:`save_figure` and :func:`save_table`; the pipeline ends
with :func:`write_index`, the document an engineer signs off: computed from the
report's own files (the model JSON, the gains JSON, the tables the notebooks
wrote), so it cannot drift from them, self-contained (figures beside it, no
network), with the sections

- ``id="verdict"``: one card per stage -- model, design, load cases -- green,
  amber or red with the reasons (:data:`CARD_RULES` states the thresholds);
- ``id="model"``: structure, coefficients with standard deviations, poles and
  zeros, fit, FPE, AIC, the compare, resid and order-selection figures;
- ``id="design"``: λ, n1, K, β, the observer, the closed-loop poles, the
  margins and Ms, the λ/n1 map and why this design (the rule, the best
  alternatives with their IAE and margins);
- ``id="load-cases"``: the step responses, our table beside the paper's
  Tables 2-4 with the difference per cell, the u chatter after settling, the
  PI baseline on the same rig, the loading effects;
- ``id="paper"``: Table 1 and the poles, ours against the paper's, each cell
  reproduced / differs / unexplained with its reason, and the loading-effect ratios;

then links to the notebook pages (code-hidden and full), the gains, the C
header, the closed-loop logs and every other file.
"""

from __future__ import annotations

import html
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pneusid._files import atomic_write_text, save_figure, sha256_of, write_json_document

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "MODEL_FILE",
    "GAINS_FILE",
    "HEADER_FILE",
    "LOAD_CASES_STEM",
    "PI_BASELINE_STEM",
    "LOADING_EFFECTS_STEM",
    "DESIGN_ALTERNATIVES_STEM",
    "STRUCTURE_RANKING_STEM",
    "LOAD_CASES_CONDITIONS_FILE",
    "MEASURED_RUNS_STEM",
    "MEASURED_ERRORS_STEM",
    "REPRODUCTION_STEM",
    "ROBUST_DESIGNS_STEM",
    "ROBUST_TARGETS_STEM",
    "ROBUST_TARGET_DRAWS_STEM",
    "ROBUST_STUDY_FILE",
    "FIGURES",
    "CARD_RULES",
    "SIMULATED_TAG",
    "model_verdict",
    "ReportSummary",
    "save_figure",
    "save_table",
    "summarise",
    "write_index",
]

#: File names inside the report folder that the notebooks and the index share.
MODEL_FILE = "model.json"
GAINS_FILE = "gains.json"
HEADER_FILE = "pfco_gains.h"
LOAD_CASES_STEM = "load_cases"
PI_BASELINE_STEM = "load_cases_pi"
LOADING_EFFECTS_STEM = "loading_effects"
DESIGN_ALTERNATIVES_STEM = "design_alternatives"
#: Notebook 02: every structure's kept model on the same data, ranked (a column says by which rule).
STRUCTURE_RANKING_STEM = "structure_ranking"
LOAD_CASES_CONDITIONS_FILE = "load_cases_conditions.json"
#: Notebook 04: the measured closed-loop runs of the data folder beside the twin's and the
#: model's prediction (:mod:`pneusid.checkrun`): step metrics side by side, and the position
#: and command differences per run and prediction (with the run's figure).
MEASURED_RUNS_STEM = "measured_runs"
MEASURED_ERRORS_STEM = "measured_runs_errors"
REPRODUCTION_STEM = "reproduction"
#: Notebook 07: every load case for the four designs (paper rule, robust, offset-free robust, PI),
#: the robust and offset-free designs' targets computed from it, and the reduced study's settings.
ROBUST_DESIGNS_STEM = "robust_designs"
ROBUST_TARGETS_STEM = "robust_targets"
ROBUST_TARGET_DRAWS_STEM = "robust_target_draws"
ROBUST_STUDY_FILE = "robust_study.json"
#: The figures the notebooks write under ``figures/`` that the index shows, by role.
FIGURES = {
    "order": "02_order_selection.png", "compare": "02_validation.png", "resid": "02_residuals.png",
    "compare_all": "02_compare_all.png",
    "grid": "03_lambda_n1_grid.png", "poles": "03_poles.png", "model_step": "03_step_pfco_vs_pi.png",
    "responses": "04_responses.png", "force": "04_force_multi_step.png",
    "table1": "05_table1_responses.png", "robust": "07_robust_iae.png",
}
#: The thresholds of the verdict cards (amber and red), stated in the report.
CARD_RULES = {
    "ms_amber": 2.0,            # Ms above the usual bound (pneusid.robustness.MS_GUIDELINE)
    "delay_margin_amber": 1.0,  # less than one sample of delay tolerated
    "paper_diff_amber_percent": 20.0,  # a load-case IAE or rise time beyond ±20 % of the paper's (the twin's calibration tolerance)
    "chatter_amber": 10,        # sign changes of u after settling in one single-step run
}
#: Appended to every title of a figure or table whose data came from the simulator.
SIMULATED_TAG = "[simulated]"


def save_table(df: "pd.DataFrame", report_dir: str | os.PathLike, stem: str) -> tuple[Path, Path]:
    """Write a table as ``<stem>.csv`` and ``<stem>.json`` (records) atomically.

    Returns
    -------
    (csv_path, json_path) : tuple of Path
    """
    folder = Path(report_dir)
    csv_path = atomic_write_text(folder / f"{stem}.csv", df.to_csv(index=False))
    records = json.loads(df.to_json(orient="records", double_precision=15))
    json_path = write_json_document(folder / f"{stem}.json", records)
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
    design_safe: bool | None = None

    def sentence(self) -> str:
        """The summary paragraph, in plain words."""
        parts = []
        if self.fit_percent is not None:
            parts.append(
                f"The identified model{f' ({self.model_structure})' if self.model_structure else ''} reproduces the validation run "
                f"with a free-run fit of {self.fit_percent:.1f} %."
            )
        if self.lam is not None:
            parts.append(f"The tuned PFC-O uses λ = {self.lam:.2f} and coincidence point n1 = {self.n1}.")
            if self.design_safe is False:
                parts.append("The design gate found this design UNSAFE: it must not reach the target.")
        if self.worst_case is not None:
            # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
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
    fit = structure = lam = n1 = worst = worst_iae = safe = None
    simulated = False
    model_path = folder / MODEL_FILE
    if model_path.exists():
        # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
        from pneusid.ident.modelfile import read_model

        model = read_model(model_path)
        fit = model.fit_percent  # validation_fit_percent, else estimation_ (model files version 2)
        structure = model.label  # the chosen structure, as the comparison table names it
        simulated = simulated or "simulated" in json.dumps(model.provenance)
    gains_path = folder / GAINS_FILE
    if gains_path.exists():
        # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
        from pneusid.gains import read_gains

        gains = read_gains(gains_path)
        lam, n1 = float(gains.design.lam), int(gains.design.n1)
        safe = gains.safe
    cases_path = folder / f"{LOAD_CASES_STEM}.csv"
    if cases_path.exists():
        # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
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
        design_safe=safe,
    )


def _link_list(folder: Path, files: list[Path]) -> str:
    items = []
    for f in files:
        rel = f.relative_to(folder).as_posix()
        items.append(f'<li><a href="{html.escape(rel)}">{html.escape(rel)}</a> '
                     f'<small>({f.stat().st_size:,} bytes)</small></li>')
    return "<ul>\n" + "\n".join(items) + "\n</ul>"


def model_verdict(path: str | os.PathLike) -> tuple[str | None, tuple]:
    """The identification verdict of a model file: ``(status, reasons)``.

    ``status`` is "accept", "caution" or "reject" (the ``"verdict"`` block of
    ``model.json``), or None when the file carries none.

    Examples
    --------
    >>> import json, tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "model.json"
    >>> _ = p.write_text(json.dumps({"verdict": {"status": "reject", "reasons": ["fit 45.6 %"]}}))
    >>> model_verdict(p)
    ('reject', ('fit 45.6 %',))
    """
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8-sig"))
    except (OSError, ValueError):
        return None, ()
    verdict = doc.get("verdict") if isinstance(doc, dict) else None
    if not isinstance(verdict, dict) or verdict.get("status") in (None, "unknown"):
        return None, ()
    return str(verdict["status"]), tuple(str(r) for r in verdict.get("reasons", []) or [])


# ------------------------------------------------------------------ the document
_CSS = """body{font-family:sans-serif;max-width:72em;margin:1.5em auto;line-height:1.4;padding:0 1em}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}td,th{border:1px solid #bbb;padding:.2em .5em;text-align:right}
th{background:#f0f0f0}td.l,th.l{text-align:left}.sim{background:#fff3cd;padding:.5em;border:1px solid #e0c36c}
.cards{display:flex;gap:1em;flex-wrap:wrap}.card{flex:1;min-width:16em;border-radius:6px;padding:.6em 1em;border:2px solid}
.green{background:#e6f4ea;border-color:#1e8e3e}.amber{background:#fef7e0;border-color:#f9ab00}
.red{background:#fce8e6;border-color:#d93025}.grey{background:#f1f3f4;border-color:#9aa0a6}
.banner{background:#b00020;color:#fff;padding:.6em 1em;font-weight:bold}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.85em;color:#444}
.missing{color:#a00}.reproduced{background:#e6f4ea}.differs{background:#fef7e0}.unexplained{background:#fce8e6}"""


def _e(x) -> str:
    return html.escape(str(x))


def _num(x, fmt: str = ".4g", none: str = "–") -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return _e(x)
    if v != v:
        return none
    if v in (float("inf"), float("-inf")):
        return "inf"
    return format(v, fmt)


def _pole(p) -> str:
    p = complex(*p) if isinstance(p, (list, tuple)) else complex(p)
    return f"{p.real:.4f}" if abs(p.imag) < 5e-5 else f"{p.real:.4f}{p.imag:+.4f}j"


def _rows(header, rows, *, left=1) -> str:
    """A small HTML table: `header` (names), `rows` (already formatted strings)."""
    th = "".join(f'<th class="{"l" if i < left else ""}">{_e(h)}</th>' for i, h in enumerate(header))
    body = "".join("<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{c}</td>' for i, c in enumerate(r))
                   + "</tr>\n" for r in rows)
    return f"<table><tr>{th}</tr>\n{body}</table>"


class _Doc:
    """What the index is built from: the report folder's files of this run."""

    def __init__(self, folder: Path, since_epoch: float | None):
        self.folder = folder
        self.since = since_epoch

    def path(self, name: str) -> Path | None:
        p = self.folder / name
        if not p.is_file():
            return None
        if self.since is not None and p.stat().st_mtime < self.since - 1e-3:
            return None  # from an earlier run: not this report's
        return p

    def table(self, stem: str):
        # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
        import pandas as pd

        p = self.path(f"{stem}.csv")
        return None if p is None else pd.read_csv(p)

    def figure(self, role: str, caption: str) -> str:
        name = f"figures/{FIGURES[role]}"
        if self.path(name) is None:
            return f'<p class="missing">Figure {_e(FIGURES[role])} was not produced in this run.</p>'
        return (f'<figure><img src="{_e(name)}" alt="{_e(caption)}">'
                f"<figcaption>{_e(caption)}</figcaption></figure>")


def _card(title: str, colour: str, lines) -> str:
    items = "".join(f"<li>{_e(x)}</li>" for x in lines)
    word = {"green": "fit", "amber": "caution", "red": "NOT fit for the target", "grey": "not run"}[colour]
    return f'<div class="card {colour}"><h3>{_e(title)}: {word}</h3><ul>{items}</ul></div>'


def _model_card(doc: _Doc):
    p = doc.path(MODEL_FILE)
    if p is None:
        return "grey", ["no model.json from this run"]
    # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
    from pneusid.ident.modelfile import read_model

    status, reasons = model_verdict(p)
    figs = read_model(p).figures
    lines = list(reasons)
    if "fit_percent" in figs and figs["fit_percent"] is not None:
        lines.append(f"free-run fit {float(figs['fit_percent']):.1f} % on the {figs.get('data', 'validation')} data")
    for key, label in (("residual_whiteness_pass", "residual whiteness (99 %)"),
                       ("residual_independence_pass", "input-residual independence (99 %)")):
        if key in figs:
            lines.append(f"{label}: {'pass' if figs[key] else 'fail'}")
    if status is None:
        lines.insert(0, "model.json carries no identification verdict")
        return "amber", lines
    lines.insert(0, f"identification verdict: {status}")
    return {"accept": "green", "caution": "amber", "reject": "red"}[status], lines


def _design_card(doc: _Doc, gains):
    if gains is None:
        return "grey", ["no gains.json from this run"]
    lines = [f"design gate: {gains.verdict.status}"] + list(gains.verdict.reasons)
    m = gains.robustness.get("pfc-o")
    colour = "green" if gains.safe else "red"
    if m is not None:
        lines.append("PFC-O loop: " + m.text())
        if gains.safe and (m.ms > CARD_RULES["ms_amber"] or m.delay_margin_samples < CARD_RULES["delay_margin_amber"]):
            colour = "amber"
            if m.ms > CARD_RULES["ms_amber"]:
                lines.append(f"Ms {m.ms:.2f} above {CARD_RULES['ms_amber']:g}")
            if m.delay_margin_samples < CARD_RULES["delay_margin_amber"]:
                lines.append(f"delay margin {m.delay_margin_samples:.2f} samples: less than one sample of "
                             "extra delay destabilises the loop")
    return colour, lines


def _load_card(doc: _Doc):
    t = doc.table(LOAD_CASES_STEM)
    if t is None:
        return "grey", ["no load-case table from this run"]
    colour, lines = "green", []
    single = t[t["profile"] == "single-step"] if "profile" in t else t
    worst = single.loc[single["iae_mm_s"].idxmax()]
    lines.append(f"worst case {worst['load_kg']:g} kg {worst['orientation']}: IAE {worst['iae_mm_s']:.1f} mm·s")
    if "rise_time_s" in single:
        for r in single[single["rise_time_s"].isna()].itertuples():
            colour = "red"
            lines.append(f"{r.load_kg:g} kg {r.orientation}: the rod never reached the setpoint (no rise)")
    if "settling_time_s" in single:
        for r in single[single["settling_time_s"].isna() & single["rise_time_s"].notna()].itertuples():
            colour = "amber" if colour == "green" else colour
            lines.append(f"{r.load_kg:g} kg {r.orientation}: not settled in the ±2 % band by the end of the run "
                         f"(steady-state error {r.steady_state_error_percent:.2f} %)")
    if "u_sign_changes_settled" in single:
        chat = single[single["u_sign_changes_settled"] > CARD_RULES["chatter_amber"]]
        if len(chat):
            colour = "amber" if colour == "green" else colour
            lines += [f"{r.load_kg:g} kg {r.orientation}: u chatters after settling "
                      f"({r.u_sign_changes_settled:.0f} sign changes, RMS {r.u_rms_settled_pwm:.1f} PWM counts)"
                      for r in chat.itertuples()]
    for metric, label in (("iae_mm_s", "IAE"), ("rise_time_s", "rise time")):
        if f"paper_{metric}" not in single:
            continue
        rel = 100 * (single[metric] - single[f"paper_{metric}"]) / single[f"paper_{metric}"]
        off = single[rel.abs() > CARD_RULES["paper_diff_amber_percent"]]
        if len(off):
            colour = "amber" if colour == "green" else colour
            lines += [f"{r.load_kg:g} kg {r.orientation}: {label} {d:+.0f} % from the paper's"
                      for r, d in zip(off.itertuples(), rel[off.index])]
    return colour, lines


def _coefficients(doc: _Doc, model, data_dir) -> str:
    """a and b with their standard deviations, recomputed by :func:`pneusid.ident.regression.arx`
    from the very logs the model file names (their SHA-256 checked); said plainly when
    that is not possible."""
    # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
    from pneusid.ident import arx
    from pneusid.logs import find_run

    prov, figs = model.provenance, model.figures
    if model.parameters is not None:  # a version-2 model file stores its estimate with standard deviations
        p = model.parameters
        rows = [[_e(n), _num(x, ".6g"), _num(sd, ".3g"), _num(abs(sd / x) * 100 if x else float("nan"), ".1f")]
                for n, x, sd in zip(p["names"], p["values"], p["std"])]
        note = (f"Parameters of the {model.structure} estimate and their standard deviations (sqrt of the "
                "diagonal of its covariance), as the model file stores them.")
        return _rows(["parameter", "value", "std. dev.", "rel. %"], rows) + f"<p><small>{_e(note)}</small></p>"
    std = None
    why = "the model file does not name its estimation and validation runs"
    if data_dir is not None and prov.get("estimation_run"):
        try:
            est = find_run(prov["estimation_run"], data_dir)
            val = find_run(prov["validation_run"], data_dir) if prov.get("validation_run") else None
            hashes = {e.get("file"): e.get("sha256") for e in prov.get("logs", [])}
            for log in (est, val):
                if log is not None and hashes.get(Path(log.path).name) not in (None, sha256_of(log.path)):
                    raise ValueError(f"{Path(log.path).name} is not the log the model was estimated from")
            detrend = figs.get("detrend")
            fit = arx(est, na=model.na, nb=model.nb, nk=model.nk,
                      detrend=None if detrend in (None, "none") else detrend, validation=val)
            if np.allclose(fit.a, model.a, rtol=1e-9, atol=1e-12) and np.allclose(fit.b, model.b, rtol=1e-9, atol=1e-15):
                std = fit.std_errors
            else:
                why = "re-estimating from the logs does not give the stored coefficients"
        except Exception as exc:  # noqa: BLE001 - said in the report, never hidden
            why = f"the logs could not be re-read ({type(exc).__name__}: {exc})"
    names = [f"a{i}" for i in range(1, model.na + 1)] + [f"b{i}" for i in range(1, model.nb + 1)]
    values = list(model.a[1:]) + list(model.b[model.nk:])
    rows = [[_e(n), _num(x, ".6g"), "–" if std is None else _num(sd, ".3g"),
             "–" if std is None else _num(abs(sd / x) * 100 if x else float("nan"), ".1f")]
            for n, x, sd in zip(names, values, [None] * len(values) if std is None else std)]
    note = ("Standard deviations: sqrt of the diagonal of the ARX covariance σ²(ΦᵀΦ)⁻¹, recomputed with "
            "pneusid.ident.regression.arx from the logs the model file names (SHA-256 checked)."
            if std is not None else f"Standard deviations not shown: {why}.")
    return _rows(["coefficient", "value", "std. dev.", "rel. %"], rows) + f"<p><small>{_e(note)}</small></p>"


def _model_section(doc: _Doc, data_dir) -> str:
    p = doc.path(MODEL_FILE)
    if p is None:
        return "<p>No model was identified in this run.</p>"
    # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
    from pneusid.ident.modelfile import read_model

    m = read_model(p)
    f = m.figures
    fig_rows = [[_e(label), _num(f.get(key), fmt)] for key, label, fmt in (
        ("validation_fit_percent", "free-run fit %, validation data (MATLAB compare)", ".1f"),
        ("estimation_fit_percent", "free-run fit %, estimation data", ".1f"),
        ("validation_prediction_fit_percent", "1-step prediction fit %, validation data", ".1f"),
        ("fit_percent", "free-run fit % (MATLAB compare)", ".1f"),
        ("prediction_fit_percent", "1-step prediction fit %", ".1f"),
        ("estimation_loss", "loss V, estimation data (mm²)", ".4g"),
        ("estimation_fpe", "FPE, estimation data (mm²)", ".4g"),
        ("validation_fpe", "FPE, validation data (mm²)", ".4g"),
        ("validation_aic", "AIC (raw), validation data", ".5g"),
        ("fpe", f"FPE, {f.get('data', 'validation')} data (mm²)", ".4g"),
        ("aic", f"AIC (raw), {f.get('data', 'validation')} data", ".5g"),
    ) if key in f]
    for key, label in (("validation_residual_whiteness_pass", "residual whiteness, 99 % bands (MATLAB resid)"),
                       ("validation_residual_independence_pass", "input-residual independence, 99 % bands"),
                       ("residual_whiteness_pass", "residual whiteness, 99 % band (MATLAB resid)"),
                       ("residual_independence_pass", "input-residual independence, 99 % band")):
        if key in f:
            fig_rows.append([_e(label), "pass" if f[key] else "fail"])
    structure = m.structure + (", integrator imposed" if m.integrator else "")
    if m.nonlinearity is not None:
        structure += (f", input map: gain {m.nonlinearity.gain_positive:.4g} extending, "
                      f"{m.nonlinearity.gain_negative:.4g} retracting")
    return (
        f"<p>{_e(structure)} (na={m.na}, nb={m.nb}, nk={m.nk}), verdict {_e(m.verdict.status)}, "
        f"Ts = {m.ts_s:g} s, u in {_e(m.input_unit)}, y in "
        f"{_e(m.output_unit)}; detrend {_e(f.get('detrend', 'none'))}; estimated from "
        f"{_e(', '.join(e.get('file', '?') for e in m.provenance.get('logs', [])) or 'unnamed logs')}.</p>"
        + _coefficients(doc, m, data_dir)
        + f"<p>Poles: {_e(', '.join(_pole(x) for x in m.poles))} (stable: {'yes' if m.stable else 'no'}); "
        f"zeros: {_e(', '.join(_pole(x) for x in m.zeros))}.</p>"
        + _rows(["figure", "value"], fig_rows)
        + doc.figure("compare", "MATLAB compare: measured vs free-run simulated output on the validation run")
        + doc.figure("resid", "MATLAB resid: residual auto-correlation and input-residual cross-correlation, 99 % bands")
        + doc.figure("order", "Order selection (arxstruc/selstruc): validation loss and AIC against the number of parameters")
        + "<h3>Every structure, ranked on the same data</h3>" + _structure_ranking(doc, m.output_unit)
    )


def _structure_ranking(doc: _Doc, unit: str) -> str:
    t = doc.table(STRUCTURE_RANKING_STEM)
    if t is None:
        return "<p>Notebook 02 ranked no structures in this run.</p>"
    # the ident package: loaded by the part that needs it (report and pipeline load numpy only)
    from pneusid.ident.search import SEARCH_STRUCTURES

    rule = str(t["rule"].iloc[0]) if len(t) and "rule" in t else "?"
    rows = [[str(int(r.rank)), _e(r.structure), _e(r.orders), _num(r.validation_rmse, ".3g"),
             _num(r.validation_fit_percent, ".1f"), _num(r.fit_time_s, ".2f"), _e(r.verdict)] for r in t.itertuples()]
    left_out = [s for s in SEARCH_STRUCTURES if s not in set(t["structure"])]
    return (f"<p>Each structure's orders searched on the estimation run, the one of least free-run RMSE on the "
            f"validation run kept; ranked by <b>{_e(rule)}</b>.</p>"
            + _rows(["rank", "structure", "orders", f"validation RMSE ({unit})", "validation fit % (MATLAB compare)",
                     "fit time (s)", "verdict on the estimation data"], rows, left=3)
            + (f"<p>Not ranked in this run: {_e(', '.join(left_out))} (notebook 02 says why).</p>" if left_out else "")
            + doc.figure("compare_all", "Every structure's kept model: measured and free-run simulated output on the "
                                        "validation run"))


def _design_section(doc: _Doc, gains) -> str:
    if gains is None:
        return "<p>No design was exported in this run.</p>"
    # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
    from pneusid.metrics import DEFAULT_METRIC_OPTIONS

    d, o = gains.design, gains.observer
    vec = lambda a: ", ".join(f"{x:.6g}" for x in a)  # noqa: E731
    law = _rows(["quantity", "value"], [
        ["λ (eq. 7)", _num(d.lam, "g")], ["n1 (coincidence point)", str(d.n1)],
        ["K (eq. 12)", _e(vec(d.K))], ["β", _num(d.beta, ".6g")],
        ["closed-loop poles eig(A − BK)", _e(", ".join(_pole(x) for x in d.closed_loop_poles))],
        ["observer poles eig(A − Kob C)", _e(", ".join(_pole(x) for x in o.poles))],
        ["Kob (eq. 13)", _e(vec(o.Kob))], ["saturation", f"±{gains.u_limit:g} PWM counts"],
        ["design gate", _e(gains.verdict.status + ("" if gains.safe else ": " + "; ".join(gains.verdict.reasons)))],
    ])
    names = {"pfc-o": "PFC-O (compensator F(z) = K(zI − A + BK + Kob C)⁻¹Kob)", "state-feedback": "PFC, state measured"}
    margins = _rows(["loop at the plant input", "gain margin", "phase margin (°)", "delay margin (samples)", "Ms"], [
        [_e(names[loop]), _e("inf" if m.gain_margin == float("inf") else f"{m.gain_margin:.3g} ({m.gain_margin_db:+.1f} dB)"),
         _num(m.phase_margin_deg, ".1f"), _num(m.delay_margin_samples, ".2f"), _num(m.ms, ".3f")]
        for loop, m in gains.robustness.items()])
    why = _why_this_design(doc, gains)
    return (law + "<h3>Robustness (linear loop, saturation not included; pneusid.robustness)</h3>" + margins
            + doc.figure("grid", "λ/n1 grid: IAE of the saturated PFC-O 100 mm step (left; "
                         + DEFAULT_METRIC_OPTIONS.describe() + ") and |dominant pole − λ| of each design (right)")
            + doc.figure("poles", "Open-loop, closed-loop and observer poles in the z-plane")
            + "<h3>Why this design</h3>" + why)


def _why_this_design(doc: _Doc, gains) -> str:
    t = doc.table(DESIGN_ALTERNATIVES_STEM)
    if t is None:
        return "<p>Notebook 03 wrote no table of alternatives in this run.</p>"
    sel = t[t["role"] == "selected"]
    rule = str(sel["rule"].iloc[0]) if len(sel) and "rule" in t else "?"
    rows = [[_e(r.role), _num(r.lam, ".2f"), str(int(r.n1)), _num(r.iae_mm_s, ".1f"), _num(r.overshoot_percent, ".2f"),
             _e(_pole((r.dominant_pole_re, r.dominant_pole_im))), _num(r.ms, ".3f"), _num(r.gain_margin, ".3g"),
             _num(r.phase_margin_deg, ".1f"), _num(r.delay_margin_samples, ".2f"), _e(r.gate)]
            for r in t.itertuples()]
    return (f"<p>Selected by rule <b>{_e(rule)}</b>: {_e(str(sel['rule_text'].iloc[0]) if len(sel) else '')}</p>"
            + _rows(["design", "λ", "n1", "IAE (mm·s)", "overshoot %", "dominant pole", "Ms", "gain margin",
                     "phase margin (°)", "delay margin (samples)", "design gate"], rows)
            + "<p><small>IAE and overshoot of the saturated PFC-O step on the model (the grid's definitions: "
            + _e(_metric_text()) + ").</small></p>")


def _metric_text() -> str:
    # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
    from pneusid.metrics import DEFAULT_METRIC_OPTIONS

    return DEFAULT_METRIC_OPTIONS.describe()


_PAPER_CELLS = (("settling_time_s", "settling (s)", ".2f"), ("rise_time_s", "rise (s)", ".2f"),
                ("steady_state_error_percent", "ess (%)", ".2f"), ("iae_mm_s", "IAE (mm·s)", ".1f"))


def _load_section(doc: _Doc) -> str:
    t = doc.table(LOAD_CASES_STEM)
    if t is None:
        return "<p>No load cases were run in this run.</p>"
    cond = {}
    cp = doc.path(LOAD_CASES_CONDITIONS_FILE)
    if cp is not None:
        cond = json.loads(cp.read_text(encoding="utf-8"))
    rig_text = cond.get("rig_description") or "rig parameters as given"
    rig_name = _e(cond.get("rig_name", "the simulated rig"))
    tol = CARD_RULES["paper_diff_amber_percent"]
    verdict = _rig_verdict_html(cond.get("rig_verdict"))
    measured = _measured_html(doc)
    if measured:
        # runs of your rig: the section is theirs against the twin's prediction, then the twin's own
        # load cases without the paper's measurements (the paper section keeps those, as the paper's)
        head = (measured + f"<h3>The twin's load cases [simulated]</h3><p>Rig: <b>{rig_name}</b> — "
                f"{_e(rig_text)}.{verdict} The paper's Tables 2–4 are measurements on the paper's rig, not "
                "on yours: they stay in the section <a href=\"#paper\">The paper, reproduced</a>, labelled as "
                "the paper's.</p>")
        return head + _load_rest(doc, t, _load_table(t, paper=False))
    calibrated = ""
    if cond.get("rig_calibration_mode") == "step-indices":
        calibrated = (" <b>This twin was calibrated to the paper's Tables 2–4</b> (the IAE and rise time of "
                      "these very steps, not logs of a rig): agreement in those two columns is by construction, "
                      "settling time and steady-state error were not fitted.")
    head = (f"<p>Rig: <b>{rig_name}</b> — {_e(rig_text)}.{calibrated}{verdict} "
            f"The paper's numbers are measurements on its real rig (Tables 2–4); ours come from the "
            f"{'simulated' if (t.get('provenance') == 'simulated').all() else 'measured'} rig. Each cell is "
            f"marked <span class=\"reproduced\">reproduced</span> within ±{tol:g} % of the paper's (the "
            f"tolerance the twin was calibrated to) or <span class=\"differs\">differs</span>, with the difference and the % difference.</p>")
    return head + _load_rest(doc, t, _load_table(t, paper=True))


def _rig_verdict_html(verdict) -> str:
    """The calibration verdict of the twin (``rig.json``'s ``calibration.verdict``), or nothing when
    the rig file carries none (written before calibrations were judged, or never calibrated)."""
    if not verdict:
        return ""
    status = str(verdict.get("status", "unknown"))
    cls = {"accept": "reproduced", "caution": "differs", "reject": "unexplained"}.get(status, "")
    reasons = "; ".join(str(r) for r in verdict.get("reasons", ()))
    return f' Calibration verdict: <b class="{cls}">{_e(status)}</b> — {_e(reasons)}.'


def _measured_html(doc: _Doc) -> str:
    """The measured closed-loop runs beside the twin's and the model's prediction (notebook 04,
    :mod:`pneusid.checkrun`); "" when the data folder holds none."""
    errors, metrics = doc.table(MEASURED_ERRORS_STEM), doc.table(MEASURED_RUNS_STEM)
    if errors is None or metrics is None:
        return ""
    from pneusid.metrics import format_metric  # pandas: loaded by the part that needs it

    parts = ["<h3>Measured closed-loop runs against the twin's prediction</h3>"
             "<p>Each closed-loop run the data folder's manifest marks <i>measured</i> is replayed with the "
             "same controller from its first reading, with its setpoints and load case, on the twin (the rig "
             "above) and on the gains' linear model (load-free) (<code>pneusid check-run</code>). Differences "
             "are predicted − measured.</p>"]
    parts.append(_rows(
        ["run", "case", "prediction", "position RMS (mm)", "position max (mm)", "command RMS (PWM)",
         "command max (PWM)"],
        [[_e(r["run_id"]), f"{r['load_kg']:g} kg {_e(r['orientation'])}", _e(r["prediction"]),
          _num(r["position_rms_mm"], ".3f"), _num(r["position_max_mm"], ".3f"), _num(r["u_rms_pwm"], ".1f"),
          _num(r["u_max_pwm"], ".1f")] for r in errors.to_dict("records")], left=3))

    def cell(metric, value):
        return _e(format_metric(metric, value, definition=False))

    parts.append(_rows(
        ["run", "step (mm)", "metric", "measured", "twin", "twin − measured", "linear", "linear − measured"],
        [[_e(r["run_id"]), f"{r['r_from_mm']:g} → {r['r_to_mm']:g}", _e(r["metric"]), cell(r["metric"], r["measured"]),
          cell(r["metric"], r["twin"]), _num(r["twin_minus_measured"], "+.3g"), cell(r["metric"], r["linear"]),
          _num(r["linear_minus_measured"], "+.3g")] for r in metrics.to_dict("records")], left=3))
    for r in errors[errors["prediction"] == "twin"].to_dict("records"):
        if doc.path(str(r["figure"])) is not None:
            caption = f"{r['run_id']}: measured and predicted position and command"
            parts.append(f'<figure><img src="{_e(r["figure"])}" alt="{_e(caption)}">'
                         f"<figcaption>{_e(caption)}</figcaption></figure>")
    parts.append(f"<p><small>Metrics: {_e(_metric_text())}.</small></p>")
    return "".join(parts)


def _load_table(t, *, paper: bool) -> str:
    """The single-step table of the load cases; the paper's values beside ours when `paper`."""
    tol = CARD_RULES["paper_diff_amber_percent"]
    rows = []
    for r in t.to_dict("records"):
        cells = [f"{r['load_kg']:g} kg {_e(r['orientation'])}"]
        for metric, _, fmt in _PAPER_CELLS:
            ours, theirs = r.get(metric), r.get(f"paper_{metric}")
            if not paper:
                cells.append(_num(ours, fmt))
            elif theirs is None or theirs != theirs:
                cells.append(f"{_num(ours, fmt)} <small>(no paper value)</small>")
            else:
                diff = ours - theirs
                rel = 100 * diff / theirs if theirs else float("inf")
                cls = "reproduced" if abs(rel) <= tol else "differs"
                cells.append(f'<span class="{cls}">{_num(ours, fmt)} / {_num(theirs, fmt)}</span> '
                             f"<small>({diff:+{fmt}}, {rel:+.0f} %, {cls})</small>")
        cells += [_num(r.get("overshoot_percent"), ".2f"), _num(r.get("u_sign_changes_settled"), ".0f"),
                  _num(r.get("u_rms_settled_pwm"), ".1f")]
        rows.append(cells)
    heads = [f"{label}: ours / paper (diff, %)" if paper else label for _, label, _ in _PAPER_CELLS]
    return _rows(["case"] + heads + ["overshoot %", "u sign changes after settling", "u RMS after settling (PWM)"],
                 rows)


def _load_rest(doc: _Doc, t, table: str) -> str:
    """The load-case section after its head: figures, the table, chatter, the PI baseline, robust designs."""
    chatter = t["u_sign_changes_settled"] if "u_sign_changes_settled" in t else None
    if chatter is not None and len(chatter.dropna()):
        worst = t.loc[chatter.fillna(-1).idxmax()]
        chat_text = (f"<p><b>u chatter after settling.</b> Once the rod is in the ±2 % band the command still "
                     f"changes sign: up to {worst['u_sign_changes_settled']:.0f} sign changes "
                     f"(RMS {worst['u_rms_settled_pwm']:.1f} PWM counts) in the {worst['load_kg']:g} kg "
                     f"{_e(worst['orientation'])} run; the valves keep switching around the setpoint (sensor "
                     "quantisation and friction against a high-gain law). Columns above, per case.</p>")
    else:
        chat_text = ""
    pi = doc.table(PI_BASELINE_STEM)
    pi_html = "<p>No PI baseline was run.</p>" if pi is None else _rows(
        ["case", "rise (s)", "settling (s)", "overshoot %", "ess %", "IAE (mm·s)", "PFC-O IAE (mm·s)"],
        [[f"{r['load_kg']:g} kg {_e(r['orientation'])}", _num(r["rise_time_s"], ".2f"), _num(r["settling_time_s"], ".2f"),
          _num(r["overshoot_percent"], ".2f"), _num(r["steady_state_error_percent"], ".2f"), _num(r["iae_mm_s"], ".1f"),
          _num(t[(t["load_kg"] == r["load_kg"]) & (t["orientation"] == r["orientation"])]["iae_mm_s"].squeeze(), ".1f")]
         for r in pi.to_dict("records")])
    return (doc.figure("responses", "Single 100 mm steps, every case: setpoint and position, command u, "
                              "chamber pressure p1")
            + doc.figure("force", "Force F = P1·A1 − P2·A2 (eq. 17) over the multi-step runs")
            + f"<p><small>Metrics: {_e(_metric_text())}.</small></p>" + table + chat_text
            + "<h3>PI baseline on the same rig (Kp = 2, Ki = 1, parallel form, saturated at ±255)</h3>" + pi_html
            + _robust_html(doc) + _effects_html(doc))


# Columns of the four-design table: (metric, heading, format).
_ROBUST_CELLS = (("iae_mm_s", "IAE (mm·s)", ".1f"), ("steady_state_error_percent", "ess (%)", ".2f"),
                 ("overshoot_percent", "overshoot (%)", ".2f"),
                 ("u_sign_changes_settled", "u sign changes after settling", ".0f"),
                 ("u_rms_settled_pwm", "u RMS after settling (PWM)", ".1f"))


def _robust_html(doc: _Doc) -> str:
    """Notebook 07's table of every load case for the four designs, and the targets computed from it."""
    t = doc.table(ROBUST_DESIGNS_STEM)
    if t is None:
        return "<h3>Robust tuning (notebook 07)</h3><p>Notebook 07 did not run in this run.</p>"
    designs = list(dict.fromkeys(t["design"]))
    cases = list(dict.fromkeys(zip(t["load_kg"], t["orientation"])))
    by = t.set_index(["design", "load_kg", "orientation"])
    rows = []
    for kg, o in cases:
        for j, (metric, _, fmt) in enumerate(_ROBUST_CELLS):
            cells = [f"{kg:g} kg {_e(o)}" if j == 0 else "", _e(_ROBUST_CELLS[j][1])]
            cells += [_num(by.loc[(d, kg, o), metric], fmt) if (d, kg, o) in by.index else "–" for d in designs]
            rows.append(cells)
    table = _rows(["case", "metric"] + [_e(d) for d in designs], rows, left=2)
    targets = doc.table(ROBUST_TARGETS_STEM)
    target_html = "" if targets is None else (
        "<p>The robust and offset-free designs' targets against today's design (the paper rule), computed from this table:</p>"
        + _rows(["design", "target", "case", "today", "computed", "required", "met"],
                [[_e(r["design"]), _e(r["target"]), _e(r["case"]), _num(r["baseline"], ".4g"),
                  _num(r["candidate"], ".4g"), _e(r["required"]),
                  '<span class="reproduced">met</span>' if r["met"] else '<span class="differs">not met</span>']
                 for r in targets.to_dict("records")], left=3))
    draws = doc.table(ROBUST_TARGET_DRAWS_STEM)
    draws_html = "" if draws is None else (
        "<p>The same targets on several twins (the nominal one and draws of its parameters), each design "
        "against today's on the same twin (<code>loadcases.target_rates</code>): a figure met on the nominal "
        "twin alone may be met by chance. Unreachable: twins on which full command cannot bring the rod into "
        "the band in that case, counted as not met.</p>"
        + _rows(["design", "target", "case", "met on", "unreachable", "nominal", "median", "range"],
                [[_e(r["design"]), _e(r["target"]), _e(r["case"]), f"{int(r['met'])} of {int(r['draws'])}",
                  f"{int(r['unreachable'])}", _num(r["nominal"], ".4g"), _num(r["median"], ".4g"),
                  f"{_num(r['min'], '.4g')} to {_num(r['max'], '.4g')}"]
                 for r in draws.to_dict("records")], left=3))
    study = doc.path(ROBUST_STUDY_FILE)
    settings = ""
    if study is not None:
        doc_ = json.loads(study.read_text(encoding="utf-8"))
        reduced = doc_.get("reduced_study", {})
        settings = " " + "; ".join(f"{name}: {d.get('label')}, from {d.get('source')}"
                                   for name, d in doc_.get("designs", {}).items()) + (
            f" (the reduced search: {reduced.get('n_scenarios')} scenarios, population {reduced.get('popsize')} × "
            f"parameters, {reduced.get('maxiter')} generations, seed {reduced.get('seed')}; the full study's "
            "command and timing are in notebook 07).")
    return ("<h3>Robust tuning: every load case, four designs (notebook 07)</h3>"
            "<p>The paper's rule (notebook 03), the design minimising the worst-case IAE over the load cases and "
            "draws of the twin's parameters, the same for the offset-free PFC-O, and the PI of Table 1, on the "
            f"nominal twin.{_e(settings)}</p>"
            + doc.figure("robust", "IAE per load case, four designs, with the full-command bound")
            + table + f"<p><small>Metrics: {_e(_metric_text())}.</small></p>" + target_html + draws_html)


def _effects_html(doc: _Doc) -> str:
    e = doc.table(LOADING_EFFECTS_STEM)
    if e is None:
        return ""
    return ("<h3>Loading effects (section 5.2): ratios, ours vs the paper's</h3>"
            + _rows(["effect", "ours", "paper", "difference %"],
                    [[_e(r["effect"]), _num(r["ours"], ".2f"), _num(r["paper"], ".2f"),
                      _num(r["difference_percent"], "+.0f")] for r in e.to_dict("records")]))


def _paper_section(doc: _Doc) -> str:
    t = doc.table(REPRODUCTION_STEM)
    if t is None:
        return "<p>Notebook 05 did not run in this run.</p>" + _effects_html(doc)
    # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
    from pneusid.metrics import METRIC_DECIMALS

    rows = []
    for r in t.to_dict("records"):
        status = str(r["status"])
        cls = status if status in ("reproduced", "differs", "unexplained") else ""
        metric = str(r["claim"]).split(" ")[-1]
        # each figure rounded to what it means: a metric by its decimals, a pole to 4 decimals
        places = METRIC_DECIMALS.get(metric, 4)
        fmt, dfmt = f".{places}f", f"+.{places}f"
        rows.append([_e(r["claim_group"]), _e(r["claim"]), _num(r["paper"], fmt), _num(r["ours"], fmt),
                     _num(r["difference"], dfmt), f'<span class="{cls}">{_e(status)}</span>', _e(r["reason"])])
    counts = t.groupby("status").size().to_dict()
    summary = ", ".join(f"{n} {k}" for k, n in counts.items())
    return (f"<p>{_e(summary)}. The paper's numbers are compared with, never used in a computation.</p>"
            + _rows(["group", "claim", "paper", "ours", "difference", "status", "reason"], rows, left=2)
            + doc.figure("table1", "Table 1 simulation: PI, PFC and PFC-O 100 mm steps on eq. (1) ("
                         + _metric_text() + ")")
            + _effects_html(doc))


def write_index(report_dir: str | os.PathLike, *, notebooks=(), findings=(), data_dir=None,
                stopped_at: str | None = None, since_epoch: float | None = None) -> Path:
    """Write ``index.html``: the five sections, then every file of the report linked.

    Parameters
    ----------
    report_dir : path-like
        The report folder.
    notebooks : sequence of pneusid.pipeline.NotebookRun, keyword-only
        Executed notebooks, linked with their run time (code-hidden page and full page).
    findings : sequence of pneusid.pipeline.GateFinding, keyword-only
        Stages whose output is not fit for the target: a red banner.
    data_dir : path-like or None, keyword-only
        The raw logs (to recompute the coefficients' standard deviations).
    stopped_at : str or None, keyword-only
        The notebook the pipeline stopped at, if it did.
    since_epoch : float or None, keyword-only
        Only files written since then (this run) are reported on; None: all.

    Returns
    -------
    Path
        The index file.
    """
    folder = Path(report_dir)
    doc = _Doc(folder, since_epoch)
    summary = summarise(folder)
    index = folder / "index.html"
    gains = None
    if doc.path(GAINS_FILE) is not None:
        # pandas, python-control, scipy: loaded by the part that needs them (report and pipeline load numpy only)
        from pneusid.gains import read_gains

        gains = read_gains(folder / GAINS_FILE)
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p != index and not p.name.startswith(".")
                   and (since_epoch is None or p.stat().st_mtime >= since_epoch - 1e-3))
    nb_html = {Path(run.html_path).resolve() for run in notebooks} | {
        Path(run.code_html_path).resolve() for run in notebooks if getattr(run, "code_html_path", None)}

    def rel(path) -> str:
        return Path(path).relative_to(folder).as_posix()

    nb_items = "\n".join(
        f'<li><a href="{_e(rel(run.html_path))}">{_e(run.name)}</a>'
        + (f' (<a href="{_e(rel(run.code_html_path))}">with code</a>)' if getattr(run, "code_html_path", None) else "")
        + f" <small>(executed in {run.seconds:.1f} s)</small></li>"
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
    banner = ""
    if findings:
        banner = ('<div class="banner">NOT FIT FOR THE TARGET: '
                  + _e(" | ".join(f.sentence() for f in findings))
                  + (f" — the pipeline stopped at {_e(stopped_at)}." if stopped_at else " — finished with --keep-going.")
                  + "</div>")
    cards = [("Model (identification)",) + _model_card(doc), ("Design (PFC-O)",) + _design_card(doc, gains),
             ("Load cases (rig)",) + _load_card(doc)]
    cards_html = '<div class="cards">' + "".join(_card(t, c, lines) for t, c, lines in cards) + "</div>"
    rules = (f"<p><small>Cards: red when the stage is not fit for the target (model rejected by identification, "
             f"design refused by the gate, a case never reaching the setpoint); amber for a case not settling in "
             f"the ±2 % band, Ms above "
             f"{CARD_RULES['ms_amber']:g} or a delay margin under {CARD_RULES['delay_margin_amber']:g} sample, more "
             f"than {CARD_RULES['chatter_amber']} sign changes of u after settling, or a load-case IAE or rise time "
             f"beyond ±{CARD_RULES['paper_diff_amber_percent']:g} % of the paper's.</small></p>")
    target = ""
    if gains is not None:
        header = doc.path(HEADER_FILE)
        target = (f'<p>For the target: <a href="{GAINS_FILE}">{GAINS_FILE}</a>'
                  + (f' and the C99 header <a href="{HEADER_FILE}">{HEADER_FILE}</a>' if header is not None else
                     " (no C header: " + ("the design is unsafe and codegen refuses it" if not gains.safe
                                          else "not generated in this run") + ")")
                  + '; the closed-loop logs are under <a href="#runs">runs</a>.</p>')
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>pneusid report</title>
<style>{_CSS}</style></head>
<body>
{banner}
<h1>pneusid report</h1>
<p class="summary">{html.escape(summary.sentence())}</p>
{'<p class="sim">Simulated results are labelled ' + html.escape(SIMULATED_TAG) + ' on every figure and table.</p>' if summary.simulated else ''}
{target}
<section id="verdict"><h2 id="verdict-title">Verdict</h2>{cards_html}{rules}</section>
<section id="model"><h2 id="model-title">Model</h2>{_model_section(doc, data_dir)}</section>
<section id="design"><h2 id="design-title">Design</h2>{_design_section(doc, gains)}</section>
<section id="load-cases"><h2 id="load-cases-title">Load cases</h2>{_load_section(doc)}</section>
<section id="paper"><h2 id="paper-title">The paper, reproduced</h2>{_paper_section(doc)}</section>
<h2>Notebooks</h2>
<ul>
{nb_items}
</ul>
<div id="runs"></div>
{sections}
</body></html>
"""
    return atomic_write_text(index, page)
