"""Tests of pneusid.checkrun and ``pneusid check-run``: a measured run beside its prediction.

The "measured" logs are made by the twin and written through pneusid.logs.write_log with
provenance "measured", as a rig's would be: a log of the same twin must be predicted
exactly (a round trip), and a log of a twin with three times the friction must differ
in the direction half the valve conductance moves a step (a slower rise, a larger IAE).
"""

import dataclasses
import json

import numpy as np
import pytest

from pneusid.checkrun import METRICS, PREDICTIONS, check_run
from pneusid.cli import main
from pneusid.errors import PneusidError
from pneusid.gains import build_gains, read_gains, write_gains
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.logs import ManifestEntry, Provenance, make_frame, read_log, write_log
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import design_pfc
from pneusid.rig import PAPER_TWIN_FILE, Rig
from pneusid.simulate import closed_loop, multi_step

LEVELS_MM = (100.0, 150.0, 100.0)


@pytest.fixture(scope="module")
def gains_path(tmp_path_factory):
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    o = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    return write_gains(tmp_path_factory.mktemp("gains") / "gains.json", build_gains(d, o, model=PAPER_EQ1))


def _measure(folder, gains, params, run_id, *, load_kg=0.0, orientation="horizontal"):
    """A closed-loop run of `params`' twin written as a measured log (with manifest entry)."""
    run = closed_loop(gains.controller(), Rig(params), multi_step(LEVELS_MM, duration_s=4.5),
                      initial_position_mm=50.0, load_kg=load_kg, orientation=orientation,
                      reset_at_reading=True)
    d = run.data
    frame = make_frame(time_s=d.time_s, u_pwm=d.u_pwm, valve_a_duty=d.valve_a_duty,
                       valve_b_duty=d.valve_b_duty, position_mm=d.position_mm, p1_mpa=d.p1_mpa,
                       setpoint_mm=d.setpoint_mm)
    entry = ManifestEntry(run_id, f"{run_id}.csv", "closed-loop", run.ts_s, load_kg, orientation, "PFC-O",
                          Provenance("measured"))
    return write_log(folder / entry.file, frame, entry)


@pytest.fixture(scope="module")
def measured(tmp_path_factory, gains_path):
    folder = tmp_path_factory.mktemp("measured")
    gains = read_gains(gains_path)
    twin = Rig.from_file(PAPER_TWIN_FILE).params
    slow = dataclasses.replace(twin, inlet_conductance_dm3_s_bar=twin.inlet_conductance_dm3_s_bar / 2,
                               outlet_conductance_dm3_s_bar=twin.outlet_conductance_dm3_s_bar / 2)
    return {"same": _measure(folder, gains, twin, "same-twin", load_kg=5.0, orientation="vertical"),
            "slow": _measure(folder, gains, slow, "slow-twin")}


def test_a_log_of_the_same_twin_is_predicted_exactly(gains_path, measured):
    log = read_log(measured["same"])
    assert log.entry.provenance.source == "measured"
    c = check_run(log, read_gains(gains_path))
    assert (c.load_kg, c.orientation) == (5.0, "vertical")  # from the manifest entry
    assert c.exact
    np.testing.assert_array_equal(c.predicted["twin"].position_mm, log.position_mm)
    np.testing.assert_array_equal(c.predicted["twin"].u_pwm, log.u_pwm)
    assert np.all(c.metrics["twin_minus_measured"].fillna(0.0) == 0.0)
    # the load-free linear model does not follow a 5 kg vertical run exactly
    assert c.errors.loc["linear", "position_rms_mm"] > 0.1


def test_half_the_valve_conductance_rises_slower_than_predicted(gains_path, measured):
    c = check_run(measured["slow"], read_gains(gains_path))
    assert not c.exact
    assert c.errors.loc["twin", "position_rms_mm"] > 0.1
    by = {m: c.metrics[c.metrics.metric == m] for m in ("rise_time_s", "iae_mm_s")}
    assert list(by["rise_time_s"].r_to_mm) == list(LEVELS_MM)  # 50 -> 100 -> 150 -> 100 mm
    # half the flow moves the rod at about half the speed: every step rises later than the twin says
    assert (by["rise_time_s"].twin_minus_measured < 0).all()
    assert (by["iae_mm_s"].twin_minus_measured < 0).all()
    assert set(c.metrics.metric) == set(METRICS)
    for name in PREDICTIONS:
        np.testing.assert_allclose(c.metrics[f"{name}_minus_measured"],
                                   c.metrics[name] - c.metrics["measured"])


def test_cli_prints_plots_and_writes_json(gains_path, measured, tmp_path, capsys):
    code = main(["check-run", str(measured["same"]), str(measured["slow"]), "--gains", str(gains_path),
                 "--plot", str(tmp_path / "fig")])
    out = capsys.readouterr().out
    assert code == 0
    assert "the twin's prediction equals the run sample for sample" in out
    assert out.count("overshoot_percent") == 2 * len(LEVELS_MM)
    assert (tmp_path / "fig" / "same-twin.check.png").stat().st_size > 10_000
    assert (tmp_path / "fig" / "slow-twin.check.png").is_file()
    assert main(["check-run", str(measured["slow"]), "--gains", str(gains_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    (run,) = doc["runs"]
    assert run["run"] == "slow-twin" and not run["exact"]
    assert run["errors"]["twin"]["position_rms_mm"] > 0.1


def test_figure_axes_are_titled_with_units(gains_path, measured):
    from pneusid.checkrun import check_figure

    fig = check_figure(check_run(measured["same"], read_gains(gains_path)))
    labels = [(ax.get_title(), ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes]
    assert labels[0][0] and "(mm)" in labels[0][2]
    assert "(s)" in labels[1][1] and "PWM" in labels[1][2]


def test_bad_inputs_name_the_file(gains_path, measured, tmp_path, capsys):
    open_loop = tmp_path / "open.csv"
    d = read_log(measured["slow"]).data.drop(columns="setpoint_mm")
    write_log(open_loop, d, None)
    with pytest.raises(PneusidError, match="open.csv: no setpoint_mm column"):
        check_run(open_loop, read_gains(gains_path))
    with pytest.raises(PneusidError, match="says 0 kg"):
        check_run(measured["slow"], read_gains(gains_path), load_kg=2.0)
    assert main(["check-run", str(tmp_path / "none.csv"), "--gains", str(gains_path)]) == 2
    assert "none.csv" in capsys.readouterr().err
