"""The tuner's pure function against the library's own figures for the same settings."""

from __future__ import annotations

import asyncio
import io
import time

import control
import numpy as np
import pytest

from pneusid.errors import ParameterError, UnsafeDesignError
from pneusid.gains import design_gains, read_gains
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.metrics import format_metric, run_step_metrics
from pneusid.reproduction import PAPER_LAM
from pneusid.rig import PAPER_TWIN_FILE, Rig
from pneusid.robustness import MS_GUIDELINE, loop_transfer
from pneusid.simulate import LinearPlant, closed_loop, single_step
from pneusid.tuner import (Tuner, TunerFigure, TunerSettings, tune, tuner_figure, tuner_grid, write_tuned_gains,
                           write_tuned_header)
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
    # the paper's: notebook 03's selection (its CHOSEN_LAM and MAX_MS defaults)
    for rule, options, choice in (("paper", {"chosen_lam": PAPER_LAM, "max_ms": MS_GUIDELINE}, res.paper_choice),
                                  ("min_iae_no_overshoot", {}, res.grid_choice)):
        row = select(grid, rule, **options)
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


def test_kept_tuner_gives_what_tune_gives(grid):
    t = Tuner(PAPER_EQ1)
    settings = [TunerSettings(lam=0.8, n1=3, duration_s=1.0), TunerSettings(lam=0.8, n1=3, duration_s=1.0, load_kg=5.0),
                TunerSettings(lam=0.6, n1=2, duration_s=1.0, step_mm=-30.0, start_mm=90.0, orientation="vertical")]
    for s in settings + settings[::-1]:  # the second pass comes from what the tuner kept
        got, want = t.tune(s, grid=grid), tune(PAPER_EQ1, s, grid=grid)
        np.testing.assert_array_equal(got.twin.position_mm, want.twin.position_mm)
        np.testing.assert_array_equal(got.linear.u_pwm, want.linear.u_pwm)
        np.testing.assert_array_equal(got.gains.design.K, want.gains.design.K)
        assert got.margins_text() == want.margins_text() and got.reasons == want.reasons
        assert got.twin_metrics.iae_mm_s == want.twin_metrics.iae_mm_s
        assert (got.paper_choice, got.grid_choice) == (want.paper_choice, want.grid_choice)
    assert t.choices(settings[0]) == (want.paper_choice, want.grid_choice)
    drawn = t.tune(settings[0], margins=False)  # what the panel draws before the margins
    assert drawn.margins is None and drawn.twin is t.tune(settings[0]).twin


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image  # matplotlib's dependency; a decoder we did not write

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGBA"))


def test_kept_figure_blits_what_a_full_draw_shows(grid):
    a = tune(PAPER_EQ1, TunerSettings(lam=0.9, duration_s=1.0), grid=grid)
    b = tune(PAPER_EQ1, TunerSettings(lam=0.85, duration_s=1.0, load_kg=5.0), grid=grid)
    kept = TunerFigure()
    kept.update(a)
    first = kept.png()
    kept.update(b)  # same map, time span and position range: only the curves redrawn
    assert kept.full_draws == 1
    fresh = TunerFigure()
    fresh.update(b)
    assert fresh._y_range == kept._y_range  # the same position range, so the same background
    np.testing.assert_array_equal(_pixels(kept.png()), _pixels(fresh.png()))
    assert not np.array_equal(_pixels(first), _pixels(kept.png()))
    # a step elsewhere in the stroke moves the position axis: drawn in full again
    kept.update(tune(PAPER_EQ1, TunerSettings(lam=0.85, duration_s=1.0, step_mm=-40.0, start_mm=150.0), grid=grid))
    assert kept.full_draws == 2 and 100.0 < kept._y_range[0] < 110.0 + 1e-9
    assert "λ = 0.85, n1 = 2 (safe)" in TunerFigure.caption(b) and "5 kg" in TunerFigure.caption(b)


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
    # it starts at notebook 03's selected design, not at a typed-in one
    assert (p.result.settings.lam, p.result.settings.n1) == p.tuner.choices(p.result.settings)[0]
    assert p.result.safe and 'data-safe="true"' in p.verdict.value
    assert _pixels(p.figure.value).shape[2] == 4 and f"λ = {p.result.settings.lam:g}" in p.caption.value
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


def test_panel_starts_where_it_is_told():
    pytest.importorskip("ipywidgets", reason="the panel needs ipywidgets (the notebook extra)")
    from pneusid.tunerpanel import tuner_panel

    start = TunerSettings(lam=0.85, n1=3, load_kg=5.0, step_mm=50.0, duration_s=2.0)
    p = tuner_panel(start=start)
    assert p.result.settings == start and p.controls["lam"].value == pytest.approx(0.85)
    # another design and load: today's design is listed beside it, put to the same test
    p.controls["lam"].value = 0.9
    p.controls["load_kg"].value = 10.0
    today = tune(PAPER_EQ1, TunerSettings(lam=0.85, n1=3, load_kg=10.0, step_mm=50.0, duration_s=2.0),
                 grid=p.result.grid)
    assert p.today.settings == today.settings and p.result.settings.lam == 0.9
    assert format_metric("iae_mm_s", today.twin_metrics.iae_mm_s, definition=False) in p.verdict.value
    assert "today's design (λ = 0.85, n1 = 3)" in p.verdict.value


def test_panel_computes_the_next_moves_while_idle(monkeypatch):
    pytest.importorskip("ipywidgets", reason="the panel needs ipywidgets (the notebook extra)")
    from pneusid.tunerpanel import tuner_panel

    p = tuner_panel(start=TunerSettings(lam=0.8, n1=3, duration_s=1.0))
    around = p.neighbours(p.result.settings)
    assert [(n.lam, n.n1, n.load_kg, n.orientation) for n in around] == [
        (0.75, 3, 0.0, "horizontal"), (0.85, 3, 0.0, "horizontal"), (0.8, 4, 0.0, "horizontal"),
        (0.8, 2, 0.0, "horizontal"), (0.8, 3, 1.0, "horizontal"), (0.8, 3, 5.0, "horizontal"),
        (0.8, 3, 10.0, "horizontal"), (0.8, 3, 0.0, "vertical")]
    assert not any(p.tuner.kept(n) for n in around)  # no event loop ran: nothing was idle

    async def idle_then_move():
        p.update()
        deadline = time.monotonic() + 120
        while not all(p.tuner.kept(n) for n in around) and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        assert all(p.tuner.kept(n) for n in around)

        def computed(*args, **kwargs):
            raise AssertionError("a kept design or run was computed again")

        with monkeypatch.context() as m:
            m.setattr("pneusid.tuner._design", computed)
            m.setattr("pneusid.tuner._run", computed)
            m.setattr("pneusid.tuner._margins", computed)
            p.controls["lam"].value = 0.75  # kept: shown without computing it again
        assert p.result.settings.lam == 0.75 and "not computed" not in p.verdict.value

    asyncio.run(idle_then_move())
    want = tune(PAPER_EQ1, TunerSettings(lam=0.75, n1=3, duration_s=1.0), grid=p.result.grid)
    np.testing.assert_array_equal(p.result.twin.position_mm, want.twin.position_mm)
    assert p.result.margins_text() == want.margins_text()
