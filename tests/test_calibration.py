"""Grey-box calibration of the twin (pneusid.calibration): round trips, the
uncertainty against a peer (scipy.stats.linregress), the shipped twin against the
paper's tables, and bad input."""

from __future__ import annotations

import dataclasses
import shlex
import types

import numpy as np
import pandas as pd
import pytest
import scipy.stats

from pneusid.cli import main
from pneusid.errors import LogFormatError, ParameterError, ParameterTypeError
from pneusid.logs import write_log
from pneusid.rig import PAPER_TWIN_FILE, Rig, RigParameters, read_rig
from pneusid.calibration import (
    CALIBRATABLE,
    _Problem,
    _uncertainty,
    calibrate,
    calibrate_to_indices,
    check_paper_targets,
    judge_calibration,
    paper_gains,
    paper_targets,
    parse_bounds,
)
from pneusid.rig.experiments import planned_excitation

BASE = RigParameters()
#: The round trip of the issue: friction x1.5, conductances x0.8, dead volume x1.3.
PERTURBATION = {
    "coulomb_friction_n": 1.5,
    "static_friction_n": 1.5,
    "viscous_friction_n_s_m": 1.5,
    "inlet_conductance_dm3_s_bar": 0.8,
    "outlet_conductance_dm3_s_bar": 0.8,
    "dead_volume_cm3": 1.3,
}
TRUTH = dataclasses.replace(BASE, **{k: getattr(BASE, k) * f for k, f in PERTURBATION.items()})


def _open_loop_log(params, *, seed, load_kg, orientation, n_samples=7000, run_id="rt"):
    """A continuous-step identification run of the twin `params`, as a shipped log is made."""
    u = planned_excitation(Rig(params, seed=seed), n_samples, seed=seed, load_kg=load_kg,
                           orientation=orientation)
    return Rig(params, seed=seed).run(u, kind="identification", run_id=run_id, position_mm=100.0,
                                      load_kg=load_kg, orientation=orientation)


@pytest.fixture(scope="module")
def truth_logs(tmp_path_factory):
    """Two 70 s logs of the perturbed twin, written with their manifest."""
    folder = tmp_path_factory.mktemp("truth")
    logs = []
    for i, (load, orientation) in enumerate([(0.0, "horizontal"), (5.0, "vertical")]):
        log = _open_loop_log(TRUTH, seed=31 + i, load_kg=load, orientation=orientation,
                             run_id=f"truth_{i}")
        write_log(folder / log.entry.file, log.data, log.entry)
        logs.append(folder / log.entry.file)
    return logs


@pytest.fixture(scope="module")
def round_trip(truth_logs):
    lines = []
    res = calibrate(truth_logs, parameters=list(PERTURBATION), progress=lines.append)
    return res, lines


