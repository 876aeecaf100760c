"""Tests of the ``pneusid tune`` and ``pneusid simulate`` subcommands."""

import json

import numpy as np
import pytest

from pneusid.cli import main
from pneusid.logs import read_log
from pneusid.metrics import step_metrics
from pneusid.ident.modelfile import PAPER_EQ1, write_model
from pneusid.tuning import select, tune_grid


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    model = write_model(d / "eq1.json", PAPER_EQ1)
    gains = d / "gains.json"
    assert main(["design", "--model", str(model), "--lam", "0.95", "--n1", "2", "-o", str(gains)]) == 0
    return model, gains


def test_tune_json_matches_library(files, capsys):
    model, _ = files
    capsys.readouterr()
    assert main(["tune", "--model", str(model), "--n1-max", "10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    row = select(tune_grid(PAPER_EQ1, n1_max=10), "paper")
    assert out["n_designs"] == 19 * 10
    assert out["selected"]["n1"] == row["n1"] and out["selected"]["lam"] == row["lam"]
    assert out["selected"]["iae_mm_s"] == pytest.approx(row["iae_mm_s"])
    assert out["top"][0]["n1"] == row["n1"]


def test_tune_text_rule(files, capsys):
    model, _ = files
    capsys.readouterr()
    assert main(["tune", "--model", str(model), "--n1-max", "5", "--rule", "min_iae_no_overshoot",
                 "--top", "3"]) == 0
    text = capsys.readouterr().out
    assert "selected: lambda =" in text and "min_iae_no_overshoot" in text


def test_tune_bad_lambda(files, capsys):
    model, _ = files
    assert main(["tune", "--model", str(model), "--n1-max", "3", "--lam-chosen", "0.97"]) == 2
    assert "no stable design with lam = 0.97" in capsys.readouterr().err


def test_simulate_model_json_and_log(files, tmp_path, capsys):
    _, gains = files
    capsys.readouterr()
    assert main(["simulate", "--gains", str(gains), "--step", "100", "--duration", "3",
                 "--log-dir", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    log = read_log(out["log"])
    m = step_metrics(log.time_s, log.position_mm, r_final=100.0, u=log.u_pwm)
    assert out["metrics"]["iae_mm_s"] == pytest.approx(m.iae_mm_s)
    assert out["metrics"]["overshoot_percent"] == 0.0
    assert log.entry.controller == "PFC-O" and log.is_simulated
    assert np.all(np.abs(log.u_pwm) <= 255)


def test_simulate_rig_text(files, capsys):
    _, gains = files
    capsys.readouterr()
    assert main(["simulate", "--gains", str(gains), "--step", "50", "--plant", "rig",
                 "--load-kg", "10", "--orientation", "vertical", "--duration", "5"]) == 0
    text = capsys.readouterr().out
    assert "rig (vertical, 10 kg)" in text and "IAE" in text


def test_simulate_says_when_the_setpoint_was_clamped(files, capsys):
    # a step to 195 mm (inside the stroke, outside it less the 20 mm margin): clamped to 180
    _, gains = files
    capsys.readouterr()
    code = main(["simulate", "--gains", str(gains), "--step", "195", "--plant", "rig", "--duration", "4", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["setpoint_clamps"] == 400 and code == 1  # every sample; 195 mm is not reached
    assert abs(out["final_position_mm"] - 180.0) < 2.0
    main(["simulate", "--gains", str(gains), "--step", "100", "--plant", "rig", "--duration", "1", "--json"])
    assert json.loads(capsys.readouterr().out)["setpoint_clamps"] == 0
    main(["simulate", "--gains", str(gains), "--step", "195", "--plant", "rig", "--duration", "1"])
    assert "setpoint clamped     into 20..180 mm" in capsys.readouterr().out


def test_simulate_load_on_model_is_refused(files, capsys):
    _, gains = files
    assert main(["simulate", "--gains", str(gains), "--load-kg", "5"]) == 2
    # named by the option typed (issue 8)
    assert "--load-kg must be 0 with --plant model (the linear model carries no load)" in capsys.readouterr().err


def test_tune_robust_writes_gated_gains_and_the_study_the_library_gives(files, tmp_path, capsys):
    import concurrent.futures as cf

    from pneusid.gains import read_gains
    from pneusid.montecarlo import ScenarioSet
    from pneusid.rig import paper_twin
    from pneusid.tuning import RobustSettings, robust

    model, _ = files
    gains, study = tmp_path / "robust.json", tmp_path / "study.json"
    capsys.readouterr()
    argv = ["tune", "--robust", "--model", str(model), "--scenarios", "1", "--popsize", "2", "--maxiter", "2",
            "--seed", "4", "--chunk-size", "4", "-o", str(gains), "--study", str(study), "--json"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert any(ln.startswith("robust: generation 2/2: best lam = ") for ln in err.splitlines())  # on stderr
    lib = robust(PAPER_EQ1, RobustSettings(seed=4, popsize=2, maxiter=2, chunk_size=4),
                 scenarios=ScenarioSet(rig=paper_twin(), n_draws=1, seed=4), executor=cf.ThreadPoolExecutor(2))
    assert (doc["chosen"]["lam"], doc["chosen"]["n1"]) == (lib.lam, lib.n1)
    assert doc["objective_value"] == lib.objective and doc["objective_unit"] == "mm·s"
    g = read_gains(gains)
    assert g.safe and g.design.lam == lib.lam and g.design.n1 == lib.n1
    np.testing.assert_array_equal(g.observer.Kob, lib.observer.Kob)
    assert json.loads(study.read_text())["table"] == doc["table"]
    assert [r["iae_worst_mm_s"] for r in doc["table"]] == lib.table["iae_worst_mm_s"].tolist()
    assert doc["paper_rule"]["n1"] == 2 and doc["conditions"]["scenarios"].startswith("1 draw(s) × 8 load case(s)")


def test_tune_robust_text(files, capsys):
    model, _ = files
    capsys.readouterr()
    assert main(["tune", "--robust", "--model", str(model), "--scenarios", "1", "--popsize", "1",
                 "--maxiter", "1"]) == 0
    out = capsys.readouterr().out
    # not a terminal: the generations' lines, no bar redrawn with carriage returns
    assert "robust: generation 1/1: best lam = " in out and "\r" not in out
    assert "verdict: safe" in out and "paper rule (lambda = 0.95, n1 = 2) on the same scenarios" in out
    assert "10.0    vertical" in out


def test_tune_robust_checks_each_search_option_once(files, capsys):
    """pneusid tune --robust hands its search options to the library unchecked: RobustSettings and
    ScenarioSet check each once, at their edge (their messages name the option typed), and the
    search does not check them again each generation."""
    from unittest import mock

    import pneusid._validate as v

    model, _ = files
    capsys.readouterr()
    with mock.patch.object(v, "integer", wraps=v.integer) as integer, \
            mock.patch.object(v, "real", wraps=v.real) as real:
        assert main(["tune", "--robust", "--model", str(model), "--scenarios", "1", "--popsize", "1",
                     "--maxiter", "1", "--chunk-size", "8", "--max-ms", "2.5", "--quantile", "0.9"]) == 0
    names = [str(c.args[1]) for c in integer.call_args_list + real.call_args_list]
    # one check each: RobustSettings (popsize, maxiter, max_ms, objective), ScenarioSet (n_draws); the
    # chunk size once more by the one other library call it goes to (the paper rule's evaluate_scenarios)
    for name in ("popsize", "maxiter", "max_ms", "objective", "n_draws"):
        assert names.count(name) == 1, (name, names.count(name))
    assert names.count("chunk_size") == 2
    assert not [n for n in names if n in ("--popsize", "--maxiter", "--chunk-size", "--max-ms", "--quantile",
                                          "--scenarios", "--seed", "--n1-max")]
    # the search options the library is given are those typed
    assert "quantile 0.9 IAE" in capsys.readouterr().out


def test_tune_robust_on_a_dask_scheduler_gives_the_local_result(files, capsys, local_cluster):
    model, _ = files
    argv = ["tune", "--robust", "--model", str(model), "--scenarios", "1", "--popsize", "1", "--maxiter", "2",
            "--chunk-size", "100", "--json"]
    capsys.readouterr()
    assert main(argv + ["--scheduler", local_cluster.scheduler_address]) == 0
    on_dask = json.loads(capsys.readouterr().out)
    assert main(argv) == 0
    local = json.loads(capsys.readouterr().out)
    assert on_dask["conditions"]["executor"] == f"dask {local_cluster.scheduler_address}"
    assert local["conditions"]["executor"] == "this process (one chunk)"
    for key in ("chosen", "objective_value", "table", "paper_rule"):
        assert on_dask[key] == local[key], key


def test_simulate_from_a_start_position_draws_the_run(files, tmp_path, capsys):
    """--start-mm: the rod starts there and the controller at that reading; --plot draws it."""
    from pneusid.gains import read_gains
    from pneusid.rig import PAPER_TWIN_FILE, Rig
    from pneusid.simulate import closed_loop, single_step

    _, gains = files
    png = tmp_path / "run.png"
    capsys.readouterr()
    assert main(["simulate", "--gains", str(gains), "--plant", "rig", "--start-mm", "150", "--step", "-100",
                 "--duration", "3", "--plot", str(png), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["start_mm"] == 150.0 and out["plot"] == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the same run through the library: the rod starts at 150 mm, the controller at that reading
    rig = Rig.from_file(PAPER_TWIN_FILE, seed=0)
    log = closed_loop(read_gains(gains).controller(), rig, single_step(-100.0, duration_s=3.0, initial_mm=150.0),
                      initial_position_mm=150.0, reset_at_reading=True)
    assert log.position_mm[0] == pytest.approx(150.0, abs=0.05)
    assert abs(log.position_mm[-1] - 50.0) < 2.0
    m = step_metrics(log.time_s, log.position_mm, r_final=50.0, y_initial=float(log.position_mm[0]), u=log.u_pwm)
    assert out["metrics"]["iae_mm_s"] == pytest.approx(m.iae_mm_s)


@pytest.mark.parametrize("argv, message", [
    (["--start-mm", "150", "--step", "100"], "puts the setpoint at 250 mm, outside the cylinder's 0..200 mm"),
    (["--start-mm", "-5"], "--start-mm"),
    (["--start-mm", "100", "--step", "0"], "--step must not be 0 mm"),
])
def test_simulate_start_outside_the_stroke_is_refused(files, argv, message, tmp_path, capsys):
    _, gains = files
    png = tmp_path / "never.png"
    assert main(["simulate", "--gains", str(gains), "--plant", "rig", *argv, "--plot", str(png)]) == 2
    assert message in capsys.readouterr().err
    assert not png.exists()


@pytest.mark.parametrize("bad", ["1.5", "0", "nan"])
def test_tune_bad_lam_chosen_names_the_option(files, capsys, bad):
    model, _ = files
    assert main(["tune", "--model", str(model), "--n1-max", "3", "--lam-chosen", bad]) == 2
    assert "--lam-chosen must be a finite number > 0 and < 1" in capsys.readouterr().err


def test_tune_grid_checks_each_lambda_once():
    """tune_grid checks its λ grid and chosen λ once each, at its edge; the law it runs them
    through (pfc.checked_law) does not check them again."""
    from unittest import mock

    import pneusid.pfc
    import pneusid.tuning

    with mock.patch.object(pneusid.tuning, "check_lam", wraps=pneusid.tuning.check_lam) as edge, \
            mock.patch.object(pneusid.pfc, "check_lam", wraps=pneusid.pfc.check_lam) as inner:
        df = tune_grid(PAPER_EQ1, n1_max=3, duration_s=2.0)
    assert [c.args[1] for c in edge.call_args_list] == ["lam_values", "chosen_lam"]
    assert inner.call_count == 0 and len(df) == 19 * 3
