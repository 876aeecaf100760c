"""`pneusid run` end to end on the shipped logs: the report a new user opens.

Runs the whole pipeline once (all notebooks, headless) into a temporary report
folder and checks what issue 5 promises of it.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pneusid.gains import read_gains
from pneusid.ident.modelfile import read_model
from pneusid.report import GAINS_FILE, LOAD_CASES_STEM, MODEL_FILE, REPRODUCTION_STEM, summarise

from test_report import links_of

ROOT = Path(__file__).parents[1]
DATA = ROOT / "data" / "experiments"
INDICES = ("settling_time_s", "rise_time_s", "steady_state_error_percent", "iae_mm_s")


# `report`: the session's one `pneusid run` on the shipped logs (tests/conftest.py).


@pytest.mark.slow
def test_index_links_resolve_to_non_empty_files(report):
    index = report / "index.html"
    hrefs = links_of(index)
    assert any(h.startswith("notebooks/") for h in hrefs)
    for name in ("01_excitation", "02_identification", "03_pfc_o_tuning", "04_load_cases", "05_paper_reproduction",
                 "06_twin_calibration", "07_robust_tuning"):
        assert f"notebooks/{name}.html" in hrefs
    for h in hrefs:
        assert (report / h).stat().st_size > 0, h
    for stem in (LOAD_CASES_STEM, REPRODUCTION_STEM):
        assert f"{stem}.csv" in hrefs and f"{stem}.json" in hrefs
    assert GAINS_FILE in hrefs and any(h.endswith(".png") for h in hrefs)


@pytest.mark.slow
def test_load_case_table_has_eight_cases_with_all_indices(report):
    cases = pd.read_csv(report / f"{LOAD_CASES_STEM}.csv")
    assert len(cases) == 8
    assert set(zip(cases["load_kg"], cases["orientation"])) == {
        (float(kg), o) for kg in (0, 1, 5, 10) for o in ("horizontal", "vertical")
    }
    assert np.isfinite(cases[list(INDICES)].to_numpy(float)).all()
    assert (cases["provenance"] == "simulated").all()
    # the u chatter after settling, measured per case (issue 10 §2)
    assert {"u_sign_changes_settled", "u_rms_settled_pwm"} <= set(cases.columns)


@pytest.mark.slow
def test_index_is_the_document_of_issue_10(report):
    text = (report / "index.html").read_text()
    for section in ("verdict", "model", "design", "load-cases", "paper"):
        assert f'<section id="{section}">' in text
    gains = read_gains(report / GAINS_FILE)
    assert gains.safe and "design gate: safe" in text
    m = gains.robustness["pfc-o"]
    assert f"{m.ms:.3f}" in text and f"{m.delay_margin_samples:.2f}" in text  # margins shown as computed
    for stem in ("design_alternatives", "load_cases_pi", "loading_effects"):
        assert (report / f"{stem}.csv").is_file()
    assert "u chatter after settling" in text and "PI baseline on the same rig" in text
    assert "unexplained" in text and "reproduced" in text


@pytest.mark.slow
def test_summary_numbers_equal_the_model_and_gains_files(report):
    model = read_model(report / MODEL_FILE)
    gains = read_gains(report / GAINS_FILE)
    summary = summarise(report)
    assert summary.fit_percent == model.figures["validation_fit_percent"] == model.fit_percent
    assert (summary.lam, summary.n1) == (gains.design.lam, gains.design.n1)
    text = (report / "index.html").read_text()
    assert f"{model.fit_percent:.1f} %" in text
    assert f"λ = {gains.design.lam:.2f} and coincidence point n1 = {gains.design.n1}" in text
    # The gains came from the model the identification notebook wrote.
    np.testing.assert_array_equal(gains.model.a, model.a)


@pytest.mark.slow
def test_rerun_gives_the_same_numbers(report):
    """Same seeds, same numbers: rerunning the load cases over the report
    reproduces its table byte for byte (04 rebuilds its own run folder)."""
    from pneusid.pipeline import run_notebook

    table = report / f"{LOAD_CASES_STEM}.csv"
    before = table.read_bytes()
    run_notebook(ROOT / "notebooks" / "04_load_cases.ipynb", data_dir=DATA, report_dir=report)
    assert table.read_bytes() == before


@pytest.mark.slow
def test_changing_lambda_in_03_changes_the_exported_design(report, tmp_path):
    """What a user does in JupyterLab: change CHOSEN_LAM in 03, rerun, see it."""
    import shutil

    from pneusid.pipeline import run_notebook

    copy = tmp_path / "report"
    shutil.copytree(report, copy)
    before = read_gains(copy / GAINS_FILE)
    run_notebook(ROOT / "notebooks" / "03_pfc_o_tuning.ipynb", data_dir=DATA, report_dir=copy,
                 parameters={"CHOSEN_LAM": 0.8})
    after = read_gains(copy / GAINS_FILE)
    assert before.design.lam == 0.95 and after.design.lam == 0.8
    assert not np.allclose(after.design.K, before.design.K)



@pytest.mark.slow
def test_calibrated_twin_meets_the_paper_load_case_targets(report):
    """Issue 11: the load-case table `make run` writes, on the twin calibrated to
    Tables 2-4, has every paper-valued IAE and rise time within +-20 % of the
    paper's, a horizontal 10 kg / 0 kg IAE ratio >= 1.2 (paper 1.38), and
    10 kg vertical as the worst case."""
    from pneusid.calibration import check_paper_targets

    check = check_paper_targets(pd.read_csv(report / f"{LOAD_CASES_STEM}.csv"))
    assert len(check.cases) == 14  # 7 paper-valued cases x (IAE, rise time)
    assert check.met, check.describe()
