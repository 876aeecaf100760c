"""``pneusid app`` in a real browser: move the controls as a person does, check what the page shows.

Headless Debian Chromium driven by playwright, with the launch flags of the report test. The
page's verdict, margins and metrics must be what :func:`pneusid.tuner.tune` computes for the
same settings; an unsafe λ shows the refusal; "write gains.json" writes a file
:func:`pneusid.gains.read_gains` accepts; the page logs no console errors. Notebook 03
opened in ``jupyter lab`` (on a temporary copy: JupyterLab writes checkpoints and a
workspace) shows the same panel in its tuner cell, and moving λ there redraws it.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from pneusid.gains import read_gains
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.metrics import format_metric
from pneusid.tuner import TunerSettings, tune, tuner_grid
from test_app import as_in_a_terminal, free_port, start_app, stop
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


# --------------------------------------------------------------------------- notebook 03 in JupyterLab
NOTEBOOK_03 = Path(__file__).parents[1] / "notebooks" / "03_pfc_o_tuning.ipynb"


def start_jupyterlab(tmp_path: Path, notebook: Path):
    """Start ``jupyter lab`` on a free loopback port with a fresh token, on a copy of `notebook`.

    Everything JupyterLab and the kernel write — the notebook's autosaves and
    ``.ipynb_checkpoints``, the workspace, user settings, the runtime files, the
    IPython history, the notebook's report folder — goes under `tmp_path`, never into the
    repository. Returns (process, URL of the notebook with the token).
    """
    root, home = tmp_path / "lab", tmp_path / "jupyter"
    root.mkdir()
    shutil.copy2(notebook, root / notebook.name)
    settings = home / "settings" / "@jupyterlab"
    # the news and update checks would call the network; a person answers the pop-up, the test says no
    (settings / "apputils-extension").mkdir(parents=True)
    (settings / "apputils-extension" / "notification.jupyterlab-settings").write_text(
        '{"fetchNews": "false", "checkForUpdates": false}')
    # every cell kept in the page (by default JupyterLab detaches the cells scrolled out of view)
    (settings / "notebook-extension").mkdir()
    (settings / "notebook-extension" / "tracker.jupyterlab-settings").write_text('{"windowingMode": "none"}')
    port, token = free_port(), secrets.token_urlsafe(24)
    env = {k: v for k, v in os.environ.items() if k not in ("MPLBACKEND", "PNEUSID_HEADLESS")}  # as a person's
    env.update(PYTHONPATH=str(Path(__file__).parents[1] / "src"), PNEUSID_REPORT_DIR=str(tmp_path / "reports"),
               PNEUSID_DATA_DIR=str(Path(__file__).parents[1] / "data" / "experiments"),
               JUPYTER_CONFIG_DIR=str(home / "config"), JUPYTER_DATA_DIR=str(home / "data"),
               JUPYTER_RUNTIME_DIR=str(home / "runtime"), IPYTHONDIR=str(home / "ipython"))
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}",
           "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}",
           f"--LabApp.workspaces_dir={home / 'workspaces'}", f"--LabApp.user_settings_dir={home / 'settings'}"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:  # a CI container runs as root; JupyterLab refuses without it
        cmd.append("--allow-root")
    log = (tmp_path / "jupyterlab.log").open("w")
    proc = subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True, preexec_fn=as_in_a_terminal)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status?token={token}", timeout=5):
                return proc, f"http://127.0.0.1:{port}/lab/tree/{notebook.name}?token={token}"
        except (urllib.error.URLError, ConnectionError, TimeoutError):
            time.sleep(0.3)
    stop(proc)
    pytest.fail(f"jupyter lab did not answer within 60 s (exit code {proc.returncode}); "
                f"its log: {tmp_path / 'jupyterlab.log'}")


def test_notebook_03_tuner_in_jupyterlab(tmp_path):
    """Notebook 03 opened in JupyterLab, Run → Run All Cells: the tuner cell renders the live
    panel at the design the notebook selected, and moving λ redraws it.

    With no ``model.json`` in its report folder the notebook uses the paper's eq. (1), and says
    so; the panel must show what :func:`pneusid.tuner.tune` computes on that model.
    """
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install -e '.[test]')")
    pytest.importorskip("jupyterlab", reason="JupyterLab is not installed (the notebook extra)")
    executable = _chromium()
    if executable is None:
        pytest.skip("no Chromium on this machine (apt-get install chromium)")
    before = NOTEBOOK_03.read_bytes()
    proc, url = start_jupyterlab(tmp_path, NOTEBOOK_03)
    errors = []
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 1100})
            page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.on("requestfailed", lambda req: errors.append(f"request failed: {req.url}"))
            page.goto(url, timeout=60_000)
            cells = page.locator(".jp-Notebook .jp-CodeCell")
            cells.first.wait_for(timeout=60_000)
            cells.filter(has_text="tuner_panel(").last.wait_for(timeout=60_000)  # the whole notebook on the page
            page.locator(".jp-StatusBar-TextItem", has_text="Idle").wait_for(timeout=60_000)  # its kernel up
            page.locator(".lm-MenuBar-itemLabel", has_text=re.compile("^Run$")).click()
            page.locator(".lm-Menu-itemLabel", has_text=re.compile("^Run All Cells$")).click()
            tuner = page.locator(".pneusid-tuner")
            stderr = page.locator(".jp-OutputArea-output[data-mime-type='application/vnd.jupyter.stderr']")
            tuner.locator(".pneusid-tuner-status").or_(stderr).first.wait_for(timeout=180_000)  # a traceback: at once
            assert stderr.count() == 0, stderr.all_inner_texts()
            # every cell ran to its end: an execution count each, no traceback or warning anywhere
            page.wait_for_function("""() => [...document.querySelectorAll('.jp-Notebook .jp-CodeCell .jp-InputPrompt')]
                                       .every(e => /^\\[\\d+\\]:$/.test(e.textContent.trim()))""", timeout=30_000)
            assert stderr.count() == 0, stderr.all_inner_texts()
            assert page.locator(".jp-OutputArea-output", has_text="model: the paper's eq. (1)").count() >= 1

            def shown() -> TunerSettings:  # the λ and n1 the controls show (the panel chooses where to start)
                lam = float(_control(tuner, "λ (free)", "input").input_value())
                n1 = int(_control(tuner, "n1 (samples)", ".widget-readout").inner_text())
                return TunerSettings(lam=lam, n1=n1)

            grid = tuner_grid(PAPER_EQ1)
            start = tune(PAPER_EQ1, shown(), grid=grid)
            selected = re.search(r"rule '\w+': lambda = ([\d.]+), n1 = (\d+)",  # the notebook's checked output
                                 page.locator(".jp-OutputArea-output", has_text="closed-loop poles").inner_text())
            assert (start.settings.lam, start.settings.n1) == (float(selected[1]), int(selected[2]))  # opens there
            _wait_text(page, ".pneusid-tuner-margins", start.margins_text())
            assert tuner.locator(".pneusid-tuner-status").inner_text() == ("SAFE" if start.safe else "UNSAFE")
            figure = tuner.locator("img").first.get_attribute("src")
            tuner.scroll_into_view_if_needed()
            page.screenshot(path=str(tmp_path / "jupyterlab-tuner-start.png"))

            # the λ slider one grid step down by keyboard, as a person moving its handle
            handle = _control(tuner, "λ (grid steps)", ".noUi-handle")
            handle.focus()
            handle.press("ArrowLeft")
            page.wait_for_function("s => document.querySelector('.pneusid-tuner img').src !== s", arg=figure,
                                   timeout=30_000)
            moved = tune(PAPER_EQ1, shown(), grid=grid)
            assert moved.settings.lam < start.settings.lam
            assert moved.margins_text() != start.margins_text()
            _wait_text(page, ".pneusid-tuner-margins", moved.margins_text())
            assert f"lambda={moved.settings.lam:g}," in tuner.locator(".pneusid-tuner-reasons").inner_text()
            page.screenshot(path=str(tmp_path / "jupyterlab-tuner-moved.png"))
            assert stderr.count() == 0, stderr.all_inner_texts()
            browser.close()
    finally:
        stopped = stop(proc)
    assert stopped, "jupyter lab did not stop on its signal"
    assert not errors, errors
    assert NOTEBOOK_03.read_bytes() == before and not (NOTEBOOK_03.parent / ".ipynb_checkpoints").exists()