# --------------------------------------------------------------- round trip
class TestRoundTrip:
    def test_recovers_every_parameter_within_5_percent_and_3_sd(self, round_trip):
        res, _ = round_trip
        table = res.table().set_index("name")
        for name in PERTURBATION:
            truth, est, sd = getattr(TRUTH, name), table.loc[name, "estimate"], table.loc[name, "standard_deviation"]
            assert abs(est / truth - 1) < 0.05, (name, est, truth)
            assert np.isfinite(sd) and sd > 0, name
            assert abs(est - truth) <= 3 * sd, (name, est, truth, sd)
            # The start (the defaults) was off by the perturbation itself.
            assert table.loc[name, "initial"] == getattr(BASE, name)
        assert res.parameters == dataclasses.replace(BASE, **dict(zip(res.names, res.estimates)))
        assert res.conditions["standard_deviations"] == "cluster-robust"

    def test_fit_cost_history_and_progress(self, round_trip):
        res, lines = round_trip
        assert list(res.fit["signal"]) == ["position_mm", "p1_mpa"] * 2
        assert (res.fit["fit_percent"] > 95).all()
        assert (res.fit["fit_percent"] > res.fit["initial_fit_percent"]).all()
        h = res.cost_history
        assert h[0] > 1e3 * h[-1] and h[-1] == pytest.approx(res.cost)
        assert np.all(np.diff(h) <= 0)  # trust-region steps never raise the cost
        assert len(h) == res.iterations + 1
        # One line per start, one per iteration, one at the end.
        assert sum(", iteration " in line for line in lines) == res.iterations
        assert lines[0].startswith("calibrate: start 1/1: cost") and "done in" in lines[-1]
        corr = res.correlation
        np.testing.assert_allclose(np.diag(corr), 1.0)
        np.testing.assert_allclose(corr, corr.T)
        assert {d["run_id"] for d in res.data} == {"truth_0", "truth_1"}
        assert all(len(d["sha256"]) == 64 for d in res.data)

    def test_a_closed_loop_log_replays_its_recorded_command(self):
        # PFC-O of the paper on a twin with 1.5x Coulomb friction: the closed-loop
        # log alone gives that friction back (its command is replayed, not re-run).
        from pneusid.simulate import closed_loop, multi_step

        truth = dataclasses.replace(BASE, coulomb_friction_n=12.0)
        log = closed_loop(paper_gains().controller(), Rig(truth, seed=4), multi_step(duration_s=12.0),
                          initial_position_mm=0.0, run_id="cl")
        assert log.entry.kind == "closed-loop"
        res = calibrate([log], parameters=["coulomb_friction_n"])
        est, sd = res.estimates[0], res.standard_deviations[0]
        assert abs(est - 12.0) < 0.05 * 12.0 and abs(est - 12.0) <= 3 * sd

    def test_whole_log_replay_is_the_free_run(self):
        truth = dataclasses.replace(BASE, coulomb_friction_n=12.0)
        u = [255.0] * 40 + [0.0] * 20 + [-255.0] * 40 + [0.0] * 20
        log = Rig(truth, seed=1).run(u * 3, kind="identification", run_id="short", position_mm=60.0)
        res = calibrate([log], parameters=["coulomb_friction_n"], restart="none")
        assert res.conditions["restart"] == "none"
        assert res.conditions["standard_deviations"] == "per-group variance"
        assert res.estimates[0] == pytest.approx(12.0, rel=0.01)
        row = res.fit.iloc[0]
        assert row["segments"] == 1 and row["fit_percent"] == pytest.approx(row["free_run_fit_percent"])

    def test_several_starts_keep_the_best(self, truth_logs):
        from pneusid.logs import read_log

        full = read_log(truth_logs[0])
        first_15_s = [dataclasses.replace(full, data=full.data.iloc[:1500].reset_index(drop=True))]
        res = calibrate(first_15_s, parameters=["coulomb_friction_n", "inlet_conductance_dm3_s_bar"],
                        starts=3, seed=5, max_iterations=15)
        assert list(res.starts["start"]) == [1, 2, 3]
        assert res.cost == pytest.approx(res.starts["cost"].min())
        # The first start is the defaults, the others Latin-hypercube points inside the bounds.
        assert res.starts.loc[0, "start_coulomb_friction_n"] == BASE.coulomb_friction_n
        for name in res.names:
            lo, hi = res.lower[res.names.index(name)], res.upper[res.names.index(name)]
            assert res.starts[f"start_{name}"].between(lo, hi).all()
        again = calibrate(first_15_s, parameters=["coulomb_friction_n", "inlet_conductance_dm3_s_bar"],
                          starts=3, seed=5, max_iterations=15)
        pd.testing.assert_frame_equal(res.starts.drop(columns="seconds"), again.starts.drop(columns="seconds"))


