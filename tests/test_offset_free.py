"""Offset-free PFC-O (issue 12 §1): the disturbance observer, the augmented law, the
runtime controller and the batch kernel (pneusid.law, pneusid.observer,
pneusid.controllers, pneusid.montecarlo)."""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest

from bitwise import bits
from pneusid import law
from pneusid.controllers import InputCompensation, PFCOController, closed_loop_matrices
from pneusid.errors import DesignError, ParameterError, ParameterTypeError, SensorFaultWarning
from pneusid.model import InputNonlinearity
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.montecarlo import closed_loop_batch
from pneusid.observer import (
    PAPER_OBSERVER_POLES,
    design_disturbance_observer,
    design_observer,
)
from pneusid.pfc import design_pfc
from pneusid.rig import Rig, paper_twin
from pneusid.rig.batch import BatchRig
from pneusid.simulate import closed_loop, single_step


@pytest.fixture(scope="module")
def dist_observer(design):
    return design_disturbance_observer(design.A, design.B, design.C, PAPER_OBSERVER_POLES, 0.9)


# ------------------------------------------------------------------ the observer
class TestDisturbanceObserver:
    def test_poles_of_the_augmented_pair_are_placed(self, design, dist_observer):
        Aa, Ba, Ca = law.augment(design.A, design.B, design.C)
        n = design.A.shape[0]
        # the augmentation, written out (x+ = A x + B (u + d), d+ = d)
        np.testing.assert_array_equal(Aa[:n, :n], design.A)
        np.testing.assert_array_equal(Aa[:n, n], design.B)
        assert Aa[n].tolist() == [0.0] * n + [1.0] and Ba[n] == 0.0 and Ca[n] == 0.0
        achieved = np.linalg.eigvals(Aa - np.outer(dist_observer.Kob, Ca))
        np.testing.assert_allclose(np.sort(achieved.real), np.sort([*PAPER_OBSERVER_POLES, 0.9]), atol=1e-9)
        assert np.allclose(achieved.imag, 0.0, atol=1e-9)
        assert dist_observer.disturbance and dist_observer.n_states == n + 1
        assert dist_observer.requested_poles[-1] == 0.9

    def test_estimates_a_constant_input_disturbance(self, design, dist_observer):
        # Open loop, any input: the estimate converges to the true state and d.
        A, B, C = (np.asarray(m, dtype=float) for m in (design.A, design.B, design.C))
        d_true = -37.5
        x, z = np.zeros(3), np.zeros(4)
        Aa, Ba, Ca = law.augment(A, B, C)
        for k in range(400):
            u = 50.0 * math.sin(0.05 * k)
            y = C @ x
            z = np.array(law.observe(Aa, Ba, Ca, dist_observer.Kob, z, u, y))
            x = A @ x + B * (u + d_true)
        assert z[-1] == pytest.approx(d_true, abs=1e-9)
        np.testing.assert_allclose(z[:3], x, atol=1e-9 * max(1.0, np.abs(x).max()))

    def test_a_zero_at_one_is_refused(self):
        # G(z) = (z - 1) / (z - 0.5)^2 · 0.1: a constant input is invisible at the output.
        sys = control.ss(control.tf([0.1, -0.1], [1, -1.0, 0.25], 0.01))
        with pytest.raises(DesignError, match=r"zero at z = 1: rank \[\[A - I, B\], \[C, 0\]\] is 2, expected 3"):
            design_disturbance_observer(sys.A, np.ravel(sys.B), np.ravel(sys.C), [0.1, 0.2], 0.9)

    def test_unobservable_pair_is_refused(self):
        with pytest.raises(DesignError, match="not observable"):
            design_disturbance_observer([[0.5, 0.0], [0.0, 0.3]], [1.0, 1.0], [1.0, 0.0], [0.1, 0.2], 0.9)

    @pytest.mark.parametrize("pole", [1.0, -0.1, 1.5, float("nan")])
    def test_bad_disturbance_pole_names_the_parameter(self, design, pole):
        with pytest.raises(ParameterError, match="disturbance_pole"):
            design_disturbance_observer(design.A, design.B, design.C, PAPER_OBSERVER_POLES, pole)

    def test_wrong_number_of_poles(self, design):
        with pytest.raises(ParameterError, match="poles"):
            design_disturbance_observer(design.A, design.B, design.C, [0.1, 0.2], 0.9)

    def test_b_of_the_wrong_size(self, design):
        with pytest.raises(ParameterError, match="B"):
            design_disturbance_observer(design.A, [1.0, 2.0], design.C, PAPER_OBSERVER_POLES, 0.9)


