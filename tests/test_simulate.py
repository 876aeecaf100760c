"""Tests of pneusid.simulate: profiles, the linear plant, closed loops, the batch kernel."""

import control
import numpy as np
import pytest

from pneusid.controllers import PFCController, PFCOController, PIController
from pneusid.errors import PneusidError
from pneusid.logs import CLOSED_LOOP_COLUMNS, read_log, write_log
from pneusid.observer import design_observer
from pneusid.pfc import design_pfc
from pneusid.simulate import (
    NOMINAL_P1_MPA,
    LinearPlant,
    closed_loop,
    multi_step,
    pfco_batch,
    single_step,
)

EQ1 = control.tf([0, 0.001269, 0.0004517, -0.0003498], [1, -1.932, 1.09, -0.1577], 0.01)


@pytest.fixture(scope="module")
def pfco():
    d = design_pfc(EQ1, lam=0.95, n1=2)
    return d, design_observer(d.A, d.C, [0.05, 0.04, 0.001])


def test_profiles():
    r = single_step(100.0, duration_s=5.0)
    assert r.shape == (500,) and np.all(r == 100.0)
    m = multi_step((10.0, 20.0, 30.0), duration_s=18.0)
    assert m.shape == (1800,)
    assert [m[0], m[600], m[1200], m[-1]] == [10.0, 20.0, 30.0, 30.0]
    assert np.count_nonzero(np.diff(m)) == 2
    with pytest.raises(PneusidError, match="duration_s"):
        single_step(duration_s=-1)
    with pytest.raises(PneusidError, match="levels_mm"):
        multi_step([])


def test_linear_plant_matches_forced_response():
    rng = np.random.default_rng(1)
    u = np.clip(rng.normal(0, 150, 300), -255, 255)
    plant = LinearPlant(EQ1)
    y = [plant.reset().position_mm] + [plant.step(v).position_mm for v in u[:-1]]
    ref = control.forced_response(EQ1, np.arange(300) * 0.01, u).outputs
    np.testing.assert_allclose(y, ref, rtol=1e-9, atol=1e-9)


def test_linear_plant_saturates_and_refuses_load():
    plant = LinearPlant(EQ1)
    plant.reset()
    m = plant.step(1000.0)
    assert (m.valve_a_duty, m.valve_b_duty) == (255, 0)
    assert plant.step(-3.4).valve_b_duty == 3
    with pytest.raises(PneusidError, match="load_kg"):
        plant.reset(load_kg=5.0)


def test_closed_loop_log_is_valid_and_round_trips(tmp_path, pfco):
    d, obs = pfco
    log = closed_loop(PFCOController(d, obs), LinearPlant(EQ1), single_step(100.0, duration_s=2.0),
                      run_id="sim-pfco-1")
    assert tuple(log.data.columns[:7]) == CLOSED_LOOP_COLUMNS
    assert {"xhat_1", "xhat_2", "xhat_3"} <= set(log.data.columns)
    assert log.is_simulated and log.entry.kind == "closed-loop" and log.entry.controller == "PFC-O"
    assert np.all(log.p1_mpa == NOMINAL_P1_MPA)
    path = write_log(tmp_path / log.entry.file, log.data, log.entry)
    back = read_log(path)
    np.testing.assert_array_equal(back.position_mm, log.position_mm)
    assert back.entry == log.entry


def test_closed_loop_equals_batch_kernel(pfco):
    d, obs = pfco
    r = multi_step((50.0, 120.0, 30.0), duration_s=6.0)
    log = closed_loop(PFCOController(d, obs), LinearPlant(EQ1), r)
    # the plant realises EQ1 by tf2ss, the kernel uses the design's realisation:
    # the same input-output map, so the same numbers
    run = pfco_batch(d.A, d.B, d.C, d.K[None], [d.beta], obs.Kob, r)
    np.testing.assert_allclose(run.position_mm[0], log.position_mm, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.u_pwm[0], log.u_pwm, rtol=0, atol=1e-9)


def test_state_estimate_logged_is_the_one_used(pfco):
    d, obs = pfco
    r = single_step(100.0, duration_s=1.0)
    log = closed_loop(PFCOController(d, obs), LinearPlant(EQ1), r)
    xhat = log.data[["xhat_1", "xhat_2", "xhat_3"]].to_numpy()
    u_law = np.clip(-xhat @ d.K + d.beta * r, -255, 255)
    np.testing.assert_allclose(log.u_pwm, u_law, atol=1e-9)