# ------------------------------------------------------------- uncertainty
def test_uncertainty_matches_linregress_on_a_straight_line():
    # A straight-line fit y = a x + b is the simplest least-squares problem with a
    # textbook covariance; scipy.stats.linregress gives its standard errors.
    rng = np.random.default_rng(3)
    x = np.linspace(0.0, 10.0, 200)
    y = 2.0 * x + 1.0 + rng.normal(0.0, 0.3, x.size)
    fit = scipy.stats.linregress(x, y)
    theta = np.array([fit.slope, fit.intercept])
    J = np.column_stack([x, np.ones_like(x)])
    res = types.SimpleNamespace(jac=J, fun=J @ theta - y, x=theta)
    problem = types.SimpleNamespace(scale=np.ones(2), lower=np.full(2, -1e9), upper=np.full(2, 1e9),
                                    groups=np.zeros(x.size, dtype=int), clusters=None)
    sd, corr, method = _uncertainty(problem, res)
    assert method == "per-group variance"
    np.testing.assert_allclose(sd, [fit.stderr, fit.intercept_stderr], rtol=1e-10)
    # With 200 one-sample clusters the sandwich is the heteroscedasticity-robust HC1
    # estimate; on homoscedastic data it agrees with the classical one to sampling error.
    problem.clusters = np.arange(x.size)
    sd_robust, _, method = _uncertainty(problem, res)
    assert method == "cluster-robust"
    np.testing.assert_allclose(sd_robust, sd, rtol=0.25)
    # An estimate on its bound has no standard deviation.
    problem.clusters = None
    problem.lower = np.array([fit.slope, -1e9])
    sd_bound, corr_bound, _ = _uncertainty(problem, res)
    assert np.isnan(sd_bound[0]) and np.isfinite(sd_bound[1]) and np.isnan(corr_bound[0, 1])


# ------------------------------------------------------------ the shipped twin
class TestPaperTwin:
    def test_shipped_file_is_what_its_recorded_command_computes(self, tmp_path, capsys):
        shipped = read_rig(PAPER_TWIN_FILE)
        cal = shipped.calibration
        assert cal["mode"] == "step-indices"
        # Re-run the command the file records (into a scratch file).
        argv = shlex.split(shipped.provenance["command"])
        assert argv[:4] == ["pneusid", "rig", "calibrate", "--to-paper-tables"]
        out = argv.index("-o") + 1
        argv[out] = str(tmp_path / "again.rig.json")
        assert main(argv[1:]) == 0
        again = read_rig(argv[out])
        names = [e["name"] for e in cal["estimates"]]
        assert [e["name"] for e in again.calibration["estimates"]] == names
        # The step-index objective is flat and piecewise constant in places (rise and
        # settling times are read at samples), so the optimiser's path depends on the last
        # bits of each evaluation: the same command on another CPU starts from the same
        # cost (checked) and ends elsewhere in the same valley. What must hold is that it
        # reaches the shipped file's cost (within 10 %) and every calibrated parameter
        # within 3 of the standard deviations the file states for it.
        assert again.calibration["starts"][0]["initial_cost"] == pytest.approx(
            cal["starts"][0]["initial_cost"], rel=1e-12)
        assert again.calibration["cost"] <= 1.1 * cal["cost"]
        for e in cal["estimates"]:
            deviation = abs(getattr(again.parameters, e["name"]) - e["estimate"])
            assert deviation <= 3 * e["standard_deviation"], (e["name"], deviation, e["standard_deviation"])
        # Everything not calibrated is the version-1 twin's.
        fixed = {f.name for f in dataclasses.fields(RigParameters)} - set(names)
        assert {n: getattr(shipped.parameters, n) for n in fixed} == {n: getattr(BASE, n) for n in fixed}

    def test_paper_controller_on_the_twin_meets_the_tables(self):
        # What the twin was fitted for: the paper's own controller reproduces the
        # IAE and rise time of every paper-valued case within +-20 %.
        from pneusid.loadcases import LOAD_CASES, run_load_cases

        table = run_load_cases(paper_gains(), rig=PAPER_TWIN_FILE, profiles=("single-step",)).table
        assert len(table) == len(LOAD_CASES) and table["iae_mm_s"].notna().all()
        check = check_paper_targets(table)
        assert len(check.cases) == 14  # 7 paper-valued cases x (IAE, rise time)
        assert check.met, check.describe()

    def test_targets_are_the_paper_tables(self):
        from pneusid.loadcases import PAPER_TABLE2, PAPER_TABLE3_HORIZONTAL, PAPER_TABLE4_VERTICAL

        t = paper_targets()
        assert t[(0.0, "horizontal")] == PAPER_TABLE2["experiment"]
        assert t[(5.0, "horizontal")] == PAPER_TABLE3_HORIZONTAL[5.0]
        assert t[(1.0, "vertical")] == PAPER_TABLE4_VERTICAL[1.0]
        assert (0.0, "vertical") not in t

    def test_given_targets_and_weights(self):
        # Fitting a twin to the indices of its own runs gives its parameters back.
        from pneusid.loadcases import run_load_cases

        truth = dataclasses.replace(BASE, inlet_conductance_dm3_s_bar=0.22)
        t = run_load_cases(paper_gains(), rig=truth, loads_kg=[0.0, 5.0], orientations=["vertical"],
                           profiles=("single-step",)).table
        targets = {(row.load_kg, row.orientation): {"iae_mm_s": row.iae_mm_s} for row in t.itertuples()}
        res = calibrate_to_indices(targets, parameters=["inlet_conductance_dm3_s_bar"],
                                   indices=["iae_mm_s"], weights={"iae_mm_s": 2.0})
        assert res.estimates[0] == pytest.approx(0.22, rel=0.01)
        assert list(res.fit["index"]) == ["iae_mm_s", "iae_mm_s"] and (res.fit["weight"] == 2.0).all()
        assert res.data[0]["source"] == "given targets"


