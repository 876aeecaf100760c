"""``pneusid app`` in a real browser: move the controls as a person does, check what the page shows.

Headless Debian Chromium driven by playwright, with the launch flags of the report test. The
page's verdict, margins and metrics must be what :func:`pneusid.tuner.tune` computes for the
same settings; an unsafe λ shows the refusal; "write gains.json" writes a file
:func:`pneusid.gains.read_gains` accepts; the page logs no console errors.
"""

from __future__ import annotations

import pytest

from pneusid.gains import read_gains
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.metrics import format_metric
from pneusid.tuner import TunerSettings, tune, tuner_grid
from test_app import start_app, stop
from test_report_browser import CHROMIUM_ARGS, _chromium

pytest.importorskip("voila", reason="pneusid app needs voila (the notebook extra)")


# Voilà's lab template links Font Awesome (the widgets' icons) from a CDN; offline that request
# fails and the page works without the icons. Only those are let through, and only by their URL.
_VOILA_CDN = "cdn.jsdelivr.net/npm/@fortawesome/fontawesome-free"


def _control(page, label: str, css: str):
    return page.locator(".pneusid-tuner-control", has_text=label).locator(css).first


def _wait_text(page, selector: str, text: str, timeout_ms: float = 30_000) -> None:
    page.wait_for_function("([s, t]) => { const e = document.querySelector(s); return e && e.textContent.includes(t); }",
                           arg=[selector, text], timeout=timeout_ms)


def test_app_in_chromium(tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install -e '.[test]')")
    executable = _chromium()
    if executable is None:
        pytest.skip("no Chromium on this machine (apt-get install chromium)")
    grid = tuner_grid(PAPER_EQ1)
    proc, url = start_app(tmp_path)
    errors = []
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1300, "height": 1100})
            page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" and not (
                "ERR_NAME_NOT_RESOLVED" in msg.text and _VOILA_CDN in (msg.location or {}).get("url", "")) else None)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.on("requestfailed", lambda req: None if _VOILA_CDN in req.url
                    else errors.append(f"request failed: {req.url}"))
            page.goto(url, timeout=120_000)  # Voilà runs the notebook (the λ/n1 grid) before the page loads
            page.wait_for_selector(".pneusid-tuner-status", timeout=90_000)
            want = tune(PAPER_EQ1, TunerSettings(), grid=grid)
            _wait_text(page, ".pneusid-tuner-margins", want.margins_text())
            assert page.locator(".pneusid-tuner-status").inner_text() == "SAFE"
            page.screenshot(path=str(tmp_path / "tuner-start.png"))
            figure = page.locator(".pneusid-tuner img").first.get_attribute("src")

            # the λ slider, one grid step down by keyboard as a person moving its handle
            handle = page.locator(".pneusid-tuner-control .noUi-handle").first
            handle.focus()
            handle.press("ArrowLeft")
            want = tune(PAPER_EQ1, TunerSettings(lam=0.9), grid=grid)
            _wait_text(page, ".pneusid-tuner-margins", want.margins_text())
            assert "lambda=0.9," in page.locator(".pneusid-tuner-reasons").inner_text()

            # the load case
            page.wait_for_function("s => document.querySelector('.pneusid-tuner img').src !== s", arg=figure,
                                   timeout=30_000)
            figure = page.locator(".pneusid-tuner img").first.get_attribute("src")
            _control(page, "load (kg)", "select").select_option(label="5.0")
            want = tune(PAPER_EQ1, TunerSettings(lam=0.9, load_kg=5.0), grid=grid)
            _wait_text(page, ".pneusid-tuner-metrics",
                       format_metric("iae_mm_s", want.twin_metrics.iae_mm_s, definition=False))
            page.wait_for_function("s => document.querySelector('.pneusid-tuner img').src !== s", arg=figure,
                                   timeout=30_000)  # the figure redrawn for the load, not only the λ
            page.screenshot(path=str(tmp_path / "tuner-load.png"))

            # an unsafe λ: the refusal, and no file written
            free = _control(page, "λ (free)", "input")
            free.fill("0.3")
            free.press("Enter")
            _wait_text(page, ".pneusid-tuner-status", "UNSAFE")
            reasons = tune(PAPER_EQ1, TunerSettings(lam=0.3, load_kg=5.0), grid=grid).reasons
            assert reasons[0] in page.locator(".pneusid-tuner-reasons").inner_text()
            page.get_by_role("button", name="write gains.json").click()
            _wait_text(page, ".pneusid-tuner-message", "refused")
            assert not (tmp_path / "gains.json").exists()
            page.screenshot(path=str(tmp_path / "tuner-unsafe.png"))

            # back to a safe λ: the gains are written and read back
            free.fill("0.9")
            free.press("Enter")
            _wait_text(page, ".pneusid-tuner-status", "SAFE")
            page.get_by_role("button", name="write gains.json").click()
            _wait_text(page, ".pneusid-tuner-message", "gains written")
            g = read_gains(tmp_path / "gains.json")
            assert g.safe and g.design.lam == 0.9
            browser.close()
    finally:
        stop(proc)
    assert not errors, errors