# ------------------------------------------------------------------ the law
class TestLaw:
    def test_matrices_add_the_gain_one_on_d(self, design, dist_observer):
        m = law.matrices(design, dist_observer)
        assert m.disturbance and m.n_states == 4
        np.testing.assert_array_equal(m.K, [*design.K, 1.0])
        assert m.beta == design.beta
        plain = law.matrices(design, design_observer(design.A, design.C, PAPER_OBSERVER_POLES))
        assert not plain.disturbance and plain.n_states == 3
        np.testing.assert_array_equal(plain.K, design.K)

    def test_input_map_and_its_inverse_round_trip(self):
        p = (3.0, 10.0, 5.0, 1.0, 1.25)
        u = np.linspace(-255.0, 255.0, 1021)
        vv = law.input_map(u, *p)
        # outside the deadband the inverse gives the command back
        outside = (u - 3.0 > 10.0) | (u - 3.0 < -5.0)
        np.testing.assert_allclose(law.input_inverse(vv[outside], *p), u[outside], rtol=0, atol=1e-12)
        # and the map of the inverse is the identity on v
        w = np.linspace(-300.0, 300.0, 601)
        np.testing.assert_allclose(law.input_map(law.input_inverse(w, *p), *p), w, atol=1e-12)
        # the float path equals the array path, bit for bit
        for x in (-200.0, -7.0, 0.0, 4.0, 13.5, 250.0):
            assert bits(law.input_map(x, *p)) == bits(law.input_map(np.array([x]), *p)[0])
            assert bits(law.input_inverse(x, *p)) == bits(law.input_inverse(np.array([x]), *p)[0])

    def test_input_map_is_the_models_nonlinearity(self):
        f = InputNonlinearity(deadband_positive=10.0, deadband_negative=5.0, gain_negative=1.2)
        u = np.linspace(-255.0, 255.0, 511)
        expected = np.where(u > 10.0, u - 10.0, np.where(u < -5.0, 1.2 * (u + 5.0), 0.0))  # as written
        np.testing.assert_allclose(f(u), expected, atol=1e-12)
        c = InputCompensation(u0_pwm=2.0, nonlinearity=f)
        np.testing.assert_allclose([c.linear_input(x) for x in u], f(u - 2.0), atol=1e-12)

    def test_hold(self):
        assert law.hold(40.0, 99.9, 100.0, 0.2) == 0.0
        assert law.hold(40.0, 99.7, 100.0, 0.2) == 40.0
        assert law.hold(40.0, 100.0, 100.0, 0.0) == 40.0
        np.testing.assert_array_equal(law.hold(np.array([1.0, 2.0]), np.array([0.0, 5.0]), 5.0,
                                               np.array([1.0, 1.0])), [1.0, 0.0])


# ------------------------------------------------------------------ the exact solution
def _closed_loop_with_input_disturbance(design, observer):
    """The linear loop of closed_loop_matrices with a second input, d at the plant input."""
    Acl, Bcl, Ccl = closed_loop_matrices(design, observer)
    n = design.A.shape[0]
    Bd = np.zeros_like(Bcl)
    Bd[:n] = np.asarray(design.B, dtype=float)
    return control.ss(Acl, np.column_stack([Bcl, Bd]), Ccl[None, :], 0.0, design.ts_s)


