"""The report index: summary computed from the report's own files, links that resolve."""

import dataclasses
import html
import re
from html.parser import HTMLParser
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import scipy.signal

from pneusid.gains import build_gains, read_gains, write_gains
from pneusid.ident.modelfile import PAPER_EQ1, read_model, write_model
from pneusid.observer import design_observer
from pneusid.pfc import design_pfc
from pneusid.report import (
    GAINS_FILE,
    LOAD_CASES_STEM,
    MODEL_FILE,
    STRUCTURE_RANKING_STEM,
    save_figure,
    save_table,
    summarise,
    write_index,
)


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.hrefs = []

    def handle_starttag(self, tag, attrs):
        if tag == "a":
            self.hrefs.append(dict(attrs)["href"])


def links_of(index: Path) -> list[str]:
    """The file links of a page; a link within the page (``#id``) must name an id of it."""
    parser = _Links()
    text = index.read_text()
    parser.feed(text)
    for h in parser.hrefs:
        if h.startswith("#"):
            assert f'id="{h[1:]}"' in text, f"link {h} names no id of the page"
    return [h for h in parser.hrefs if not h.startswith("#")]


def _report(tmp_path, *, fit=87.25):
    model = dataclasses.replace(PAPER_EQ1, figures={"fit_percent": fit}, na=3, nb=3, nk=1)
    write_model(tmp_path / MODEL_FILE, model)
    design = design_pfc(PAPER_EQ1, lam=0.9, n1=3)
    observer = design_observer(design.A, design.C, (0.05, 0.04, 0.001))
    write_gains(tmp_path / GAINS_FILE, build_gains(design, observer, model=PAPER_EQ1))
    cases = pd.DataFrame(
        {"load_kg": [0.0, 10.0, 10.0], "orientation": ["horizontal", "horizontal", "vertical"],
         "provenance": "simulated", "iae_mm_s": [40.0, 45.0, 90.5]}
    )
    save_table(cases, tmp_path, LOAD_CASES_STEM)
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    save_figure(fig, tmp_path / "figures" / "x.png")
    plt.close(fig)
    return tmp_path


def test_summary_is_read_from_the_files(tmp_path):
    folder = _report(tmp_path)
    s = summarise(folder)
    assert s.fit_percent == read_model(folder / MODEL_FILE).figures["fit_percent"]
    gains = read_gains(folder / GAINS_FILE)
    assert (s.lam, s.n1) == (gains.design.lam, gains.design.n1)
    assert s.worst_case == "10 kg vertical" and s.worst_iae_mm_s == 90.5
    assert s.simulated


def test_index_links_every_file_and_they_resolve(tmp_path):
    folder = _report(tmp_path)
    index = write_index(folder)
    hrefs = links_of(index)
    written = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file() and p != index}
    assert written and set(hrefs) == written  # a report with files, every one linked
    for h in hrefs:
        assert (folder / h).stat().st_size > 0
    text = index.read_text()
    assert "87.2 %" in text or "87.3 %" in text
    assert re.search(r"λ = 0\.90 and coincidence point n1 = 3", text)
    # the IAE is printed rounded to 0.1 mm·s with the definition it was computed by
    assert "The worst load case is 10 kg vertical: IAE 90.5 mm·s (Ts·Σ|e|, rectangle rule)." in text
    assert "[simulated]" in text


def test_empty_folder_says_so(tmp_path):
    index = write_index(tmp_path)
    assert "No results were found" in index.read_text()


def test_table_json_matches_csv(tmp_path):
    df = pd.DataFrame({"a": [1.0, np.pi], "b": ["x", "y"]})
    csv_path, json_path = save_table(df, tmp_path, "t")
    back = pd.read_csv(csv_path)
    np.testing.assert_array_equal(back["a"], df["a"])
    assert pd.read_json(json_path)["b"].tolist() == ["x", "y"]


def _sections(index: Path) -> dict[str, str]:
    parts = re.split(r"<h2>(.*?)</h2>", index.read_text())
    return dict(zip(parts[1::2], parts[2::2]))


def test_index_groups_every_run_folder_under_runs(tmp_path):
    from pneusid.rig import Rig
    from pneusid.runstore import publish_runs

    folder = _report(tmp_path)
    u = [255.0] * 20 + [-255.0] * 20
    publish_runs([Rig(seed=1).run(u, kind="identification", run_id="a")], folder / "runs" / "01_excitation")
    publish_runs([Rig(seed=2).run(u, kind="identification", run_id="b")], folder / "runs" / "04_load_cases")
    (folder / "notes").mkdir()
    (folder / "notes" / "runs.txt").write_text("not a run")
    sections = _sections(write_index(folder))
    runs = sections["Runs (raw-log format)"]
    for rel in ("runs/01_excitation/a.csv", "runs/01_excitation/manifest.json",
                "runs/04_load_cases/b.csv", "runs/04_load_cases/manifest.json"):
        assert f'href="{rel}"' in runs
        assert all(f'href="{rel}"' not in text for title, text in sections.items() if title != "Runs (raw-log format)")
    assert 'href="notes/runs.txt"' in sections["Other files"] and "notes/" not in runs


