"""Tests of pneusid.planfile and ``pneusid excite``: the plan as CSV, JSON and a guarded C header."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from pneusid.cbuild import CompilerNotFoundError
from pneusid.ccheck import CompiledExcitation
from pneusid.cli import main
from pneusid.errors import ExcitationError
from pneusid.excitation import GuardedPlayer, StrokeGuard, continuous_step
from pneusid.planfile import plan_paths, read_plan, write_plan
from pneusid.rig import PAPER_TWIN_FILE


def test_write_plan_round_trips(tmp_path):
    d = continuous_step(1200, seed=4, start_mm=60.0)
    g = StrokeGuard(margin_mm=18.0, release_mm=5.0)
    paths = write_plan(tmp_path / "plan.json", d, guard=g, prefix="ax1", about="a test plan")
    assert paths == plan_paths(tmp_path / "plan")
    csv = pd.read_csv(paths.csv)
    assert list(csv.columns) == ["time_s", "u_pwm"]
    np.testing.assert_array_equal(csv["u_pwm"].to_numpy(dtype=float), d.u_pwm)
    np.testing.assert_allclose(csv["time_s"], d.time_s, atol=1e-12)
    back = read_plan(paths.json)
    np.testing.assert_array_equal(back.u_pwm, d.u_pwm)
    assert back.guard == g and back.ts_s == d.ts_s and back.start_mm == 60.0 and len(back) == 1200
    assert back.design["seed"] == 4 and back.design["max_speed_mm_s"] == [150.0, 180.0]
    header = paths.header.read_text()
    assert "a test plan" in header and "AX1_BAND_LO_MM = 18.0;" in header
    # the header plays the file's plan with the file's guard, as the Python player does
    try:
        c = CompiledExcitation(header, prefix="ax1", folder=tmp_path / "c")
    except CompilerNotFoundError as exc:
        pytest.skip(str(exc))
    py = GuardedPlayer(back, guard=back.guard)
    y = np.random.default_rng(1).uniform(0.0, 200.0, 1200)
    assert [c.step(v) for v in y] == [py.step(v) for v in y] and c.codes == py.codes


def test_read_plan_names_the_defect(tmp_path):
    paths = write_plan(tmp_path / "p", continuous_step(100, seed=1))
    doc = json.loads(paths.json.read_text())
    doc["n_samples"] = 99
    paths.json.write_text(json.dumps(doc))
    with pytest.raises(ExcitationError, match=r"p\.json: \$\.n_samples: 99 but the runs hold 100"):
        read_plan(paths.json)
    doc["n_samples"], doc["runs"]["levels"][0] = 100, 300
    paths.json.write_text(json.dumps(doc))
    with pytest.raises(ExcitationError, match=r"\$\.runs\.levels\[0\]"):
        read_plan(paths.json)
    doc["format"] = "pneusid-gains"
    paths.json.write_text(json.dumps(doc))
    with pytest.raises(ExcitationError, match="expected 'pneusid-excitation'"):
        read_plan(paths.json)


def test_cli_excite_with_speeds(tmp_path, capsys):
    rc = main(["excite", "--speeds", "120", "160", "--duration", "20", "--seed", "2", "-o", str(tmp_path / "x")])
    out = capsys.readouterr().out
    assert rc == 0, out
    plan = read_plan(tmp_path / "x.json")
    expected = continuous_step(2000, ratio=160 / 120, max_speed_mm_s=(120.0, 160.0), seed=2)
    np.testing.assert_array_equal(plan.u_pwm, expected.u_pwm)
    assert "ratio 1.333" in out and "stroke guard: band 15..185 mm" in out
    assert all(p.exists() for p in (tmp_path / "x.csv", tmp_path / "x.h"))


def test_cli_excite_on_the_twin_counts_the_stops(tmp_path, capsys):
    rc = main(["excite", "--rig", str(PAPER_TWIN_FILE), "--load-kg", "10", "--orientation", "vertical",
               "--seed", "3", "-o", str(tmp_path / "v")])
    out = capsys.readouterr().out
    assert rc == 0, out
    line = next(ln for ln in out.splitlines() if "samples at a stop" in ln)
    assert "of 7000 played open loop" in line and ", 0 with the guard" in line
    assert "measured on" in out and read_plan(tmp_path / "v.json").design["load_kg"] == 10.0


@pytest.mark.parametrize("argv, match", [
    (["--speeds", "150", "180"], "-o PLAN is required"),
    (["--speeds", "150", "180", "--load-kg", "5", "-o", "P"], "--load-kg and --orientation need --rig"),
    (["--speeds", "0", "180", "-o", "P"], "--speeds EXT must be a finite number > 0"),
    (["--speeds", "150", "180", "--duration", "1e6", "-o", "P"], "--duration must be"),
    (["--speeds", "150", "180", "--guard-margin", "90", "-o", "P"], "margin_mm \\+ release_mm"),
    (["-o", "P"], "one of the arguments --rig --speeds is required"),
])
def test_cli_excite_bad_input_exits_2(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["excite", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pneusid excite: error:") and pytest.importorskip("re").search(match, err), err
    assert not list(tmp_path.iterdir())


def test_cli_excite_refuses_a_data_folder(tmp_path, capsys):
    (tmp_path / "manifest.json").write_text('{"format": "pneusid-manifest", "version": 1, "runs": []}')
    assert main(["excite", "--speeds", "150", "180", "-o", str(tmp_path / "plan")]) == 2
    assert "data folder" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["manifest.json"]