class TestOffsetFree:
    """On the linear model with a constant input disturbance: the exact solution."""

    R_MM, D_PWM = 2.0, 15.0

    def _runtime(self, design, observer, n):
        A, B, C = (np.asarray(m, dtype=float) for m in (design.A, design.B, design.C))
        # the linear model in deviation coordinates: no stroke
        ctrl = PFCOController(design, observer, max_speed_mm_s=1e9, stroke_mm=None)
        x = np.zeros(A.shape[0])
        y = np.empty(n)
        u = np.empty(n)
        for k in range(n):
            y[k] = C @ x
            u[k] = ctrl.step(y[k], self.R_MM)
            x = A @ x + B * (u[k] + self.D_PWM)
        return y, u, ctrl

    def test_runtime_follows_python_control(self, design, dist_observer):
        n = 600
        y, u, _ = self._runtime(design, dist_observer, n)
        assert np.abs(u).max() < 255.0  # linear: no saturation in this test
        sys = _closed_loop_with_input_disturbance(design, dist_observer)
        resp = control.forced_response(sys, T=np.arange(n) * design.ts_s,
                                       U=np.vstack([np.full(n, self.R_MM), np.full(n, self.D_PWM)]))
        np.testing.assert_allclose(y, np.ravel(resp.outputs), rtol=0, atol=1e-9)

    def test_no_steady_state_error_for_a_constant_input_disturbance(self, design, dist_observer):
        # The loop's steady state, solved exactly: (I - Acl) z = Bcl r + Bd d.
        sys = _closed_loop_with_input_disturbance(design, dist_observer)
        z = np.linalg.solve(np.eye(sys.nstates) - sys.A, sys.B @ [self.R_MM, self.D_PWM])
        assert (sys.C @ z).item() == pytest.approx(self.R_MM, abs=1e-9)
        assert z[-1] == pytest.approx(self.D_PWM, abs=1e-7)  # d̂ = d at rest
        # and the runtime gets there
        y, _, ctrl = self._runtime(design, dist_observer, 3000)
        assert y[-1] == pytest.approx(self.R_MM, abs=1e-9)
        assert ctrl.state[-1] == pytest.approx(self.D_PWM, abs=1e-6)

    def test_todays_pfco_keeps_an_offset(self, design):
        # The same disturbance with the paper's observer: the steady state misses r,
        # so the test above can fail.
        obs = design_observer(design.A, design.C, PAPER_OBSERVER_POLES)
        sys = _closed_loop_with_input_disturbance(design, obs)
        z = np.linalg.solve(np.eye(sys.nstates) - sys.A, sys.B @ [self.R_MM, self.D_PWM])
        assert abs((sys.C @ z).item() - self.R_MM) > 0.01

    def test_d_hat_is_held_while_saturated(self, design, dist_observer):
        ctrl = PFCOController(design, dist_observer)
        u = ctrl.step(0.0, 100.0)
        assert u == 255.0 and ctrl.state[-1] == 0.0  # held at its reset value
        ctrl2 = PFCOController(design, dist_observer, stroke_mm=None)  # r = 0: deviation coordinates
        ctrl2.step(0.0, 0.0)
        ctrl2.step(0.5, 0.0)  # not saturated: d̂ moves
        assert ctrl2.state[-1] != 0.0

    def test_margins_of_the_augmented_loop(self, design, dist_observer):
        from pneusid.robustness import loop_transfer, margins

        L = loop_transfer(design, dist_observer)
        assert L.nstates == 3 + 4
        # the compensator integrates (d̂): |L| grows without bound towards z = 1
        assert abs(complex(L(np.exp(1j * 1e-6)))) > 1e3
        m = margins(design, dist_observer)
        assert m.stable and m.loop == "pfc-o"
        # the state-feedback-with-observer loop as python-control builds it, from the matrices
        Aa, Ba, Ca = law.augment(design.A, design.B, design.C)
        Ka = np.append(design.K, 1.0)
        F = control.ss(Aa - np.outer(Ba, Ka) - np.outer(dist_observer.Kob, Ca), dist_observer.Kob[:, None],
                       Ka[None, :], 0.0, design.ts_s)
        G = control.ss(design.A, np.asarray(design.B)[:, None], np.asarray(design.C)[None, :], 0.0, design.ts_s)
        gm, pm, _, _ = control.margin(F * G)
        assert m.gain_margin == pytest.approx(gm, rel=1e-6)
        assert m.phase_margin_deg == pytest.approx(pm, rel=1e-6)


def test_design_gate_runs_on_the_augmented_loop(design, dist_observer):
    from pneusid.gate import check_design
    from pneusid.robustness import margins

    v = check_design(design, dist_observer)
    assert v.safe
    # the loop poles: eig(A - B K) and the augmented observer's (separation), 3 + 4 of them
    loop = np.array([complex(re, im) for re, im in v.checks["loop_poles"]])
    expected = np.concatenate([np.linalg.eigvals(design.A - np.outer(design.B, design.K)),
                               [*PAPER_OBSERVER_POLES, 0.9]])
    np.testing.assert_allclose(np.sort_complex(loop), np.sort_complex(expected.astype(complex)), atol=1e-7)
    assert v.checks["delay_margin_samples"] == pytest.approx(margins(design, dist_observer).delay_margin_samples,
                                                             rel=1e-9)
    # and it differs from today's loop: the integrator of d̂ costs margin
    plain = check_design(design, design_observer(design.A, design.C, PAPER_OBSERVER_POLES))
    assert v.checks["delay_margin_samples"] < plain.checks["delay_margin_samples"]


