"""The design gate (pneusid.gate.check_design) and the export gate (gains, codegen, CLI): issue 10 §1.

The unsafe design of the issue: the mean-detrended ARX(3,3,1) of the shipped 0 kg logs,
lambda = 0.95, n1 = 1 -- the law cancels the model's zero at -2.86, which becomes a
closed-loop pole outside the unit circle.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from pneusid.cli import main
from pneusid.codegen import c_header, write_c_header
from pneusid.controllers import closed_loop_matrices
from pneusid.errors import GainsFormatError, ParameterError, UnsafeDesignError
from pneusid.gains import build_gains, read_gains, write_gains
from pneusid.ident import arx
from pneusid.logs import find_run
from pneusid.ident.modelfile import PAPER_EQ1, write_model
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.gate import check_design, ringing
from pneusid.pfc import design_pfc

SHIPPED = Path(__file__).resolve().parents[1] / "data" / "experiments"


@pytest.fixture(scope="module")
def shipped_model(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gate")
    est = find_run("identification_0kg_horizontal", SHIPPED)
    val = find_run("validation_0kg_horizontal", SHIPPED)
    result = arx(est, na=3, nb=3, nk=1, detrend="mean", validation=val)
    return write_model(folder / "model.json", result, logs=[est, val])


def _zeros(model_path):
    from pneusid.ident.modelfile import read_model

    return read_model(model_path).zeros


def test_the_issue_example_is_unstable_by_its_own_zero(shipped_model):
    from pneusid.ident.modelfile import read_model

    model = read_model(shipped_model)
    d = design_pfc(model, lam=0.95, n1=1)
    o = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    verdict = check_design(d, o)
    # the pole outside the unit circle is the model's zero outside it (n1 = 1 cancels the zeros)
    outside = [z for z in model.zeros if abs(z) > 1]
    assert len(outside) == 1 and outside[0].real < -2.5
    assert verdict.status == "unsafe" and not verdict.checks["pfc_loop_stable"]
    assert f"{outside[0].real:.4g}" in verdict.reasons[0]
    # the augmented loop (plant state and estimate) is judged from its own matrix
    Acl, _, _ = closed_loop_matrices(d, o)
    assert np.max(np.abs(np.linalg.eigvals(Acl))) == pytest.approx(abs(outside[0]), rel=1e-6)


def test_paper_design_passes_and_n1_1_rings_on_eq1():
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    ok = check_design(d, design_observer(d.A, d.C, PAPER_OBSERVER_POLES))
    assert ok.safe and ok.reasons == ()
    assert ok.checks["dominant_distance_to_lam"] == pytest.approx(abs(0.9502 - 0.95), abs=1e-3)
    bad = check_design(design_pfc(PAPER_EQ1, lam=0.95, n1=1))
    assert not bad.safe and bad.reasons[0].startswith("rings: closed-loop pole -0.7323")


def test_off_target_dominant_pole_is_refused():
    # lambda = 0.2 with a far coincidence point: the dominant pole is the plant's slow one
    d = design_pfc(PAPER_EQ1, lam=0.2, n1=30)
    dominant = d.closed_loop_poles[0]
    assert abs(dominant - 0.2) > 0.05
    v = check_design(d, lam_tolerance=0.05)
    assert not v.safe and "off target" in " ".join(v.reasons)
    assert check_design(d, lam_tolerance=1.0, max_ringing_modulus=1.0).safe
    with pytest.raises(ParameterError, match="lam_tolerance must be a finite number > 0"):
        check_design(d, lam_tolerance=0.0)


def test_ringing_definition():
    assert ringing([-0.6, 0.6, 0.3 + 0.45j, 0.3 + 0.3j, np.nan]).tolist() == [True, False, True, False, False]


def test_model_rejected_by_identification_makes_the_design_unsafe():
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    v = check_design(d, model_verdict="reject", model_reasons=["fit 45.6 % < 70 %"])
    assert not v.safe and v.reasons == ("model rejected by identification: fit 45.6 % < 70 %",)


def test_write_refuses_unsafe_then_forced_needs_a_second_force(tmp_path, shipped_model):
    from pneusid.ident.modelfile import read_model

    model = read_model(shipped_model)
    d = design_pfc(model, lam=0.95, n1=1)
    o = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    with pytest.raises(UnsafeDesignError, match=r"g\.json: refusing to write an unsafe design: unstable"):
        write_gains(tmp_path / "g.json", build_gains(d, o, model=model))
    assert not (tmp_path / "g.json").exists()
    path = write_gains(tmp_path / "g.json", build_gains(d, o, model=model, force=True))
    doc = json.loads(path.read_text())
    assert doc["version"] == 3 and doc["verdict"]["status"] == "unsafe" and doc["verdict"]["forced"] is True
    g = read_gains(path)
    with pytest.raises(UnsafeDesignError, match=r"refusing to build its controller: the design is unsafe \(written with --force\)"):
        g.controller()
    with pytest.raises(UnsafeDesignError, match="refusing to generate C"):
        c_header(g)
    with pytest.raises(UnsafeDesignError, match="refusing to generate C"):
        write_c_header(path, tmp_path / "g.h")
    assert not (tmp_path / "g.h").exists()
    assert "UNSAFE DESIGN" in c_header(g, allow_unsafe=True)
    assert g.controller(allow_unsafe=True).step(0.0, 10.0) != 0.0


def test_a_file_claiming_safe_for_an_unsafe_design_is_refused(tmp_path):
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=1)  # rings
    o = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    path = write_gains(tmp_path / "g.json", build_gains(d, o, force=True))
    doc = json.loads(path.read_text())
    doc["verdict"].update(status="safe", reasons=[], forced=False)
    path.write_text(json.dumps(doc))
    with pytest.raises(GainsFormatError, match=r"\$\.verdict\.status: the file says 'safe' but the design gate"):
        read_gains(path)


def test_version_1_files_still_read_and_are_gated(tmp_path):
    for n1, status in ((2, "safe"), (1, "unsafe")):
        d = design_pfc(PAPER_EQ1, lam=0.95, n1=n1)
        o = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
        path = write_gains(tmp_path / f"g{n1}.json", build_gains(d, o, force=True))
        doc = json.loads(path.read_text())
        doc["version"] = 1
        del doc["verdict"], doc["robustness"], doc["command"], doc["observer"]["disturbance"]
        path.write_text(json.dumps(doc))
        g = read_gains(path)
        assert g.format_version == 1 and g.verdict.status == status
        assert set(g.robustness) == {"pfc-o", "state-feedback"}
        if status == "unsafe":
            with pytest.raises(UnsafeDesignError, match="refusing to build its controller"):
                g.controller()
    doc["verdict"] = {"status": "safe", "reasons": [], "forced": False, "checks": {}}
    path.write_text(json.dumps(doc))
    with pytest.raises(GainsFormatError, match=r"\$: should not be valid under|is not valid under any|\$"):
        read_gains(path)


def test_cli_design_refuses_names_the_pole_and_force_writes_unsafe(tmp_path, shipped_model, capsys):
    out = tmp_path / "gains.json"
    args = ["design", "--model", str(shipped_model), "--lam", "0.95", "--n1", "1", "-o", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "refused: unstable" in err and "-2.86" in err and "--force" in err
    assert not out.exists()
    assert main(args + ["--force"]) == 0
    text = capsys.readouterr().out
    assert "verdict: UNSAFE" in text and "delay margin" in text and "Ms" in text
    header = tmp_path / "g.h"
    assert main(["codegen", "--gains", str(out), "-o", str(header)]) == 2
    assert "refusing to generate C: the design is unsafe" in capsys.readouterr().err
    assert not header.exists()
    assert main(["simulate", "--gains", str(out)]) == 2
    assert "--force-unsafe" in capsys.readouterr().err
    assert main(["codegen", "--gains", str(out), "-o", str(header), "--force-unsafe"]) == 0
    assert header.read_text().startswith("/*\n * !!! UNSAFE DESIGN")


def test_cli_forced_unsafe_simulation_measures_the_chatter(tmp_path, shipped_model, capsys):
    out = tmp_path / "gains.json"
    main(["design", "--model", str(shipped_model), "--lam", "0.95", "--n1", "1", "-o", str(out), "--force"])
    capsys.readouterr()
    assert main(["simulate", "--gains", str(out), "--force-unsafe", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    # the issue's "u flips between -255 and +255 every sample", measured after settling
    assert doc["verdict"] == "unsafe"
    assert doc["metrics"]["u_sign_changes_settled"] > 100 and doc["metrics"]["u_rms_settled_pwm"] > 200


def test_cli_simulate_says_when_the_rod_does_not_reach(tmp_path, capsys):
    model = write_model(tmp_path / "m.json", PAPER_EQ1)
    gains = tmp_path / "g.json"
    assert main(["design", "--model", str(model), "--lam", "0.95", "--n1", "2", "-o", str(gains)]) == 0
    capsys.readouterr()
    rc = main(["simulate", "--gains", str(gains), "--plant", "rig", "--load-kg", "50",
               "--orientation", "vertical", "--duration", "2"])
    out = capsys.readouterr().out
    assert rc == 1 and "NOT REACHED: the rod never reached 90 % of the step" in out


def test_simulate_help_has_no_literal_percent_signs(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    assert "%%" not in capsys.readouterr().out


def test_cli_tune_writes_the_selected_design(tmp_path, capsys):
    model = write_model(tmp_path / "m.json", PAPER_EQ1)
    out = tmp_path / "tuned.json"
    assert main(["tune", "--model", str(model), "--n1-max", "4", "--duration", "2", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    g = read_gains(out)
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    assert (g.design.lam, g.design.n1) == (0.95, 2) and np.array_equal(g.design.K, d.K)
    assert g.safe and "PFC-O loop at the plant input: gain margin" in text and f"written to {out}" in text


def test_the_45_percent_fit_model_gives_a_design_refused_as_fragile(tmp_path):
    # the issue's second example: ARX(3,3,1) of the shipped 10 kg vertical logs, fit ~46 %;
    # lambda = 0.95, n1 = 2 is stable and on target, but a fraction of a sample of extra
    # delay destabilises it -- the gate refuses it whatever identification says
    est = find_run("identification_10kg_vertical", SHIPPED)
    val = find_run("validation_10kg_vertical", SHIPPED)
    result = arx(est, na=3, nb=3, nk=1, detrend="mean", validation=val)
    # (issue 9: the ~46 % the issue quotes removed the validation run's own mean; with the estimation
    # trend applied to the validation run, as MATLAB does, the fit reads ~77 %, and identification
    # rejects the model anyway -- its estimated slow pole lies beyond the unit circle)
    assert result.verdict.status == "reject" and not result.verdict.checks["stability"].passed
    d = design_pfc(result, lam=0.95, n1=2)
    o = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    v = check_design(d, o)
    assert v.checks["pfc_o_loop_stable"] and v.checks["dominant_distance_to_lam"] < 0.05
    assert not v.safe and v.reasons[0].startswith("fragile: the PFC-O loop at the plant input goes unstable")
    assert v.checks["delay_margin_samples"] < 0.5
    assert check_design(d, o, min_delay_margin_samples=0.0).safe