# --------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def short_log():
    u = [255.0] * 30 + [0.0] * 20 + [-255.0] * 30 + [0.0] * 20
    return Rig(seed=2).run(u, kind="identification", run_id="bad-input", position_mm=80.0)


class TestBadInput:
    @pytest.mark.parametrize(
        "kwargs, err, match",
        [
            (dict(parameters=["bore_mm"]), ParameterError,
             r"parameters: 'bore_mm' is not a calibratable RigParameters field; the calibratable fields are coulomb_friction_n, "),
            (dict(parameters=[]), ParameterError, r"parameters must name at least one field"),
            (dict(parameters=["dead_volume_cm3", "dead_volume_cm3"]), ParameterError, r"must not repeat a field"),
            (dict(parameters=5), ParameterTypeError, r"parameters must be a sequence of RigParameters field names"),
            (dict(parameters=["dead_volume_cm3"], bounds={"dead_volume_cm3": (20.0, 40.0)}), ParameterError,
             r"bounds\['dead_volume_cm3'\] = 20.0:40.0 must contain the start value 10.0"),
            (dict(parameters=["dead_volume_cm3"], bounds={"dead_volume_cm3": (40.0, 4.0)}), ParameterError,
             r"bounds\['dead_volume_cm3'\] must satisfy lower < upper; got 40.0:4.0"),
            (dict(parameters=["dead_volume_cm3"], bounds={"dead_volume_cm3": (-1.0, 40.0)}), ParameterError,
             r"bounds\['dead_volume_cm3'\] = -1.0:40.0 leaves the field's range: RigParameters.dead_volume_cm3 must be"),
            (dict(parameters=["dead_volume_cm3"], bounds={"coulomb_friction_n": (1.0, 9.0)}), ParameterError,
             r"bounds given for \['coulomb_friction_n'\], which are not being calibrated"),
            (dict(parameters=["dead_volume_cm3"], bounds={"dead_volume_cm3": 5.0}), ParameterTypeError,
             r"bounds\['dead_volume_cm3'\] must be a pair \(lo, hi\); got 5.0"),
            (dict(parameters=["coulomb_friction_n"], bounds={"coulomb_friction_n": (1.0, 30.0)}), ParameterError,
             r"bounds\['coulomb_friction_n'\] upper 30.0 exceeds static_friction_n=14.0, which is not calibrated"),
            (dict(parameters=["dead_volume_cm3"], weights={"force_n": 1.0}), ParameterError,
             r"weights: unknown signal\(s\) \['force_n'\]; the signals are \['position_mm', 'p1_mpa'\]"),
            (dict(parameters=["dead_volume_cm3"], weights={"position_mm": 0.0, "p1_mpa": 0.0}), ParameterError,
             r"weights must give at least one signal a weight > 0"),
            (dict(parameters=["dead_volume_cm3"], starts=0), ParameterError, r"starts must be an integer >= 1"),
            (dict(parameters=["dead_volume_cm3"], restart="always"), ParameterError,
             r"restart must be one of 'rest', 'none'; got 'always'"),
            (dict(parameters=["dead_volume_cm3"], start={"dead_volume_cm3": 3}), ParameterTypeError,
             r"start must be a RigParameters or the path of a rig JSON file"),
        ],
    )
    def test_named_errors(self, short_log, kwargs, err, match):
        with pytest.raises(err, match=match):
            calibrate([short_log], **kwargs)

    def test_every_calibratable_field_is_a_float_field_with_valid_default_bounds(self):
        for name, (unit, lo, hi) in CALIBRATABLE.items():
            assert isinstance(getattr(BASE, name), float), name
            assert lo < hi and unit
            assert lo <= getattr(BASE, name) <= hi, name

    def test_logs_that_cannot_be_calibrated_on(self, tmp_path, short_log):
        with pytest.raises(ParameterError, match="logs must hold at least one log"):
            calibrate([], parameters=["dead_volume_cm3"])
        orphan = tmp_path / "orphan.csv"
        write_log(orphan, short_log.data, None)
        with pytest.raises(ParameterError, match=r"logs\[0\] \(.*orphan.csv\) has no manifest entry, so its load and mounting are unknown"):
            calibrate([orphan], parameters=["dead_volume_cm3"])
        not_a_log = tmp_path / "notes.csv"
        not_a_log.write_text("time_s,comment\n0,hello\n")
        with pytest.raises(LogFormatError, match=r"notes.csv"):
            calibrate([not_a_log], parameters=["dead_volume_cm3"])
        with pytest.raises(ParameterTypeError, match=r"logs\[1\] must be a RunLog or the path of a log; got 3"):
            calibrate([short_log, 3], parameters=["dead_volume_cm3"])
        from pneusid.ident.modelfile import PAPER_EQ1
        from pneusid.simulate import LinearPlant, closed_loop, single_step

        linear = closed_loop(paper_gains().controller(), LinearPlant(PAPER_EQ1), single_step(50.0, duration_s=1.0))
        with pytest.raises(ParameterError, match=r"logs\[0\] \(.*\) was simulated on the linear model .*: it has no pressure"):
            calibrate([linear], parameters=["dead_volume_cm3"])

    def test_indices_mode_errors(self):
        with pytest.raises(ParameterError, match=r"indices must be one of 'settling_time_s', .*; got 'ise'"):
            calibrate_to_indices(parameters=["dead_volume_cm3"], indices=["ise"])
        with pytest.raises(ParameterError, match=r"targets\[\(0.0, 'horizontal'\)\] has no value for \['rise_time_s'\]"):
            calibrate_to_indices({(0.0, "horizontal"): {"iae_mm_s": 40.0}}, parameters=["dead_volume_cm3"])
        with pytest.raises(ParameterError, match=r"targets key \(0.0, 'sideways'\) orientation must be one of"):
            calibrate_to_indices({(0.0, "sideways"): {"iae_mm_s": 40.0}}, parameters=["dead_volume_cm3"],
                                 indices=["iae_mm_s"])
        with pytest.raises(ParameterError, match=r"weights: 'rise_time_s' is not one of the fitted indices \['iae_mm_s'\]"):
            calibrate_to_indices(parameters=["dead_volume_cm3"], indices=["iae_mm_s"], weights={"rise_time_s": 1.0})

    def test_parse_bounds(self):
        assert parse_bounds(["dead_volume_cm3=1:50", "coulomb_friction_n = 0.5:9"]) == {
            "dead_volume_cm3": (1.0, 50.0), "coulomb_friction_n": (0.5, 9.0)}
        with pytest.raises(ParameterError, match=r"--bounds 'dead_volume_cm3=a:b': LO and HI must be numbers"):
            parse_bounds(["dead_volume_cm3=a:b"])
        with pytest.raises(ParameterError, match=r"--bounds 'dead_volume_cm3': expected NAME=LO:HI"):
            parse_bounds(["dead_volume_cm3"])


