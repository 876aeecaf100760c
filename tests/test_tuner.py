"""The tuner's pure function against the library's own figures for the same settings."""

from __future__ import annotations

import control
import numpy as np
import pytest

from pneusid.errors import ParameterError, UnsafeDesignError
from pneusid.gains import design_gains, read_gains
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.metrics import run_step_metrics
from pneusid.rig import PAPER_TWIN_FILE, Rig
from pneusid.robustness import loop_transfer
from pneusid.simulate import LinearPlant, closed_loop, single_step
from pneusid.tuner import TunerSettings, tune, tuner_figure, tuner_grid, write_tuned_gains, write_tuned_header
from pneusid.tuning import select


@pytest.fixture(scope="module")
def grid():
    return tuner_grid(PAPER_EQ1)


def test_twin_and_model_steps_are_the_librarys(grid):
    s = TunerSettings(lam=0.8, n1=3, load_kg=5.0, orientation="vertical", step_mm=-40.0, start_mm=120.0,
                      duration_s=3.0)
    res = tune(PAPER_EQ1, s, grid=grid)
    g = design_gains(PAPER_EQ1, lam=0.8, n1=3)
    r = single_step(-40.0, duration_s=3.0, initial_mm=120.0)
    twin = closed_loop(g.controller(), Rig.from_file(PAPER_TWIN_FILE), r, initial_position_mm=120.0, load_kg=5.0,
                       orientation="vertical", reset_at_reading=True)
    lin = closed_loop(g.controller(), LinearPlant(g.model), r, initial_position_mm=120.0, reset_at_reading=True)
    np.testing.assert_allclose(res.twin.position_mm, twin.position_mm)
    np.testing.assert_allclose(res.linear.position_mm, lin.position_mm)
    assert res.twin_metrics.iae_mm_s == pytest.approx(run_step_metrics(twin).iae_mm_s)
    np.testing.assert_allclose(res.gains.design.K, g.design.K)
    # the load changes the twin's run and not the model's
    light = tune(PAPER_EQ1, TunerSettings(lam=0.8, n1=3, step_mm=-40.0, start_mm=120.0, duration_s=3.0), grid=grid)
    assert not np.allclose(light.twin.position_mm, res.twin.position_mm)
    np.testing.assert_allclose(light.linear.position_mm, res.linear.position_mm)


def test_margins_agree_with_python_control(grid):
    res = tune(PAPER_EQ1, TunerSettings(duration_s=1.0), grid=grid)
    gm, pm, *_ = control.stability_margins(loop_transfer(res.gains.design, res.gains.observer))
    assert res.margins.gain_margin == pytest.approx(gm, rel=1e-3)
    assert res.margins.phase_margin_deg == pytest.approx(pm, rel=1e-3)
    assert "GM" in res.margins_text() and f"{res.margins.ms:.3f}" in res.margins_text()


def test_choices_are_selects(grid):
    res = tune(PAPER_EQ1, TunerSettings(duration_s=1.0), grid=grid)
    for rule, choice in (("paper", res.paper_choice), ("min_iae_no_overshoot", res.grid_choice)):
        row = select(grid, rule)
        assert choice == (float(row["lam"]), int(row["n1"]))
    assert set(res.metrics_table()["definition"]) >= {"Ts·Σ|e|, rectangle rule"}


def test_unsafe_setting_is_refused_with_reasons(grid, tmp_path):
    s = TunerSettings(lam=0.3, n1=1, duration_s=1.0)
    res = tune(PAPER_EQ1, s, grid=grid)
    assert not res.safe and res.reasons
    assert res.reasons == design_gains(PAPER_EQ1, lam=0.3, n1=1).verdict.reasons
    assert res.verdict_text().startswith("unsafe")
    with pytest.raises(UnsafeDesignError, match="refused"):
        write_tuned_gains(PAPER_EQ1, s, tmp_path / "g.json")
    assert not (tmp_path / "g.json").exists()
    forced = read_gains(write_tuned_gains(PAPER_EQ1, s, tmp_path / "g.json", force=True))
    assert forced.forced and not forced.safe
    with pytest.raises(UnsafeDesignError):
        write_tuned_header(tmp_path / "g.json", tmp_path / "g.h")


def test_written_gains_and_header(tmp_path):
    s = TunerSettings(lam=0.9, n1=4, offset_free=True, disturbance_pole=0.9, hold_band_mm=0.2)
    g = read_gains(write_tuned_gains(PAPER_EQ1, s, tmp_path / "g.json"))
    assert g.safe and g.offset_free and g.hold_band_mm == 0.2 and g.design.n1 == 4
    assert "pfco_step" in write_tuned_header(tmp_path / "g.json", tmp_path / "g.h").read_text()


def test_figure_has_titled_axes(grid):
    fig = tuner_figure(tune(PAPER_EQ1, TunerSettings(duration_s=1.0), grid=grid))
    for ax in fig.axes[:3]:
        assert ax.get_ylabel()
    assert "mm" in fig.axes[0].get_ylabel()


@pytest.mark.parametrize("kwargs, match", [
    ({"lam": 1.2}, "lam"), ({"n1": 0}, "n1"), ({"load_kg": -1}, "load_kg"),
    ({"orientation": "upside"}, "orientation"), ({"step_mm": 0.0}, "step_mm"),
    ({"start_mm": 150.0, "step_mm": 100.0}, "stroke"),
])
def test_bad_settings_are_named(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        TunerSettings(**kwargs)


def test_panel_controls_drive_the_result(tmp_path):
    pytest.importorskip("ipywidgets", reason="the panel needs ipywidgets (the notebook extra)")
    from pneusid.tunerpanel import tuner_panel

    p = tuner_panel(output_dir=tmp_path)
    assert p.result.safe and 'data-safe="true"' in p.verdict.value
    p.controls["lam"].value = 0.6
    assert p.controls["lam_free"].value == 0.6 and p.result.settings.lam == 0.6
    p.controls["load_kg"].value = 5.0
    want = tune(PAPER_EQ1, TunerSettings(lam=0.6, load_kg=5.0), grid=p.result.grid)
    np.testing.assert_allclose(p.result.twin.position_mm, want.twin.position_mm)
    assert p.result.margins_text() in p.verdict.value
    p.controls["lam_free"].value = 0.3
    assert p.controls["lam"].value == pytest.approx(0.3) and 'data-safe="false"' in p.verdict.value
    assert p.write_gains() is None and "refused" in p.message.value
    p.force.value = True
    assert read_gains(p.write_gains()).forced
    p.force.value = False
    p.controls["lam_free"].value = 0.95
    assert p.write_header().suffix == ".h" and read_gains(tmp_path / "gains.json").safe
    p.controls["observer_poles"].value = "0.05, x"
    assert "not computed" in p.verdict.value and "observer poles" in p.verdict.value