# ------------------------------------------------------------------ runtime == batch
@pytest.fixture(scope="module")
def offset_free_controllers(design, dist_observer):
    comp = InputCompensation(u0_pwm=1.5, nonlinearity=InputNonlinearity(deadband_positive=4.0,
                                                                        deadband_negative=1.0,
                                                                        gain_negative=1.3))
    return [
        PFCOController(design, dist_observer),
        PFCOController(design, dist_observer, hold_band_mm=0.2),
        PFCOController(design, dist_observer, compensation=comp),
        PFCOController(design, dist_observer, hold_band_mm=0.1, compensation=comp),
    ]


def _like(c: PFCOController, **kw) -> PFCOController:
    opts = dict(u_limit=c.u_limit, max_speed_mm_s=c.max_speed_mm_s, hold_band_mm=c.hold_band_mm,
                compensation=c.compensation)
    opts.update(kw)
    return PFCOController(c.design, c.observer, **opts)


class TestBatchEqualsRuntime:
    def test_every_run_equals_the_runtime_loop(self, offset_free_controllers):
        cases = [(0.0, "horizontal"), (10.0, "vertical")]
        ctrls = [c for c in offset_free_controllers for _ in cases]
        loads = [c[0] for _ in offset_free_controllers for c in cases]
        orients = [c[1] for _ in offset_free_controllers for c in cases]
        r = single_step(100.0, duration_s=2.5)
        runs = closed_loop_batch(ctrls, BatchRig(paper_twin(), seeds=list(range(len(ctrls)))), r,
                                 load_kg=loads, orientation=orients)
        for i, c in enumerate(ctrls):
            log = closed_loop(_like(c), Rig(paper_twin(), seed=i), r, load_kg=loads[i], orientation=orients[i])
            for col in ("position_mm", "p1_mpa", "u_pwm"):
                np.testing.assert_array_equal(bits(getattr(runs, col)[i]), bits(getattr(log, col)),
                                              err_msg=f"run {i}: {col}")
        assert (runs.u_pwm[2:4] != runs.u_pwm[0:2]).any()  # compensation changes the command
        held = runs.u_pwm[2] == 0.0
        assert held.any()

    def test_mixed_with_todays_design_of_the_same_order(self, design):
        # A 3-state offset-free design (2-state model augmented) beside a 3-state plain one.
        d2 = design_pfc(control.tf([0, 0.02, 0.01], [1, -1.5, 0.5], 0.01), lam=0.9, n1=2)
        off = PFCOController(d2, design_disturbance_observer(d2.A, d2.B, d2.C, [0.2, 0.1], 0.9))
        plain = PFCOController(design, design_observer(design.A, design.C, PAPER_OBSERVER_POLES))
        r = single_step(50.0, duration_s=1.5)
        runs = closed_loop_batch([off, plain], BatchRig(paper_twin(), seeds=[0, 1]), r)
        for i, c in enumerate((off, plain)):
            log = closed_loop(_like(c), Rig(paper_twin(), seed=i), r)
            np.testing.assert_array_equal(bits(runs.u_pwm[i]), bits(log.u_pwm))

    def test_sensor_faults_with_compensation(self, offset_free_controllers):
        # a fault rule tighter than the rod's speed: faults during the step, the
        # estimate predicted with the linear block's input of the command 0 (u0 = 1.5)
        c = _like(offset_free_controllers[3], max_speed_mm_s=5.0)
        assert c._v_safe != 0.0
        r = single_step(100.0, duration_s=1.0)
        with pytest.warns(SensorFaultWarning, match="closed_loop_batch: 1 of 1 runs had sensor faults"):
            runs = closed_loop_batch([c], BatchRig(paper_twin(), seeds=[0]), r)
        ctrl = _like(c)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SensorFaultWarning)
            log = closed_loop(ctrl, Rig(paper_twin(), seed=0), r)
        assert ctrl.n_faults == runs.n_faults[0] > 0
        np.testing.assert_array_equal(bits(runs.u_pwm[0]), bits(log.u_pwm))
        np.testing.assert_array_equal(bits(runs.position_mm[0]), bits(log.position_mm))


