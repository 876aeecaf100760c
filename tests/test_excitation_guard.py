"""Tests of the stroke guard: pneusid.excitation.StrokeGuard / GuardedPlayer / run_guarded, and
its C header (pneusid.codegen.excitation_header), compiled and compared sample by sample."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneusid.cbuild import CompilerNotFoundError
from pneusid.ccheck import CompiledExcitation
from pneusid.codegen import excitation_header
from pneusid.errors import CodegenError, ParameterError, ParameterTypeError
from pneusid.excitation import (
    GUARD_CODES,
    GuardedPlayer,
    StrokeGuard,
    comparator_duties,
    continuous_step,
    run_guarded,
)
from pneusid.rig import Rig, paper_twin

PLAN, CENTRING, SENSOR = GUARD_CODES["PLAN"], GUARD_CODES["CENTRING"], GUARD_CODES["SENSOR"]


def _at_a_stop(y) -> int:
    """Samples within 2 mm of either end stop of the 200 mm stroke."""
    y = np.asarray(y)
    return int(((y < 2.0) | (y > 198.0)).sum())


def _compiled(header, tmp_path, prefix="exc"):
    try:
        return CompiledExcitation(header, prefix=prefix, folder=tmp_path)
    except CompilerNotFoundError as exc:
        pytest.skip(str(exc))


# ------------------------------------------------------------------ the rule


def test_guard_takes_over_outside_the_band_and_releases_with_hysteresis():
    g = StrokeGuard()  # band 15..185, release 25 / 175, sensor -5..205
    p = GuardedPlayer(([100, -100, 50], [4, 4, 4]), guard=g)
    readings = [100.0, 185.0, math.nextafter(185.0, 200.0), 180.0, 175.0, 100.0,
                15.0, 14.9, 24.9, 25.0, float("nan"), -5.1]
    u = [p.step(y) for y in readings]
    assert u == [100.0, 100.0, -255.0, -255.0, -100.0, -100.0, -100.0, 255.0, 255.0, 50.0, 0.0, 0.0]
    assert p.codes == [PLAN, PLAN, CENTRING, CENTRING, PLAN, PLAN, PLAN, CENTRING, CENTRING, PLAN,
                       SENSOR, SENSOR]
    assert p.n_guarded == 6 and p.done
    assert p.step(100.0) == 0.0 and len(p.codes) == 12  # after the plan: valves shut


def test_a_sensor_fault_keeps_the_centring_move():
    p = GuardedPlayer(([255], [5]))
    assert [p.step(y) for y in (190.0, float("inf"), 180.0, 170.0)] == [-255.0, 0.0, -255.0, 255.0]
    assert p.codes == [CENTRING, SENSOR, CENTRING, PLAN]


def test_player_plays_the_plan_unchanged_inside_the_band():
    d = continuous_step(2000, seed=5)
    p = GuardedPlayer(d)
    assert np.array_equal([p.step(100.0) for _ in range(len(d))], d.u_pwm)
    assert p.n_guarded == 0 and p.done


@pytest.mark.parametrize("kwargs, match", [
    ({"margin_mm": 60.0, "release_mm": 40.0}, "margin_mm \\+ release_mm must be less than half the stroke"),
    ({"margin_mm": -1.0}, "margin_mm"),
    ({"amplitude": 300.0}, "amplitude"),
    ({"stroke_mm": (200.0, 0.0)}, "stroke_mm must have lower < upper"),
])
def test_bad_guard_settings_are_named(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        StrokeGuard(**kwargs)


def test_bad_plans_are_named():
    with pytest.raises(ParameterError, match=r"plan levels\[1\] must be an integer in -255..255"):
        GuardedPlayer(([0, 2.5], [1, 1]))
    with pytest.raises(ParameterError, match=r"plan lengths\[0\] must be an integer >= 1"):
        GuardedPlayer(([0, 255], [0, 1]))
    with pytest.raises(ParameterError, match="plan lengths"):
        GuardedPlayer(([0, 255], [1]))
    with pytest.raises(ParameterTypeError, match="plan must be an ExcitationDesign or"):
        GuardedPlayer(3)


# -------------------------------------------------------------- on the twin


@pytest.mark.parametrize("load_kg, orientation", [(0.0, "horizontal"), (10.0, "vertical")])
def test_guarded_playback_never_reaches_a_stop_where_the_plan_does(load_kg, orientation):
    # the plan: today's open-loop playback sits at a stop for >1000 samples
    d = continuous_step(7000, seed=3)
    twin = paper_twin()
    open_loop = Rig(twin, seed=3).run(d.u_pwm, kind="identification", run_id="x", position_mm=100.0,
                                      load_kg=load_kg, orientation=orientation)
    assert _at_a_stop(open_loop.data["position_mm"]) > 1000
    log = run_guarded(d, Rig(twin, seed=3), load_kg=load_kg, orientation=orientation, run_id="g")
    y = log.data["position_mm"].to_numpy()
    assert _at_a_stop(y) == 0 and y.min() > 8.0 and y.max() < 192.0
    codes = log.data["guarded"].to_numpy()
    assert set(np.unique(codes)) == {PLAN, CENTRING}
    # the log states what the target did: the plan's command where not guarded
    assert np.array_equal(log.data["u_pwm"].to_numpy()[codes == PLAN], d.u_pwm[codes == PLAN])
    assert np.all(np.abs(log.data["u_pwm"].to_numpy()[codes == CENTRING]) == 255.0)
    assert log.entry.provenance.source == "simulated" and log.entry.kind == "identification"
    assert f"{int((codes > 0).sum())} of 7000 samples guarded" in log.entry.description


def test_run_guarded_log_reads_back(tmp_path):
    from pneusid.logs import read_log, write_log

    log = run_guarded(continuous_step(500, seed=2), Rig(seed=1), run_id="g500")
    path = write_log(tmp_path / log.entry.file, log.data, log.entry)
    back = read_log(path)
    assert np.array_equal(back.data["guarded"].to_numpy(), log.data["guarded"].to_numpy())
    assert list(back.data.columns[:6]) == ["time_s", "u_pwm", "valve_a_duty", "valve_b_duty",
                                           "position_mm", "p1_mpa"]


def test_a_plant_without_provenance_is_measured():
    class Daq:  # the Plant shape, as a DAQ adapter has it
        ts_s = 0.01

        def __init__(self):
            self.rig = Rig()

        def reset(self, **kw):
            return self.rig.reset(**kw)

        def step(self, u):
            return self.rig.step(u)

    log = run_guarded(continuous_step(100, seed=1), Daq(), run_id="daq")
    assert log.entry.provenance.source == "measured"


# ------------------------------------------------------------- the C header


def test_c_guard_is_python_bit_for_bit(tmp_path):
    d = continuous_step(3000, seed=7)
    g = StrokeGuard(margin_mm=12.5, release_mm=7.0)
    c = _compiled(excitation_header(d, guard=g), tmp_path)
    py = GuardedPlayer(d, guard=g)
    rng = np.random.default_rng(0)
    y = rng.uniform(-8.0, 208.0, len(d) + 5)
    edges = [g.band_mm[0], g.band_mm[1], *g.release_band_mm, *g.sensor_range_mm]
    idx = rng.choice(len(y), 400, replace=False)
    y[idx] = rng.choice(edges + [math.nextafter(e, s) for e in edges for s in (-1e9, 1e9)], idx.size)
    y[[10, 11, 12]] = [np.nan, np.inf, -np.inf]
    u_c = [c.step(v) for v in y]
    u_py = [py.step(v) for v in y]
    assert u_c == u_py and c.codes == py.codes and c.n_guarded == py.n_guarded
    assert c.done and py.done
    assert {PLAN, CENTRING, SENSOR} <= set(py.codes)
    assert [c.valves(u) for u in (255.0, -255.0, 0.0, 12.5)] == [comparator_duties(u) for u in
                                                                (255.0, -255.0, 0.0, 12.5)]


def test_c_guard_in_closed_loop_with_the_twin_is_run_guarded(tmp_path):
    d = continuous_step(4000, seed=3)
    twin = paper_twin()
    log = run_guarded(d, Rig(twin, seed=3), load_kg=10.0, orientation="vertical")
    c = _compiled(excitation_header(d), tmp_path)
    rig = Rig(twin, seed=3)
    m = rig.reset(position_mm=100.0, load_kg=10.0, orientation="vertical")
    u, y = [], []
    while not c.done:
        y.append(m.position_mm)
        u.append(c.step(m.position_mm))
        m = rig.step(u[-1])
    assert np.array_equal(u, log.data["u_pwm"].to_numpy())
    assert np.array_equal(y, log.data["position_mm"].to_numpy())
    assert c.codes == log.data["guarded"].tolist() and c.n_guarded > 0


def test_excitation_header_names_the_guard_and_refuses_bad_prefixes():
    d = continuous_step(300, seed=1)
    h = excitation_header(d, prefix="axis2_exc", about="speeds measured on the twin")
    assert "static const axis2_exc_real AXIS2_EXC_BAND_HI_MM = 185.0;" in h
    assert "#define AXIS2_EXC_N_RUNS" in h and "speeds measured on the twin" in h
    with pytest.raises(CodegenError, match="prefix must be a C identifier"):
        excitation_header(d, prefix="9x")
    with pytest.raises(ParameterError, match="ts_s is needed"):
        excitation_header(([255], [3]))


def test_excitation_header_compiles_on_its_own(tmp_path):
    # a target's main includes nothing else first: the header brings what it uses
    from pneusid.cbuild import compile_object

    main_c = ('#include "plan.h"\n'
              "int main(void)\n{\n    exc_state s;\n    int code;\n    exc_reset(&s);\n"
              "    return (int)exc_step(&s, 100.0, &code) + code + exc_done(&s);\n}\n")
    try:
        compile_object({"plan.h": excitation_header(continuous_step(200, seed=1)), "main.c": main_c},
                       "main.c", folder=tmp_path)
    except CompilerNotFoundError as exc:
        pytest.skip(str(exc))