def test_static_friction_stays_at_least_coulomb_in_the_search(short_log):
    # Both calibrated with overlapping bounds: every point of the search is a valid rig.
    seen = []
    problem = _Problem(names=("coulomb_friction_n", "static_friction_n"), start=BASE,
                       lower=np.array([0.0, 0.0]), upper=np.array([30.0, 30.0]),
                       residuals=lambda p: seen.append(p) or np.zeros(1), groups=np.zeros(1, dtype=int))
    p = problem.params(np.array([20.0 / 8.0, 10.0 / 14.0]))
    assert (p.coulomb_friction_n, p.static_friction_n) == (20.0, 20.0)
    res = calibrate([short_log], parameters=["coulomb_friction_n", "static_friction_n"],
                    bounds={"coulomb_friction_n": (0.0, 30.0), "static_friction_n": (0.0, 30.0)},
                    max_iterations=3)
    assert res.parameters.static_friction_n >= res.parameters.coulomb_friction_n


def test_target_check_fails_each_target_alone():
    def table(iae_0h=50.0, iae_10h=62.0, iae_10v=160.0, rise_10v=2.3):
        return pd.DataFrame({
            "load_kg": [0.0, 10.0, 10.0], "orientation": ["horizontal", "horizontal", "vertical"],
            "iae_mm_s": [iae_0h, iae_10h, iae_10v], "paper_iae_mm_s": [44.90, 62.10, 166.75],
            "rise_time_s": [0.8, 0.9, rise_10v], "paper_rise_time_s": [0.80, 0.92, 2.21]})

    assert check_paper_targets(table()).met
    miss = check_paper_targets(table(rise_10v=2.7))          # +22 %
    assert not miss.met and miss.horizontal_ratio >= 1.2
    assert "5/6 paper-valued indices within ±20 %" in miss.describe()
    assert "10 kg vertical rise_time_s +22.2 %" in miss.describe()
    flat = check_paper_targets(table(iae_0h=53.0, iae_10h=60.0))  # ratio 1.13, both within 20 %
    assert flat.cases["within"].all() and not flat.met
    assert check_paper_targets(table(iae_10h=170.0, iae_10v=165.0), indices=["rise_time_s"]).worst_case == (
        10.0, "horizontal")
    with pytest.raises(ParameterError, match=r"table lacks the columns \['paper_rise_time_s'\]"):
        check_paper_targets(table().drop(columns="paper_rise_time_s"))
    with pytest.raises(ParameterError, match="table must hold the 0 kg and 10 kg horizontal cases"):
        check_paper_targets(table().iloc[1:])


