"""The pipeline gate (issue 10 §1): a rejected model or an unsafe design stops `pneusid run`
at that notebook, naming the stage and the reasons; --keep-going finishes with every page
bannered "not fit for the target". Small notebooks stand in for 02 and 03: they write the
files the real ones write (a model file with a reject verdict, as issue 9 adds it; a gains
file the design gate refuses, written forced)."""

import os
import re
from pathlib import Path

import pytest

from pneusid.cli import main
from pneusid.errors import PipelineError
from pneusid.pipeline import ENV_KEEP_GOING, run_pipeline

from test_pipeline import _notebook, folders  # noqa: F401 - the notebook writer and the folders fixture

WRITE_REJECTED_MODEL = """
import os, pathlib
from pneusid.ident.modelfile import PAPER_EQ1, model_to_dict
from pneusid._files import atomic_write_text
import json
doc = model_to_dict(PAPER_EQ1)
doc["verdict"] = {"status": "reject", "reasons": ["free-run fit 45.6 % < 70 %", "residuals not white"], "checks": {}}
atomic_write_text(pathlib.Path(os.environ["PNEUSID_REPORT_DIR"]) / "model.json", json.dumps(doc))
"""

WRITE_DESIGN = """
import os, pathlib
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.observer import design_observer, PAPER_OBSERVER_POLES
from pneusid.pfc import design_pfc
from pneusid.gains import build_gains, write_gains
from pneusid.report import model_verdict
out = pathlib.Path(os.environ["PNEUSID_REPORT_DIR"])
d = design_pfc(PAPER_EQ1, lam=0.95, n1={n1})
o = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
verdict = model_verdict(out / "model.json") if (out / "model.json").exists() else None
write_gains(out / "gains.json", build_gains(d, o, model=PAPER_EQ1, model_verdict=verdict,
                                            force=os.environ["{env}"] == "1"))
"""


def _pages(out: Path):
    return sorted((out / "notebooks").glob("*.html"))


def test_rejected_model_stops_the_run_at_its_notebook(folders):
    nbs, data, out = folders
    _notebook(nbs / "02_identification.ipynb", WRITE_REJECTED_MODEL)
    _notebook(nbs / "03_pfc_o_tuning.ipynb", "raise SystemExit('must not run after a rejected model')")
    # an earlier run's target files must not survive beside a report that says stop
    out.mkdir()
    (out / "pfco_gains.h").write_text("/* stale */\n")
    os.utime(out / "pfco_gains.h", (1.0, 1.0))
    with pytest.raises(PipelineError, match=r"pipeline stopped at 02_identification: the identified model is "
                                            r"rejected: free-run fit 45\.6 % < 70 %; residuals not white"):
        run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None)
    assert not (out / "pfco_gains.h").exists()
    index = (out / "index.html").read_text()
    assert "NOT FIT FOR THE TARGET" in index and "stopped at 02_identification" in index
    assert [p.name for p in _pages(out)] == ["02_identification.code.html", "02_identification.html"]
    for page in _pages(out):
        text = page.read_text()
        assert "NOT FIT FOR THE TARGET" in text and 'href="../index.html"' in text


def test_keep_going_finishes_bannered_and_the_design_is_unsafe_by_its_model(folders):
    nbs, data, out = folders
    _notebook(nbs / "02_identification.ipynb", WRITE_REJECTED_MODEL)
    _notebook(nbs / "03_pfc_o_tuning.ipynb", WRITE_DESIGN.format(n1=2, env=ENV_KEEP_GOING))
    lines = []
    result = run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=lines.append,
                          keep_going=True)
    assert [f.stage for f in result.findings] == ["02_identification", "03_pfc_o_tuning"]
    assert any(line.startswith("KEEP GOING past 02_identification") for line in lines)
    from pneusid.gains import read_gains

    g = read_gains(out / "gains.json")  # the paper's design, unsafe only because its model was rejected
    assert g.verdict.reasons == ("model rejected by identification: free-run fit 45.6 % < 70 %; residuals not white",)
    for page in [out / "index.html", *_pages(out)]:
        assert "NOT FIT FOR THE TARGET" in page.read_text(), page
    assert "finished with --keep-going" in (out / "index.html").read_text()


def test_unsafe_design_stops_at_the_design_notebook(folders):
    nbs, data, out = folders
    # n1 = 1 on eq. (1): the zero at -0.73 becomes a ringing pole; the notebook writes it
    # only because the stand-in forces it when keep-going is set -- here it is not, so the
    # refusal happens in the notebook and names the reason
    _notebook(nbs / "03_pfc_o_tuning.ipynb", WRITE_DESIGN.format(n1=1, env=ENV_KEEP_GOING))
    with pytest.raises(PipelineError, match=r"03_pfc_o_tuning\.ipynb failed .*UnsafeDesignError: .*rings: "
                                            r"closed-loop pole -0\.7323"):
        run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None)
    result = run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None, keep_going=True)
    assert [f.what for f in result.findings] == ["design"]


def test_cli_run_keep_going_and_the_one_line_stop(folders, capsys):
    nbs, data, out = folders
    _notebook(nbs / "02_identification.ipynb", WRITE_REJECTED_MODEL)
    args = ["run", "--notebooks", str(nbs), "--data", str(data), "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pneusid run: error: pipeline stopped at 02_identification" in err
    assert main(args + ["--keep-going"]) == 0


def test_run_works_from_any_folder_and_defaults_to_the_package(tmp_path, monkeypatch):
    from pneusid.pipeline import default_data_dir, default_notebooks_dir, find_notebooks

    monkeypatch.chdir(tmp_path)
    assert (default_data_dir() / "manifest.json").is_file()
    assert [p.stem for p in find_notebooks(default_notebooks_dir())][:2] == ["01_excitation", "02_identification"]
    assert not Path("notebooks").exists()  # nothing relative to the current folder is needed


def test_pages_are_self_contained_and_code_hidden(folders):
    nbs, data, out = folders
    _notebook(nbs / "01_a.ipynb", "SECRET_CODE_TEXT = 41 + 1\nprint('answer', SECRET_CODE_TEXT)")
    result = run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None)
    run = result.notebooks[0]
    doc, full = run.html_path.read_text(), run.code_html_path.read_text()
    assert "SECRET_CODE_TEXT = 41" not in doc and "answer 42" in doc
    assert "SECRET_CODE_TEXT" in full and "answer 42" in full
    for text in (doc, full):
        # no script from the network (nbconvert's mermaid loader imports only when a page has a diagram)
        assert not re.findall(r'<script[^>]*src="(?:https?:)?//', text) and not re.findall(r'<script src="">', text)
        assert "if (!diagrams.length)" in text
    assert 'with code' in result.index_path.read_text()
