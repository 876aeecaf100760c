"""Tests of pneusid.fitness: a design run on the load cases on the twin, and the
verdicts of pneusid design / tune that include reaching the setpoint.

The reference is the scalar path every other command uses: the runtime controller
in closed loop with the scalar twin (pneusid.simulate.closed_loop on
pneusid.rig.Rig), measured by pneusid.metrics.run_step_metrics -- what
``pneusid simulate --plant rig`` prints as NOT REACHED.
"""

from pathlib import Path

import pytest

from pneusid.cli import main
from pneusid.fitness import check_load_cases
from pneusid.gains import design_gains
from pneusid.ident.block_oriented import hammerstein
from pneusid.ident.modelfile import write_model
from pneusid.logs import read_log
from pneusid.metrics import reached_setpoint, run_step_metrics
from pneusid.rig import PAPER_TWIN_FILE, Rig
from pneusid.simulate import closed_loop, single_step

DATA = Path(__file__).parents[1] / "data" / "experiments"
FAST_POLES = [0.5, 0.4, 0.3]


@pytest.fixture(scope="module")
def heavy_model():
    """The Hammerstein-OE model of the 10 kg vertical logs (the model of the setpoint-not-reached report)."""
    est = read_log(DATA / "identification_10kg_vertical_rig2.csv")
    val = read_log(DATA / "validation_10kg_vertical_rig2.csv")
    return hammerstein(est, na=2, nb=1, nk=2, integrator=True, validation=val)


@pytest.fixture(scope="module")
def heavy_model_file(heavy_model, tmp_path_factory):
    return write_model(tmp_path_factory.mktemp("heavy") / "h10.json", heavy_model)


def test_each_case_is_reached_exactly_when_the_scalar_twin_run_reaches_it(heavy_model):
    gains = design_gains(heavy_model, lam=0.95, n1=3, observer_poles=FAST_POLES)
    assert gains.safe  # the gate on the model says safe ...
    (verdict,) = check_load_cases([gains])
    assert not verdict.fit and "10 kg vertical" in verdict.unfit_cases  # ... the twin says otherwise
    for case in verdict.cases:
        load, _, orientation = case.case.split(" ")
        log = closed_loop(gains.controller(), Rig.from_file(PAPER_TWIN_FILE, seed=0),
                          single_step(100.0, duration_s=5.0), load_kg=float(load), orientation=orientation)
        m = run_step_metrics(log)
        assert case.reached == reached_setpoint(m.rise_time_s, m.settling_time_s), case
        assert case.steady_state_error_percent == pytest.approx(m.steady_state_error_percent, abs=1e-9)
        assert case.reachable
    reason = next(r for r in verdict.reasons() if r.startswith("not fit for 10 kg vertical"))
    c = next(c for c in verdict.cases if c.case == "10 kg vertical")
    assert f"(steady-state error {c.steady_state_error_percent:.2f} %)" in reason and "±2 % band" in reason


def test_the_pipeline_design_reaches_every_case():
    # the pipeline's model (Hammerstein-OE of the 0 kg logs) and its design, lambda 0.95, n1 3
    est = read_log(DATA / "identification_0kg_horizontal_rig2.csv")
    val = read_log(DATA / "validation_0kg_horizontal_rig2.csv")
    model = hammerstein(est, na=2, nb=1, nk=2, integrator=True, validation=val)
    (verdict,) = check_load_cases([design_gains(model, lam=0.95, n1=3)])
    assert verdict.fit and verdict.unfit_cases == () and len(verdict.cases) == 8
    assert verdict.summary().startswith("load cases: reaches the ±2 % band of a 100 mm step within 5 s")