def test_pi_and_pfc_run(pfco):
    d, _ = pfco
    r = single_step(100.0, duration_s=3.0)
    pi = closed_loop(PIController(2.0, 1.0, ts_s=0.01), LinearPlant(EQ1), r)
    assert pi.entry.controller == "PI" and "xhat_1" not in pi.data.columns
    pfc = closed_loop(PFCController(d), LinearPlant(EQ1), r)
    assert pfc.entry.controller == "PFC"
    assert np.max(np.abs(pi.u_pwm)) <= 255.0


def test_closed_loop_on_rig(pfco):
    from pneusid.rig import Rig

    d, obs = pfco
    log = closed_loop(PFCOController(d, obs), Rig(seed=3), single_step(50.0, duration_s=1.0),
                      load_kg=1.0, orientation="vertical", run_id="rig-run")
    assert "force_n" in log.data.columns
    assert log.entry.load_kg == 1.0 and log.entry.orientation == "vertical"
    assert log.entry.provenance.seed == 3 and log.entry.provenance.parameters_hash
    assert log.position_mm[-1] > 10.0  # it moved toward the setpoint


def test_batch_shapes_and_errors():
    A, B, C = [[0.5]], [0.5], [1.0]
    run = pfco_batch(A, B, C, [[0.6], [0.3]], [0.4, 0.2], [0.5], np.ones(4))
    assert run.position_mm.shape == (2, 4) and run.u_pwm.shape == (2, 4)
    # per-design observer gains give the same result when they are equal
    run2 = pfco_batch(A, B, C, [[0.6], [0.3]], [0.4, 0.2], [[0.5], [0.5]], np.ones(4))
    np.testing.assert_allclose(run.position_mm, run2.position_mm)
    with pytest.raises(PneusidError, match="beta"):
        pfco_batch(A, B, C, [[0.6], [0.3]], [0.4], [0.5], np.ones(4))
    with pytest.raises(PneusidError, match="setpoint_mm"):
        pfco_batch(A, B, C, [[0.6]], [0.4], [0.5], [np.nan, 1.0])


def test_batch_with_initial_observer_error_matches_object_loop(pfco):
    d, obs = pfco
    xhat0 = np.array([3.0, -1.0, 0.5])
    r = single_step(1.0, duration_s=2.0)  # small: the command is not saturated
    ctrl = PFCOController(d, obs, stroke_mm=None)  # pfco_batch's linear model: no stroke
    ctrl.reset(x0=xhat0)
    x = np.zeros(3)
    y_ref, u_ref = [], []
    for rk in r:
        y = float(d.C @ x)
        u = ctrl.step(y, rk)
        y_ref.append(y)
        u_ref.append(u)
        x = d.A @ x + d.B * u
    run = pfco_batch(d.A, d.B, d.C, np.vstack([d.K, d.K]), [d.beta, d.beta], obs.Kob, r,
                     xhat0=np.vstack([xhat0, np.zeros(3)]))
    np.testing.assert_allclose(run.u_pwm[0], u_ref, atol=1e-9)
    np.testing.assert_allclose(run.position_mm[0], y_ref, atol=1e-9)
    assert np.abs(run.u_pwm[1] - run.u_pwm[0]).max() > 1.0  # the error mattered


def test_the_compiled_batch_loop_is_the_law_run_as_python(pfco):
    # pfco_batch runs pneusid.law.saturated_loop compiled by numba; the same function run
    # by CPython gives the same bits (saturated at the start, an initial observer error)
    from pneusid import law

    d, obs = pfco
    K = np.vstack([d.K, 1.3 * d.K, 0.7 * d.K])
    beta = np.array([d.beta, 1.3 * d.beta, 0.7 * d.beta])
    r = single_step(100.0, duration_s=0.6)
    xhat0 = np.array([[3.0, -1.0, 0.5], [0.0, 0.0, 0.0], [-2.0, 0.5, 0.0]])
    run = pfco_batch(d.A, d.B, d.C, K, beta, obs.Kob, r, xhat0=xhat0)
    assert np.abs(run.u_pwm).max() == 255.0  # the saturation is exercised
    e, F = -xhat0, d.A[None] - obs.Kob[None, :, None] * d.C[None, None, :]
    E = np.empty((r.size, 3, 3))
    for k in range(r.size):
        E[k], e = e.T, np.einsum("ijl,il->ij", F, e)
    y, u = np.empty((3, r.size)), np.empty((3, r.size))
    law.saturated_loop(d.A, d.B, d.C, K, beta, r, 255.0, np.zeros((3, 3)), E, y, u)
    np.testing.assert_array_equal(run.position_mm, y)
    np.testing.assert_array_equal(run.u_pwm, u)
