"""The report opened in a real browser (issue 10 §3): headless Chromium driven by playwright.

`pneusid run` on the shipped logs writes the report once (the session fixture `report`
of tests/conftest.py, shared with test_end_to_end); the page is
then loaded from the file system, as an engineer opens it, and checked: the five section
ids exist, every <img> has loaded (naturalWidth > 0), every link resolves (a file beside
the page, or an id of the page), and the console shows no error -- on the index and on
every notebook page it links. Debian's ``chromium`` package is the browser (``.ci/run``
installs it); the test skips, saying why, only where no browser can be had.
"""

import os
import shutil
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

ROOT = Path(__file__).parents[1]
SECTIONS = ("verdict", "model", "design", "load-cases", "paper")
# Flags for a sandbox without a session bus or GPU, and no network calls of the browser's own.
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


def _chromium() -> str | None:
    for name in (os.environ.get("PNEUSID_CHROMIUM"), "chromium", "chromium-browser"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install -e '.[test]')")
    executable = _chromium()
    if executable is None:
        pytest.skip("no Chromium on this machine (apt-get install chromium; .ci/run does it)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        yield b
        b.close()


def _open(browser, page_path: Path):
    page = browser.new_page()
    errors = []
    page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.on("requestfailed", lambda req: errors.append(f"request failed: {req.url}"))
    page.goto(page_path.resolve().as_uri(), wait_until="load")
    return page, errors


def _check_links(page, page_path: Path) -> list[str]:
    hrefs = page.eval_on_selector_all("a[href]", "els => els.map(e => e.href)")
    assert hrefs, f"{page_path.name} has no links"
    broken, files = [], []
    for href in hrefs:
        url = urlparse(href)
        assert url.scheme == "file", f"{page_path.name} links off the machine: {href}"
        target = Path(unquote(url.path))
        if url.fragment and target == page_path.resolve():
            if not page.query_selector(f"[id='{url.fragment}']"):
                broken.append(href)
        elif not target.is_file() or target.stat().st_size == 0:
            broken.append(href)
        else:
            files.append(target)
    assert not broken, f"{page_path.name}: links that do not resolve: {broken}"
    return files


def test_index_in_a_real_browser(browser, report):
    index = report / "index.html"
    page, errors = _open(browser, index)
    for section in SECTIONS:
        assert page.query_selector(f"section#{section}"), f"no section id={section!r}"
    images = page.eval_on_selector_all("img", "els => els.map(e => [e.getAttribute('src'), e.complete, e.naturalWidth])")
    assert len(images) >= 8, images
    assert [src for src, complete, width in images if not (complete and width > 0)] == []
    files = _check_links(page, index)
    linked = {f.relative_to(report.resolve()).as_posix() for f in files}
    assert {"gains.json", "pfco_gains.h"} <= linked
    assert any(name.startswith("runs/04_load_cases/") and name.endswith(".csv") for name in linked)
    assert errors == []
    text = page.inner_text("section#verdict")
    assert all(word in text for word in ("Model", "Design", "Load cases"))
    page.close()


def test_every_notebook_page_opens_clean_and_links_back(browser, report):
    pages = sorted((report / "notebooks").glob("*.html"))
    assert len(pages) == 2 * len(list((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb")))
    for path in pages:
        page, errors = _open(browser, path)
        assert page.query_selector("a[href='../index.html']"), f"{path.name} has no link back to the index"
        images = page.eval_on_selector_all("img", "els => els.map(e => e.naturalWidth)")
        assert all(w > 0 for w in images), path.name
        assert errors == [], f"{path.name}: {errors}"
        if not path.name.endswith(".code.html"):  # the document version hides the code
            assert not page.query_selector(".jp-CodeCell .jp-InputArea"), f"{path.name} shows code"
        page.close()


def test_load_cases_section_shows_the_four_design_table_and_the_targets(browser, report):
    page, errors = _open(browser, report / "index.html")
    text = page.inner_text("section#load-cases")
    assert "Robust tuning: every load case, four designs (notebook 07)" in text
    tables = page.eval_on_selector_all(
        "section#load-cases table", "ts => ts.map(t => [...t.rows].map(r => [...r.cells].map(c => c.innerText.trim())))")
    four = next(t for t in tables if t[0][:2] == ["case", "metric"])
    assert four[0][2:] == ["paper rule", "robust", "offset-free robust", "PI (Kp 2, Ki 1)"]
    assert len(four) == 1 + 8 * 5  # eight cases × IAE, ess, overshoot, u sign changes, u RMS
    assert [r[1] for r in four[1:6]] == ["IAE (mm·s)", "ess (%)", "overshoot (%)", "u sign changes after settling",
                                         "u RMS after settling (PWM)"]
    assert all(float(c) > 0 for c in four[1][2:])  # every design has an IAE at 0 kg horizontal
    targets = next(t for t in tables if t[0][:3] == ["design", "target", "case"])
    assert len(targets) == 1 + 2 + 4  # the robust design's two targets, the offset-free design's four
    assert {r[-1] for r in targets[1:]} <= {"met", "not met"}
    # the same targets counted over the twins of notebook 07 (N_TARGET_DRAWS): "k of N"
    draws = next(t for t in tables if t[0][:4] == ["design", "target", "case", "met on"])
    assert len(draws) == 1 + 2 + 4
    counts = [r[3].split(" of ") for r in draws[1:]]
    assert all(len(c) == 2 and 0 <= int(c[0]) <= int(c[1]) and int(c[1]) > 1 for c in counts)
    assert page.query_selector("section#load-cases img[src='figures/07_robust_iae.png']")
    assert errors == []
    page.close()


def test_model_section_shows_the_structures_ranked(browser, report):
    import pandas as pd

    page, errors = _open(browser, report / "index.html")
    ranking = pd.read_csv(report / "structure_ranking.csv")  # what notebook 02 ranked
    assert list(ranking["validation_rmse"]) == sorted(ranking["validation_rmse"])  # best first, by the rule
    tables = page.eval_on_selector_all(
        "section#model table", "ts => ts.map(t => [...t.rows].map(r => [...r.cells].map(c => c.innerText.trim())))")
    shown = next(t for t in tables if t[0][:3] == ["rank", "structure", "orders"])
    assert [r[:3] for r in shown[1:]] == [[str(k), s, o] for k, s, o in ranking[["rank", "structure", "orders"]].itertuples(
        index=False)]
    assert f"ranked by {ranking['rule'].iloc[0]}" in page.inner_text("section#model")
    width = page.eval_on_selector("section#model img[src='figures/02_compare_all.png']", "e => e.naturalWidth")
    assert width > 0
    assert errors == []
    page.close()