def test_design_prints_the_cases_it_is_not_fit_for_and_every_threshold(heavy_model_file, tmp_path, capsys):
    out = tmp_path / "g.json"
    assert main(["design", "--model", str(heavy_model_file), "--lam", "0.95", "--n1", "3", "--observer-poles",
                 *map(str, FAST_POLES), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "verdict: safe on the model" in text and "delay margin 2.73 >= 0.5 samples" in text
    assert "load cases: NOT FIT for" in text and "- not fit for 10 kg vertical: the rod never settles" in text
    from pneusid.gains import read_gains

    assert "NOT FIT for" in read_gains(out).provenance["notes"]  # the file says it too
    # the gate's threshold is an option: the paper's observer refused at 0.5 sample, admitted at 0.2
    assert main(["design", "--model", str(heavy_model_file), "--lam", "0.95", "--n1", "3", "--no-load-cases"]) == 2
    assert "delay margin < 0.5" in capsys.readouterr().err
    assert main(["design", "--model", str(heavy_model_file), "--lam", "0.95", "--n1", "3", "--no-load-cases",
                 "--min-delay-margin", "0.2"]) == 0
    assert ">= 0.2 samples" in capsys.readouterr().out


def test_tune_says_which_threshold_failed_for_how_many_and_what_to_change(heavy_model_file, capsys):
    assert main(["tune", "--model", str(heavy_model_file), "--duration", "5"]) == 2
    err = capsys.readouterr().err
    assert "no candidate passes the design gate: of " in err and "fail min_delay_margin_samples = 0.5" in err
    assert "--observer-poles" in err and "--min-delay-margin" in err
    # with faster observer poles one candidate passes the gate; it does not get there: selected, marked
    assert main(["tune", "--model", str(heavy_model_file), "--duration", "5", "--observer-poles",
                 *map(str, FAST_POLES)]) == 0
    out = capsys.readouterr().out
    assert "NOTE: rule 'paper': none of the 1 candidates that pass the design gate reaches the ±2 % band" in out
    assert "10 kg vertical (1 of 1)" in out and "--robust --input-compensation" in out
    assert "load cases: NOT FIT for" in out and "- not fit for 10 kg vertical" in out


@pytest.fixture(scope="module")
def pipeline_model_file(tmp_path_factory):
    est = read_log(DATA / "identification_0kg_horizontal_rig2.csv")
    val = read_log(DATA / "validation_0kg_horizontal_rig2.csv")
    return write_model(tmp_path_factory.mktemp("pipeline") / "model.json",
                       hammerstein(est, na=2, nb=1, nk=2, integrator=True, validation=val))


@pytest.mark.parametrize("feature, options", [
    ("disturbance observer", ["--disturbance-observer"]),
    ("hold band", ["--hold-band", "0.5"]),
    ("input compensation", ["--input-compensation"]),
])
def test_design_says_whether_each_feature_at_its_defaults_is_worse_than_plain_and_by_how_much(
        pipeline_model_file, capsys, feature, options):
    import json

    import numpy as np

    from pneusid.fitness import NO_WORSE_ESS_POINTS, NO_WORSE_IAE_RATIO
    from pneusid.ident.modelfile import read_model
    from pneusid.loadcases import compare_designs

    assert main(["design", "--model", str(pipeline_model_file), "--lam", "0.95", "--n1", "3", *options,
                 "--json"]) == 0
    said = json.loads(capsys.readouterr().out)["against_plain_pfco"]
    assert said["n_draws"] == 20 and feature in said["features"]
    # recomputed here: the design with and without the feature on the 8 cases x 20 twins
    model = read_model(pipeline_model_file)
    kw = {"disturbance observer": {"disturbance_observer": True}, "hold band": {"hold_band_mm": 0.5},
          "input compensation": {"input_compensation": True}}[feature]
    t = compare_designs({"plain": design_gains(model, lam=0.95, n1=3), "feature": design_gains(model, lam=0.95, n1=3, **kw)},
                n_draws=20)
    t = t[t["reachable"]]
    worse_cases = []
    for case in said["cases"]:
        load, _, orientation = case["case"].split(" ")
        rows = t[(t["load_kg"] == float(load)) & (t["orientation"] == orientation)]
        for name in ("plain", "feature"):
            d = rows[rows["design"] == name]
            assert case[f"{name}_iae_median"] == pytest.approx(float(np.median(d["iae_mm_s"])), abs=1e-12)
            assert case[f"{name}_iae_worst"] == pytest.approx(float(d["iae_mm_s"].max()), abs=1e-12)
            assert case[f"{name}_ess_worst"] == pytest.approx(float(d["steady_state_error_percent"].abs().max()))
        worse = any(case[f"feature_iae_{s}"] > NO_WORSE_IAE_RATIO * case[f"plain_iae_{s}"] or
                    case[f"feature_ess_{s}"] > NO_WORSE_IAE_RATIO * case[f"plain_ess_{s}"] + NO_WORSE_ESS_POINTS
                    for s in ("median", "worst"))
        assert case["worse"] == worse
        worse_cases += [case["case"]] if worse else []
    assert said["no_worse"] == (not worse_cases)
    # the text says the same, case by case, with the figures
    assert main(["design", "--model", str(pipeline_model_file), "--lam", "0.95", "--n1", "3", *options]) == 0
    text = capsys.readouterr().out
    if worse_cases:
        assert f"WORSE in {len(worse_cases)} case(s)" in text
        for name in worse_cases:
            assert f"  - {name}: " in text
    else:
        assert "no worse in any case" in text


def test_a_design_of_another_plant_is_not_run_on_the_twin(tmp_path, capsys):
    # a positioning rig at 1 kHz driven in volts (the EMPS benchmark's kind): a valid design for that
    # plant, which the 10 ms pneumatic twin in PWM counts would run meaninglessly
    import numpy as np

    from pneusid.errors import ParameterError
    from pneusid.fitness import twin_mismatch
    from pneusid.ident.modelfile import PAPER_EQ1
    from pneusid.model import PolynomialModel

    a = np.convolve([1.0, -1.0], [1.0, -0.9978])
    fast = PolynomialModel(a, [0.0, 3.7e-4], 0.001, input_unit="V")
    volts = PolynomialModel(PAPER_EQ1.a, PAPER_EQ1.b, PAPER_EQ1.ts_s, input_unit="V")
    g_fast = design_gains(fast, lam=0.99, n1=5, observer_poles=[0.9, 0.9])
    g_volts = design_gains(volts, lam=0.95, n1=2)
    assert twin_mismatch(g_fast) == "the design samples at Ts = 0.001 s and the twin paper_twin.rig.json at 0.01 s"
    assert twin_mismatch(g_volts) == "the model's input is in 'V' and the twin paper_twin.rig.json takes PWM counts"
    assert twin_mismatch(design_gains(PAPER_EQ1, lam=0.95, n1=2)) is None
    with pytest.raises(ParameterError, match=r"designs\[0\] cannot run on the twin: the design samples at Ts = 0\.001"):
        check_load_cases([g_fast])
    # the batched loop refuses a law at another sample time whatever it is given as
    from pneusid import montecarlo as mc

    with pytest.raises(ParameterError, match=r"designs\[0\] was designed at Ts = 0\.001 s but the twin samples at "
                                             r"Ts = 0\.01 s"):
        mc.evaluate_scenarios([(g_fast.design, g_fast.observer)], mc.ScenarioSet(n_draws=1), duration_s=1.0)
    # the command line designs it and says why the load cases were not run
    model = write_model(tmp_path / "fast.json", fast)
    assert main(["design", "--model", str(model), "--lam", "0.99", "--n1", "5", "--observer-poles", "0.9", "0.9",
                 "-o", str(tmp_path / "g.json")]) == 0
    out = capsys.readouterr().out
    assert "saturation ±255 V" in out
    assert ("load cases: not run: the design samples at Ts = 0.001 s and the twin paper_twin.rig.json at 0.01 s; "
            "give --rig a twin of the plant the model is of, or --no-load-cases") in out