# --------------------------------------------------------------- verdict
class TestVerdict:
    """The calibration's verdict (pneusid.calibration.judge_calibration), as identify judges a model."""

    U = ([255.0] * 30 + [0.0] * 20 + [-255.0] * 30 + [0.0] * 20) * 2

    def _log(self, params, run_id):
        return Rig(params, seed=2).run(self.U, kind="identification", run_id=run_id, position_mm=80.0)

    def test_a_twin_that_is_the_rig_is_accepted(self):
        res = calibrate([self._log(BASE, "right")], parameters=["dead_volume_cm3"])
        verdict = res.verdict
        assert verdict.status == "accept", verdict.reasons
        assert {c.name for c in verdict.checks.values() if c.passed} == {"fit", "free_run", "bounds", "conditioning"}
        assert verdict.checks["fit"].value == pytest.approx(res.fit["fit_percent"].min())

    def test_a_twin_that_cannot_follow_the_rig_is_rejected_and_says_why(self, tmp_path, capsys):
        # The rig's valves pass 40 % of the twin's flow; only dead volume and friction may move,
        # the dead volume in a narrow range: the fit is poor, the free run worse than the mean.
        slow = dataclasses.replace(BASE, inlet_conductance_dm3_s_bar=0.4 * BASE.inlet_conductance_dm3_s_bar,
                                   outlet_conductance_dm3_s_bar=0.4 * BASE.outlet_conductance_dm3_s_bar)
        log = self._log(slow, "slow")
        (tmp_path / "logs").mkdir()
        write_log(tmp_path / "logs" / log.entry.file, log.data, log.entry)
        out = tmp_path / "rig.json"
        assert main(["rig", "calibrate", str(tmp_path / "logs" / log.entry.file), "--params", "dead_volume_cm3",
                     "coulomb_friction_n", "--bounds", "dead_volume_cm3=5:12", "-o", str(out), "--quiet"]) == 0
        text = capsys.readouterr().out
        assert "verdict: REJECT" in text
        verdict = read_rig(out).calibration["verdict"]
        assert verdict["status"] == "reject"
        checks = verdict["checks"]
        assert checks["fit"]["pass"] is False and checks["fit"]["value"] < 50
        assert checks["free_run"]["pass"] is False and checks["free_run"]["value"] < 0
        assert checks["bounds"]["pass"] is False and "dead_volume_cm3" in checks["bounds"]["parameters"]
        for reason in verdict["reasons"][:3]:
            assert f"  - {reason}" in text
        assert verdict["reasons"][0].startswith("worst fit")  # reject-checks first

    def test_thresholds_of_each_check(self):
        res = calibrate([self._log(BASE, "right")], parameters=["dead_volume_cm3", "coulomb_friction_n"])
        assert res.verdict.status == "accept", res.verdict.reasons

        def judged(**changes):
            return judge_calibration(dataclasses.replace(res, **changes))

        fit = res.fit.copy()
        fit.loc[0, "fit_percent"] = 65.0  # between reject (50) and accept (80): caution
        assert judged(fit=fit).status == "caution"
        fit.loc[0, "fit_percent"] = 48.0
        assert judged(fit=fit).status == "reject"
        fit = res.fit.copy()
        fit.loc[1, "free_run_fit_percent"] = -127.0
        v = judged(fit=fit)
        assert v.status == "reject" and "-127.0 %" in v.reasons[0]
        fit.loc[1, "weight"] = 0.0  # a signal not fitted is not judged
        assert judged(fit=fit).status == "accept"
        sd = res.standard_deviations.copy()
        sd[1] = 1.3 * res.estimates[1]  # ±130 %
        v = judged(standard_deviations=sd)
        assert v.status == "caution" and "coulomb_friction_n ±130 %" in v.reasons[0]
        v = judged(lower=np.array([res.estimates[0], 0.0]))  # the estimate on its lower bound
        assert v.status == "caution" and "dead_volume_cm3" in v.checks["bounds"].message
        with pytest.raises(ParameterError, match="fit_reject_percent"):
            judge_calibration(res, fit_reject_percent=90.0)

    def test_rig_files_without_a_verdict_still_read(self):
        assert "verdict" not in read_rig(PAPER_TWIN_FILE).calibration