def _shipped_hammerstein():
    """The structure notebook 02 chooses on the shipped logs: Hammerstein-OE with an imposed integrator."""
    from pneusid.ident.block_oriented import hammerstein
    from pneusid.logs import read_log

    data = Path(__file__).parents[1] / "data" / "experiments"
    est = read_log(data / "identification_0kg_horizontal_rig2.csv")
    val = read_log(data / "validation_0kg_horizontal_rig2.csv")
    return hammerstein(est, na=2, nb=1, nk=2, integrator=True, validation=val)


def test_the_headline_names_the_structure_of_the_model_file(tmp_path):
    # the paper's ARX and a Hammerstein-OE: the sentence names each by its own file's fields
    write_model(tmp_path / MODEL_FILE, _shipped_hammerstein())
    m = read_model(tmp_path / MODEL_FILE)
    assert (m.structure, m.model.output_error, m.integrator) == ("hammerstein", True, True)
    first = summarise(tmp_path).sentence().split(". ")[0]
    assert first.startswith(f"The identified model (Hammerstein-OE, integrator [{m.na} {m.nb} {m.nk}])")
    assert "ARX" not in first
    arx_folder = _report(tmp_path / "arx")
    assert summarise(arx_folder).sentence().startswith("The identified model (ARX [3 3 1]) reproduces")


def test_the_card_lists_each_failed_residual_test_with_its_numbers_and_excuse(tmp_path):
    m = _shipped_hammerstein()
    r = m.validation.residual_test
    write_model(tmp_path / MODEL_FILE, m)
    page = write_index(tmp_path).read_text()
    # the numbers of the residual figure: the input cross-correlation at lags 0..M against its band
    past = np.abs(r.cross[r.lags >= 0])
    assert past.max() > r.cross_bound  # the figure shows it outside the band, so the test failed
    lag = int(r.lags[r.lags >= 0][np.argmax(past)])
    check = m.verdict.checks["independence"]
    assert check.value > check.threshold
    line = next(x for x in m.verdict.reasons if x.startswith("failed, excused: residuals not independent"))
    assert f"chi-square {check.value:.4g} > {check.threshold:.4g}" in line
    assert f"the largest correlation is {past.max() / r.cross_bound:.2f} x its band at lag {lag}" in line
    assert f"would add {check.details['effect_percent']:.2g} points" in line
    assert "every check passes" not in page and "every other check passes" in page
    import html

    assert html.escape(line) in page


def test_the_model_section_ranks_the_structures_by_the_stated_rule(tmp_path):
    from pneusid.ident.iddata import IdData
    from pneusid.ident.search import SEARCH_STRUCTURES, rank_structures

    def model_section() -> str:
        return write_index(folder).read_text().split('<section id="model">')[1].split("</section>")[0]

    folder = _report(tmp_path)
    assert "Notebook 02 ranked no structures in this run." in model_section()
    rng = np.random.default_rng(7)
    u = rng.standard_normal(1600)
    y = 5.0 + scipy.signal.lfilter([0.0, 0.8], [1.0, -0.9], u)  # a first-order system, noise-free
    data = [IdData(u=u[:1000], y=y[:1000], ts_s=0.01), IdData(u=u[1000:], y=y[1000:], ts_s=0.01)]
    ranking = rank_structures(*data, structures=("arx-integrator", "arx"), max_order=1)
    save_table(ranking.table().assign(rule=ranking.rule), folder, STRUCTURE_RANKING_STEM)
    model = model_section()
    assert f"ranked by <b>{html.escape(ranking.rule)}</b>" in model
    body = model.split("Every structure, ranked on the same data")[1]
    rows = re.findall(r'<tr><td class="l">(\d+)</td><td class="l">([^<]+)</td><td class="l">([^<]+)</td>'
                      r'<td class="">([^<]+)</td>', body)
    assert rows == [(str(i + 1), r.structure, r.label, f"{r.select_rmse:.3g}") for i, r in enumerate(ranking.results)]
    assert rows[0][1] == "arx"  # the exact structure first: a stable system, the imposed integrator loses
    unranked = ", ".join(s for s in SEARCH_STRUCTURES if s not in ("arx-integrator", "arx"))
    assert f"Not ranked in this run: {unranked}" in body
    assert "Figure 02_compare_all.png was not produced in this run." in body