class TestBadInput:
    def test_hold_band(self, design, dist_observer):
        with pytest.raises(ParameterError, match="hold_band_mm"):
            PFCOController(design, dist_observer, hold_band_mm=-1.0)

    def test_compensation_type(self, design, dist_observer):
        with pytest.raises(ParameterTypeError, match="compensation"):
            PFCOController(design, dist_observer, compensation={"u0_pwm": 1.0})

    def test_compensation_values(self):
        with pytest.raises(ParameterError, match="u0_pwm"):
            InputCompensation(u0_pwm=float("inf"))
        with pytest.raises(ParameterTypeError, match="nonlinearity"):
            InputCompensation(nonlinearity=(1.0, 2.0))

    def test_reset_state_of_the_augmented_length(self, design, dist_observer):
        c = PFCOController(design, dist_observer)
        c.reset(x0=[0.0, 0.0, 0.0, 5.0])
        assert c.state.tolist() == [0.0, 0.0, 0.0, 5.0]
        with pytest.raises(ParameterError, match="x0"):
            c.reset(x0=[0.0, 0.0, 0.0])


# ------------------------------------------------------------------ gains, load cases
class TestGainsAndLoadCases:
    def test_offset_free_gains_round_trip(self, tmp_path, design, dist_observer):
        from pneusid.gains import build_gains, read_gains, write_gains

        comp = InputCompensation(u0_pwm=-2.0, nonlinearity=InputNonlinearity(deadband_positive=1.5))
        path = write_gains(tmp_path / "g.json", build_gains(design, dist_observer, model=PAPER_EQ1, hold_band_mm=0.25,
                                                            compensation=comp))
        g = read_gains(path)
        assert g.format_version == 3 and g.offset_free and g.hold_band_mm == 0.25 and g.compensation == comp
        np.testing.assert_array_equal(g.observer.Kob, dist_observer.Kob)
        assert g.verdict.safe and g.robustness["pfc-o"].stable
        a, b = g.controller(), PFCOController(design, dist_observer, hold_band_mm=0.25, compensation=comp)
        for k in range(200):
            y = 0.3 * k if k < 100 else 30.0 + math.sin(k)
            assert bits(a.step(y, 40.0)) == bits(b.step(y, 40.0))

    def test_version_2_file_reads_as_todays_pfco(self, tmp_path, design):
        import json

        from pneusid.gains import build_gains, read_gains, write_gains

        obs = design_observer(design.A, design.C, PAPER_OBSERVER_POLES)
        path = write_gains(tmp_path / "g.json", build_gains(design, obs, model=PAPER_EQ1))
        doc = json.loads(path.read_text())
        doc["version"] = 2
        del doc["command"], doc["observer"]["disturbance"]
        path.write_text(json.dumps(doc))
        g = read_gains(path)
        assert g.format_version == 2 and not g.offset_free and g.hold_band_mm == 0.0 and g.compensation is None
        # a version-2 file with the version-3 blocks is refused
        doc["command"] = {"hold_band_mm": 0.0, "input_compensation": None}
        path.write_text(json.dumps(doc))
        from pneusid.errors import GainsFormatError

        with pytest.raises(GainsFormatError, match=r"g\.json: \$"):
            read_gains(path)

    def test_an_offset_free_file_with_n_gains_is_refused(self, tmp_path, design, dist_observer):
        import json

        from pneusid.errors import GainsFormatError
        from pneusid.gains import build_gains, read_gains, write_gains

        path = write_gains(tmp_path / "g.json", build_gains(design, dist_observer, model=PAPER_EQ1))
        doc = json.loads(path.read_text())
        doc["observer"]["Kob"] = doc["observer"]["Kob"][:3]
        path.write_text(json.dumps(doc))
        with pytest.raises(GainsFormatError, match=r"\$\.observer\.Kob: expected 4 entries \(states and the disturbance\); got 3"):
            read_gains(path)

    def test_load_cases_run_an_offset_free_gains_file(self, tmp_path, design, dist_observer):
        from pneusid.gains import build_gains, write_gains
        from pneusid.loadcases import compare_designs, run_load_cases

        path = write_gains(tmp_path / "g.json",
                           build_gains(design, dist_observer, model=PAPER_EQ1, hold_band_mm=0.5))
        res = run_load_cases(path, loads_kg=[0.0, 10.0], orientations=["vertical"], single_duration_s=2.0,
                             profiles=["single-step"])
        assert res.conditions["disturbance_observer"] and res.conditions["hold_band_mm"] == 0.5
        assert res.conditions["controller"].startswith("offset-free PFC-O")
        # compare_designs() runs the same runs through the batch kernel: the same indices, bit for bit
        t = compare_designs({"of": path}, loads_kg=[0.0, 10.0], orientations=["vertical"], duration_s=2.0)
        for col in ("iae_mm_s", "steady_state_error_percent", "settling_time_s", "u_rms_settled_pwm"):
            np.testing.assert_array_equal(bits(t[col].to_numpy()), bits(res.table[col].to_numpy()), err_msg=col)

    def test_targets_are_computed_from_the_table(self):
        import pandas as pd

        from pneusid.loadcases import offset_free_targets

        rows = []
        for name, ess, iae, sc, rms in (("a", 0.75, 53.0, 3.0, 10.0), ("b", 0.05, 50.0, 0.0, 4.0)):
            rows += [{"design": name, "load_kg": 10.0, "orientation": "vertical", "steady_state_error_percent": ess,
                      "iae_mm_s": 1.0, "u_sign_changes_settled": 0.0, "u_rms_settled_pwm": 0.0},
                     {"design": name, "load_kg": 0.0, "orientation": "horizontal", "steady_state_error_percent": 0.0,
                      "iae_mm_s": iae, "u_sign_changes_settled": sc, "u_rms_settled_pwm": rms}]
        t = offset_free_targets(pd.DataFrame(rows), baseline="a", candidate="b")
        assert t["met"].tolist() == [True, True, True, False]  # RMS 4 > 10 / 5
        assert t["candidate"].tolist() == [0.05, 50.0, 0.0, 4.0]
        with pytest.raises(ParameterError, match="design 'c' at 10 kg vertical once; got 0 rows"):
            offset_free_targets(pd.DataFrame(rows), baseline="a", candidate="c")

    def test_compare_over_draws(self, design, dist_observer):
        from pneusid.loadcases import compare_designs
        from pneusid.montecarlo import ScenarioSet, full_command

        g = {"of": (design, dist_observer)}
        kw = dict(loads_kg=[0.0, 10.0], orientations=["vertical"], duration_s=2.0)
        one = compare_designs(g, **kw)
        three = compare_designs(g, n_draws=3, seed=4, **kw)
        assert three["draw"].tolist() == [0, 0, 1, 1, 2, 2] and one["draw"].tolist() == [0, 0]
        # draw 0 is the nominal twin, with the seed: the same runs as n_draws=1 with that seed
        nominal = compare_designs(g, seed=4, **kw)
        for col in ("iae_mm_s", "steady_state_error_percent", "u_rms_settled_pwm"):
            np.testing.assert_array_equal(bits(three[col].to_numpy()[:2]), bits(nominal[col].to_numpy()), err_msg=col)
        # the drawn twins differ from the nominal one
        assert not np.array_equal(three["iae_mm_s"].to_numpy()[2:4], three["iae_mm_s"].to_numpy()[:2])
        # reachable is full command's verdict on the same scenarios
        s = ScenarioSet(load_cases=[(0.0, "vertical"), (10.0, "vertical")], n_draws=3, seed=4)
        assert three["reachable"].tolist() == full_command(s, duration_s=2.0).reachable.tolist()
        assert three["reachable"].tolist()[:2] == [True, False]  # 10 kg does not settle in 2 s
        with pytest.raises(ParameterError, match="n_draws must be"):
            compare_designs(g, n_draws=0, **kw)

    def test_target_rates_count_each_draw_on_its_own(self):
        import pandas as pd

        from pneusid.loadcases import offset_free_targets, target_rates

        rows = []
        # draw 0: b meets all four; draw 1: b's ess misses on a reachable twin; draw 2: 10 kg unreachable
        for draw, ess_b, reach in ((0, 0.05, True), (1, 0.3, True), (2, 100.0, False)):
            for name, ess, iae, sc, rms in (("a", 0.75, 53.0, 3.0, 10.0), ("b", ess_b, 50.0, 0.0, 1.0)):
                rows += [{"design": name, "draw": draw, "load_kg": 10.0, "orientation": "vertical",
                          "reachable": reach, "steady_state_error_percent": ess, "iae_mm_s": 1.0,
                          "u_sign_changes_settled": 0.0, "u_rms_settled_pwm": 0.0},
                         {"design": name, "draw": draw, "load_kg": 0.0, "orientation": "horizontal",
                          "reachable": True, "steady_state_error_percent": 0.0, "iae_mm_s": iae,
                          "u_sign_changes_settled": sc, "u_rms_settled_pwm": rms if draw != 1 else math.nan}]
        table = pd.DataFrame(rows)
        r = target_rates(table, offset_free_targets, baseline="a", candidate="b").set_index("target")
        ess = r.loc["10 kg vertical steady-state error"]
        assert (ess["draws"], ess["met"], ess["unreachable"], ess["nominal"]) == (3, 1, 1, 0.05)
        assert (ess["median"], ess["min"], ess["max"]) == (0.3, 0.05, 100.0)
        rms = r.loc["0 kg horizontal RMS of u after settling"]
        assert (rms["met"], rms["not_settled"], rms["median"]) == (2, 1, 1.0)
        # the counts are those of offset_free_targets applied to each draw's rows alone
        for target, row in r.iterrows():
            alone = [offset_free_targets(table[table.draw == d], baseline="a", candidate="b").set_index("target")
                     .loc[target, "met"] for d in range(3)]
            assert row["met"] == sum(alone), target
        with pytest.raises(ParameterError, match="no column 'reachable'"):
            target_rates(table.drop(columns="reachable"), offset_free_targets, baseline="a", candidate="b")

    def test_robust_targets_leave_unreachable_cases_out(self):
        import pandas as pd

        from pneusid.tuning import robust_targets

        t = pd.DataFrame({"design": ["a"] * 3 + ["b"] * 3, "load_kg": [0.0, 5.0, 10.0] * 2,
                          "orientation": "vertical", "reachable": [True, True, False] * 2,
                          "iae_mm_s": [50.0, 80.0, 500.0, 45.0, 60.0, 500.0]})
        got = robust_targets(t, baseline="a", candidate="b").set_index("target")
        worst = got.loc["worst-case IAE over the load cases"]
        assert (worst["case"], worst["baseline"], worst["candidate"], worst["met"]) == ("5 kg vertical", 80.0, 60.0, True)
        # without the column every case counts, and the unreachable one (the same for both) decides
        assert not robust_targets(t.drop(columns="reachable"), baseline="a", candidate="b")["met"].iloc[0]


# ------------------------------------------------------------------ input compensation
def test_compensation_inverts_a_hammerstein_plant_exactly(design, dist_observer):
    """Round trip: a Hammerstein plant (u0, deadband, a gain per direction in front of the
    linear block) with the compensation of its own model runs the loop of the linear
    block alone (the law's v reaches the linear block unchanged), to rounding."""
    from pneusid.model import Offsets, PolynomialModel
    from pneusid.simulate import LinearPlant

    f = InputNonlinearity(deadband_positive=6.0, deadband_negative=4.0, gain_positive=1.0, gain_negative=1.4)
    ham = PolynomialModel(a=PAPER_EQ1.a, b=PAPER_EQ1.b, ts_s=0.01, structure="hammerstein",
                          offsets=Offsets(u0=3.0), nonlinearity=f)
    lin = PolynomialModel(a=PAPER_EQ1.a, b=PAPER_EQ1.b, ts_s=0.01)
    r = np.concatenate([np.full(150, 3.0), np.full(150, -2.0)])  # small steps: no saturation

    def run(plant, ctrl):
        y = plant.reset(position_mm=0.0).position_mm
        out, us = [], []
        for rk in r:
            u = ctrl.step(y, rk)
            us.append(u)
            y = plant.step(u).position_mm
            out.append(y)
        return np.array(out), np.array(us)

    # the linear model in deviation coordinates (r = 3, -2 mm): no stroke
    y_comp, u_comp = run(LinearPlant(ham), PFCOController(design, dist_observer, stroke_mm=None,
                                                          compensation=InputCompensation.from_model(ham)))
    y_lin, _ = run(LinearPlant(lin), PFCOController(design, dist_observer, stroke_mm=None))
    assert np.abs(u_comp).max() < 255.0
    np.testing.assert_allclose(y_comp, y_lin, rtol=0, atol=1e-9)
    # without the compensation the deadband and the gains change the loop
    y_raw, _ = run(LinearPlant(ham), PFCOController(design, dist_observer, stroke_mm=None))
    assert np.abs(y_raw - y_lin).max() > 0.01
