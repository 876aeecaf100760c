"""Tests of the simulated rig: parameters, physics sanity, sensors, interface."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pneusid.errors import ParameterError, ParameterTypeError, RigParameterError
from pneusid.rig import Measurement, Plant, Rig, RigParameters, parameters_hash
from pneusid.rig.physics import (
    ANR_DENSITY_KG_M3,
    iso6358_flow_kg_s,
    stribeck_friction_n,
)
from pneusid.rig.simulator import _pwm_segments


def _drive(rig: Rig, u, n: int) -> list[Measurement]:
    return [rig.step(u) for _ in range(n)]


def _multi_step(n_repeat: int = 3) -> np.ndarray:
    """A slow manoeuvre that stays off the stops: extend, hold, retract, hold."""
    pattern = [255] * 60 + [0] * 30 + [-200] * 45 + [0] * 30 + [150] * 50 + [-255] * 30 + [0] * 30
    return np.array(pattern * n_repeat, dtype=float)


# --------------------------------------------------------------- parameters
class TestParameters:
    def test_defaults_valid_and_geometry(self):
        p = RigParameters()
        assert p.area1_m2 == pytest.approx(math.pi * 0.04**2 / 4)
        assert p.area2_m2 == pytest.approx(math.pi * (0.04**2 - 0.016**2) / 4)

    @pytest.mark.parametrize(
        "field, value, match",
        [
            ("piston_mass_kg", -1.0, r"piston_mass_kg must be a finite number > 0 and <= 100; got -1.0"),
            ("bore_mm", 0.0, r"bore_mm must be a finite number >= 1 and <= 500; got 0.0"),
            ("supply_pressure_mpa", -0.05, r"supply_pressure_mpa must be a finite number > 0 and <= 2"),
            ("stroke_mm", math.nan, r"stroke_mm must be a finite number .*; got nan"),
            ("inlet_critical_ratio", 1.0, r"inlet_critical_ratio must be a finite number >= 0 and < 1; got 1.0"),
            ("substeps", 0, r"substeps must be an integer >= 1 and <= 1000; got 0"),
            ("payload_friction_n_per_n", -0.1, r"payload_friction_n_per_n must be a finite number >= 0 and <= 2; got -0.1"),
        ],
    )
    def test_out_of_range_names_field_range_value(self, field, value, match):
        with pytest.raises(ParameterError, match=rf"RigParameters\.{match}"):
            RigParameters(**{field: value})

    def test_cross_field_checks(self):
        with pytest.raises(RigParameterError, match=r"rod_mm must be smaller than bore_mm=40.0; got 40.0"):
            RigParameters(rod_mm=40.0)
        with pytest.raises(RigParameterError, match=r"static_friction_n must be >= coulomb_friction_n=8.0; got 5.0"):
            RigParameters(static_friction_n=5.0)

    def test_wrong_types(self):
        with pytest.raises(ParameterTypeError, match=r"bore_mm must be a real number; got '40' \(str\)"):
            RigParameters(bore_mm="40")
        with pytest.raises(ParameterTypeError, match=r"substeps must be an integer; got 10.0"):
            RigParameters(substeps=10.0)
        with pytest.raises(TypeError, match="unexpected keyword"):
            RigParameters(bore=40.0)

    def test_frozen_and_hash(self):
        p = RigParameters()
        with pytest.raises(AttributeError, match="cannot assign to field 'bore_mm'"):
            p.bore_mm = 50.0  # type: ignore[misc]
        assert parameters_hash(RigParameters(bore_mm=40)) == parameters_hash(p)
        assert parameters_hash(RigParameters(bore_mm=40.5)) != parameters_hash(p)

    def test_hash_of_a_version_1_set_is_kept(self):
        # payload_friction_n_per_n came with simulator version 2; at 0 (the
        # version-1 physics) it is left out of the hash, which the shipped
        # version-1 logs recorded.
        import json

        from pneusid.rig.experiments import LEGACY_RUNS
        from pneusid.logs import read_manifest

        shipped = {e.id: e for e in read_manifest(Path(__file__).parents[1] / "data" / "experiments")}
        for run in LEGACY_RUNS:
            assert shipped[run.run_id].provenance.parameters_hash == parameters_hash(RigParameters())
        assert "payload_friction_n_per_n" not in json.loads(RigParameters().canonical_json())
        with_friction = RigParameters(payload_friction_n_per_n=0.1)
        assert json.loads(with_friction.canonical_json())["payload_friction_n_per_n"] == 0.1
        assert parameters_hash(with_friction) != parameters_hash(RigParameters())


# -------------------------------------------------------- physics functions
class TestPhysicsFunctions:
    kw = dict(conductance_dm3_s_bar=0.3, critical_ratio=0.3)

    def test_iso6358_choked_value(self):
        # Sonic flow: q = C rho0 p_u (ISO 6358), with C in m^3/(s Pa).
        q = iso6358_flow_kg_s(6e5, 1e5, **self.kw)
        assert q == pytest.approx(0.3e-8 * ANR_DENSITY_KG_M3 * 6e5, rel=1e-12)

    def test_iso6358_subsonic_ellipse_and_continuity(self):
        b = 0.3
        qc = iso6358_flow_kg_s(5e5, 0.0, **self.kw)
        r = 0.7
        q = iso6358_flow_kg_s(5e5, r * 5e5, **self.kw)
        assert q == pytest.approx(qc * math.sqrt(1 - ((r - b) / (1 - b)) ** 2), rel=1e-12)
        # Continuous at the laminar switch, zero at equal pressures, antisymmetric.
        lo = iso6358_flow_kg_s(5e5, 0.995 * 5e5 * (1 - 1e-12), **self.kw)
        hi = iso6358_flow_kg_s(5e5, 0.995 * 5e5 * (1 + 1e-12), **self.kw)
        assert lo == pytest.approx(hi, rel=1e-6)
        assert iso6358_flow_kg_s(5e5, 5e5, **self.kw) == 0.0
        assert iso6358_flow_kg_s(4e5, 5e5, **self.kw) == -iso6358_flow_kg_s(5e5, 4e5, **self.kw)

    def test_stribeck(self):
        kw = dict(coulomb_n=8.0, static_n=14.0, stribeck_m_s=0.005, viscous_n_s_m=60.0)
        assert stribeck_friction_n(1.0, **kw) == pytest.approx(8.0 + 60.0, rel=1e-9)
        assert stribeck_friction_n(-0.005, **kw) == pytest.approx(-(8 + 6 * math.exp(-1) + 0.3))


# ------------------------------------------------------------ physics sanity
class TestSanity:
    def test_both_valves_shut_rod_stays_put(self):
        rig = Rig()
        first = rig.reset(position_mm=80.0)
        out = _drive(rig, 0, 500)
        assert {m.position_mm for m in out} == {first.position_mm}
        assert rig.state["velocity_mm_s"] == 0.0

    def test_stiction_holds_below_breakaway_and_slips_above(self):
        p = RigParameters()
        a1 = p.area1_m2
        balance_mpa = p.chamber2_pressure_mpa * p.area2_m2 / a1
        below = balance_mpa + 0.8 * p.static_friction_n / a1 * 1e-6
        above = balance_mpa + 1.5 * p.static_friction_n / a1 * 1e-6
        rig = Rig(replace_params(leakage_kg_s_mpa=0.0))
        rig.reset(position_mm=100.0, p1_mpa=below)
        assert {m.position_mm for m in _drive(rig, 0, 200)} == {100.0}
        rig.reset(position_mm=100.0, p1_mpa=above)
        out = _drive(rig, 0, 200)
        # Slips, moves on the trapped air spring, and sticks again.
        assert out[-1].position_mm > 100.0
        assert out[-1].position_mm == out[-50].position_mm
        assert rig.state["velocity_mm_s"] == 0.0

    @pytest.mark.parametrize("mode", ["averaged", "switching"])
    def test_inlet_open_extends_to_stop_and_stays(self, mode):
        rig = Rig(valve_mode=mode)
        rig.reset(position_mm=0.0)
        out = _drive(rig, 255, 300)
        stroke = rig.params.stroke_mm
        assert [m.position_mm for m in out[-100:]] == [stroke] * 100
        assert rig.state["velocity_mm_s"] == 0.0
        # And retracting to the other stop.
        out = _drive(rig, -255, 300)
        assert [m.position_mm for m in out[-100:]] == [0.0] * 100

    @pytest.mark.parametrize("mode", ["averaged", "switching"])
    @pytest.mark.parametrize("load_kg, orientation", [(0.0, "horizontal"), (10.0, "vertical")])
    def test_p1_stays_between_atmosphere_and_supply(self, mode, load_kg, orientation):
        rig = Rig(valve_mode=mode)
        rig.reset(position_mm=0.0, load_kg=load_kg, orientation=orientation)
        supply = rig.params.supply_pressure_mpa
        pressures = []
        for u in np.r_[_multi_step(2), np.full(200, 255.0), np.full(200, -255.0)]:
            rig.step(float(u))
            pressures.append(rig.state["p1_mpa"])
        assert min(pressures) >= 0.0
        if orientation == "horizontal":
            assert max(pressures) <= supply
        else:
            # A 10 kg load falling onto the air cushion near x = 0 compresses
            # the trapped air above supply for a few ms; the poppet of valve 1
            # then lifts (back flow), which caps the overshoot at a few %.
            assert max(pressures) <= 1.05 * supply
            assert np.mean(np.array(pressures) > supply) < 0.02

    def test_mass_conserved_with_valves_shut_and_no_leak(self):
        # Trapped air (valves shut, no leak): p V^alpha is the polytropic
        # invariant (Richer & Hurmuzlu eq. 12 with no flow), i.e. the gas mass
        # m = p V / (R T) with T = T_s (p/p_0)^((alpha-1)/alpha) is constant.
        params = replace_params(leakage_kg_s_mpa=0.0)
        alpha = params.polytropic_volume
        rig = Rig(params)
        # Vertical 1 kg on too little air: the load sinks and compresses it
        # (staying below supply, so valve 1's poppet does not lift).
        rig.reset(position_mm=150.0, load_kg=1.0, orientation="vertical", p1_mpa=0.45)

        def mass_index():
            s = rig.state
            return s["p1_abs_pa"] ** (1 / alpha) * s["chamber1_volume_m3"]

        m0 = mass_index()
        x0 = rig.state["position_mm"]
        _drive(rig, 0, 200)
        assert rig.state["position_mm"] < x0 - 5.0  # it really moved
        assert rig.state["p1_mpa"] > 0.5
        assert mass_index() == pytest.approx(m0, rel=1e-4)

    def test_leak_decays_exponentially_at_the_stop(self):
        # Rod held at x = 0, valves shut: dp/dt = -alpha_out R T k (p - p_atm) / V0,
        # so the gauge pressure decays as exp(-t / tau) exactly.
        from pneusid.rig.physics import GAS_CONSTANT_J_KG_K

        p = RigParameters()
        rig = Rig(p)
        rig.reset(position_mm=0.0, p1_mpa=0.3)
        _drive(rig, 0, 300)
        tau = p.dead_volume_cm3 * 1e-6 / (
            p.polytropic_outflow * GAS_CONSTANT_J_KG_K * p.supply_temperature_k
            * p.leakage_kg_s_mpa * 1e-6
        )
        assert rig.state["position_mm"] == 0.0
        assert rig.state["p1_mpa"] == pytest.approx(0.3 * math.exp(-3.0 / tau), rel=1e-5)
        assert 10.0 < tau  # "small" leak: seconds at the dead volume, minutes mid-stroke

    def test_vertical_10kg_slower_than_horizontal_10kg(self):
        def time_to(orientation, target_mm=100.0):
            rig = Rig()
            rig.reset(position_mm=0.0, load_kg=10.0, orientation=orientation)
            for k in range(1, 1001):
                if rig.step(255).position_mm >= target_mm:
                    return k * rig.ts_s
            return math.inf

        horizontal, vertical = time_to("horizontal"), time_to("vertical")
        assert vertical > 2 * horizontal
        assert vertical < 10.0  # it still lifts 10 kg (near capacity, slowly)

    def test_averaged_and_switching_agree_on_slow_manoeuvres(self):
        # Equal open/close lags make the valve's mean opening equal to the
        # duty, so the two modes differ only by the pressure ripple inside a
        # carrier period, about 1.5 % in speed. Stated tolerance: 3 mm (1.5 % of
        # the stroke) over 10 s of moderate duties.
        rng = np.random.default_rng(5)
        levels = rng.choice([-200.0, -120.0, 0.0, 90.0, 160.0, 230.0], size=20)
        u = np.repeat(levels, 50)
        paths = {}
        for mode in ("averaged", "switching"):
            rig = Rig(valve_mode=mode)
            rig.reset(position_mm=100.0)
            paths[mode] = np.array([rig.step(float(v)).position_mm for v in u])
        assert np.ptp(paths["averaged"]) > 20.0  # it did move
        assert np.max(np.abs(paths["averaged"] - paths["switching"])) < 3.0


def replace_params(**changes) -> RigParameters:
    import dataclasses

    return dataclasses.replace(RigParameters(), **changes)


# --------------------------------------------------------------- sensors
class TestSensors:
    def test_position_quantised_to_encoder_pitch(self):
        rig = Rig()
        rig.reset(position_mm=0.0)
        pos = np.array([rig.step(180).position_mm for _ in range(80)])
        counts = pos / rig.params.position_resolution_mm
        assert np.allclose(counts, np.round(counts), rtol=0, atol=1e-6)
        assert len(np.unique(pos)) > 50

    def test_pressure_noise_and_daq_resolution(self):
        rig = Rig(replace_params(leakage_kg_s_mpa=0.0), seed=4)
        rig.reset(position_mm=100.0)
        true = rig.state["p1_mpa"]
        read = np.array([rig.step(0).p1_mpa for _ in range(2000)])
        lsb = rig.params.pressure_full_scale_mpa / 2**rig.params.daq_bits
        assert np.array_equal(read / lsb, np.round(read / lsb))
        assert {m.position_mm for m in [rig.step(0)]} == {100.0}
        assert np.std(read) * 1e3 == pytest.approx(rig.params.pressure_noise_kpa, rel=0.1)
        assert np.mean(read) == pytest.approx(true, abs=2e-3)

    def test_seeded_noise(self):
        def readings(seed):
            rig = Rig(seed=seed)
            rig.reset(position_mm=0.0)
            return [rig.step(200) for _ in range(50)]

        a, b, c = readings(1), readings(1), readings(2)
        assert a == b
        assert [m.p1_mpa for m in a] != [m.p1_mpa for m in c]
        assert [m.position_mm for m in a] == [m.position_mm for m in c]


# ------------------------------------------------------------- interface
class TestInterface:
    def test_plant_protocol(self):
        assert isinstance(Rig(), Plant)

    def test_measurement_fields_and_time(self):
        rig = Rig()
        m0 = rig.reset(position_mm=10.0)
        assert (m0.time_s, m0.valve_a_duty, m0.valve_b_duty) == (0.0, 0, 0)
        m = rig.step(-100.4)
        assert (m.valve_a_duty, m.valve_b_duty, m.time_s) == (0, 100, 0.01)
        for _ in range(99):
            m = rig.step(np.float64(30.0))
        assert m.time_s == 1.0 and m.valve_a_duty == 30

    def test_force_eq17(self):
        rig = Rig()
        p = rig.params
        assert rig.force_n(0.0) == pytest.approx(-p.chamber2_pressure_mpa * 1e6 * p.area2_m2)
        f = rig.force_n(np.array([0.0, p.supply_pressure_mpa]))
        assert f.shape == (2,)
        assert f[1] == pytest.approx(p.usable_force_n)
        # The paper's rig: about -600 N empty, about 120 N usable.
        assert -700 < f[0] < -550 and 100 < f[1] < 140

    @pytest.mark.parametrize(
        "bad, err, match",
        [
            (math.nan, ParameterError, r"u_pwm must be a finite number >= -255 and <= 255; got nan"),
            (256.0, ParameterError, r"u_pwm must be a finite number >= -255 and <= 255; got 256.0"),
            (-255.5, ParameterError, r"got -255.5"),
            (math.inf, ParameterError, r"got inf"),
            ("100", ParameterTypeError, r"u_pwm must be a real number; got '100' \(str\)"),
            (None, ParameterTypeError, r"u_pwm must be a real number; got None"),
            (True, ParameterTypeError, r"u_pwm must be a real number; got True"),
        ],
    )
    def test_step_refuses_bad_commands_and_counts_them(self, bad, err, match):
        rig = Rig()
        rig.reset(position_mm=50.0)
        rig.step(100)
        before = rig.state
        with pytest.raises(err, match=match):
            rig.step(bad)
        assert rig.rejected_commands == 1
        assert rig.state == before
        assert rig.step(0).time_s == 0.02  # the refused command used no sample

    def test_step_before_reset(self):
        with pytest.raises(RigParameterError, match="before Rig.reset"):
            Rig().step(0)

    @pytest.mark.parametrize(
        "kwargs, err, match",
        [
            (dict(position_mm=-0.5), ParameterError, r"position_mm \(mm\) must be a finite number >= 0 and <= 200; got -0.5"),
            (dict(position_mm=200.01), ParameterError, r"got 200.01"),
            (dict(position_mm=math.nan), ParameterError, r"position_mm \(mm\) must be a finite number"),
            (dict(load_kg=-1.0), ParameterError, r"load_kg \(kg\) must be a finite number >= 0; got -1.0"),
            (dict(orientation="upside-down"), ParameterError, r"orientation must be one of 'horizontal', 'vertical'; got 'upside-down'"),
            (dict(p1_mpa=0.7), ParameterError, r"p1_mpa \(MPa, gauge\) must be a finite number >= 0 and <= 0.6; got 0.7"),
            (dict(position_mm="5"), ParameterTypeError, r"position_mm \(mm\) must be a real number"),
        ],
    )
    def test_reset_bad_input(self, kwargs, err, match):
        with pytest.raises(err, match=match):
            Rig().reset(**kwargs)

    def test_constructor_bad_input(self):
        with pytest.raises(ParameterError, match=r"valve_mode must be one of 'averaged', 'switching'; got 'pwm'"):
            Rig(valve_mode="pwm")
        with pytest.raises(TypeError, match="params must be a RigParameters"):
            Rig({"bore_mm": 40})
        with pytest.raises(ParameterError, match="seed must be an integer >= 0; got -1"):
            Rig(seed=-1)
        with pytest.raises(TypeError, match="takes from 1 to 2 positional arguments but 3 were given"):
            Rig(RigParameters(), "switching")  # options are keyword-only

    def test_reset_defaults_empty_at_zero_balanced_elsewhere(self):
        rig = Rig()
        m = rig.reset(position_mm=0.0)
        assert rig.state["p1_mpa"] == 0.0
        assert rig.force_n(m.p1_mpa) < -550
        rig.reset(position_mm=50.0, load_kg=5.0, orientation="vertical")
        p = rig.params
        f = rig.force_n(rig.state["p1_mpa"]) - (p.piston_mass_kg + 5.0) * p.gravity_m_s2
        assert f == pytest.approx(0.0, abs=1e-6)


# ----------------------------------------------------------- PWM helpers
def test_pwm_segments_cover_the_sample():
    for t0, frac in [(0.0, 0.5), (0.07, 0.2), (1.23, 1 / 255), (0.5, 254 / 255)]:
        segs = list(_pwm_segments(t0, 0.01, 0.01, frac))
        assert segs[0][0] == pytest.approx(t0) and segs[-1][1] == pytest.approx(t0 + 0.01)
        on = sum(e - s for s, e, o in segs if o)
        assert on == pytest.approx(frac * 0.01, abs=1e-12)
    # A 250 Hz carrier: 2.5 periods per 10 ms sample, on for 30 % of each.
    segs = list(_pwm_segments(0.0, 0.01, 0.004, 0.3))
    assert [o for *_, o in segs] == [True, False, True, False, True, False]
    assert sum(e - s for s, e, o in segs if o) == pytest.approx(3 * 0.0012)


def test_switching_mode_really_switches():
    # At a 50 % duty the switching valve opening swings between nearly shut
    # and nearly open inside each sample (2 ms lag, 10 ms period).
    rig = Rig(valve_mode="switching")
    rig.reset(position_mm=50.0)
    rig.step(127.5)
    opening_end = rig.state["valve_a_opening"]
    assert opening_end < 0.2
    rig_avg = Rig(valve_mode="averaged")
    rig_avg.reset(position_mm=50.0)
    for _ in range(5):
        rig_avg.step(127.5)
    assert rig_avg.state["valve_a_opening"] == pytest.approx(128 / 255, rel=1e-3)


# ------------------------------------------------------------------- run()
class TestRun:
    def test_run_equals_the_daq_loop_through_step(self):
        rng = np.random.default_rng(0)
        u = np.round(rng.uniform(-255, 255, size=300))
        for mode in ("averaged", "switching"):
            log = Rig(valve_mode=mode, seed=9).run(u, kind="validation", run_id="x",
                                                   position_mm=60.0, load_kg=5.0,
                                                   orientation="vertical")
            rig = Rig(valve_mode=mode, seed=9)
            rows = [rig.reset(position_mm=60.0, load_kg=5.0, orientation="vertical")]
            rows += [rig.step(float(v)) for v in u[:-1]]
            assert log.position_mm.tolist() == [m.position_mm for m in rows]
            assert log.p1_mpa.tolist() == [m.p1_mpa for m in rows]
            # Row k holds the duties commanded at k (the reading after them is row k+1).
            assert log.data["valve_a_duty"].tolist()[:-1] == [m.valve_a_duty for m in rows[1:]]
            assert log.data["valve_b_duty"].tolist()[:-1] == [m.valve_b_duty for m in rows[1:]]
            assert np.allclose(log.time_s, np.arange(300) * 0.01, rtol=0, atol=1e-12)

    def test_run_entry_and_format(self):
        from pneusid.logs import REQUIRED_COLUMNS
        from pneusid.rig import SIMULATOR_VERSION

        params = replace_params(bore_mm=41.0)
        log = Rig(params, seed=5, valve_mode="switching").run(
            [255.0] * 20 + [-255.0] * 20, kind="identification", run_id="r1",
            load_kg=1.0, description="demo")
        assert tuple(log.data.columns) == REQUIRED_COLUMNS
        e = log.entry
        assert (e.id, e.file, e.kind, e.ts_s, e.load_kg, e.orientation, e.controller) == (
            "r1", "r1.csv", "identification", 0.01, 1.0, "horizontal", "open-loop")
        prov = e.provenance
        assert (prov.source, prov.simulator_version, prov.seed) == ("simulated", SIMULATOR_VERSION, 5)
        assert prov.parameters_hash == parameters_hash(params) != parameters_hash(RigParameters())
        assert e.description == "demo; valve_mode=switching"
        assert log.is_simulated and log.path.name == "r1.csv"

    def test_run_bad_input(self):
        rig = Rig()
        with pytest.raises(ParameterError, match=r"u_pwm_signal\[2\] must be a PWM command in -255..255; got 300.0"):
            rig.run([0, 10, 300, 0], kind="identification", run_id="a")
        with pytest.raises(ParameterError, match=r"u_pwm_signal must be finite; sample 1 is nan"):
            rig.run([0, math.nan], kind="identification", run_id="a")
        with pytest.raises(ParameterError, match="u_pwm_signal must hold at least 2 samples; got 1"):
            rig.run([0.0], kind="identification", run_id="a")
        with pytest.raises(ParameterError, match=r"kind \(of an open-loop run\) must be one of 'identification', 'validation'; got 'closed-loop'"):
            rig.run([0, 0], kind="closed-loop", run_id="a")
        with pytest.raises(TypeError, match="takes 2 positional arguments"):
            rig.run([0, 0], "identification", "a")  # options are keyword-only


# ------------------------------------------------------- payload friction
class TestPayloadFriction:
    """Version 2: a horizontal payload's weight adds mu m g to the friction levels."""

    def _breakaway_holds(self, params, load_kg, orientation, margin_n):
        """Rod at rest with p1 giving `margin_n` over the expected breakaway; True if it stays."""
        rig = Rig(params)
        rig.reset(position_mm=100.0, load_kg=load_kg, orientation=orientation)
        p = params
        weight = (p.piston_mass_kg + load_kg) * p.gravity_m_s2 if orientation == "vertical" else 0.0
        extra = p.payload_friction_n_per_n * load_kg * p.gravity_m_s2 if orientation == "horizontal" else 0.0
        force = p.chamber2_pressure_mpa * 1e6 * p.area2_m2 + weight + p.static_friction_n + extra + margin_n
        rig.reset(position_mm=100.0, load_kg=load_kg, orientation=orientation,
                  p1_mpa=force / p.area1_m2 * 1e-6)
        return {rig.step(0).position_mm for _ in range(50)} == {100.0}

    @pytest.mark.parametrize("load_kg", [1.0, 10.0])
    def test_breakaway_grows_by_mu_m_g_horizontally(self, load_kg):
        p = replace_params(payload_friction_n_per_n=0.3, leakage_kg_s_mpa=0.0)
        assert self._breakaway_holds(p, load_kg, "horizontal", -1.0)     # just below: sticks
        assert not self._breakaway_holds(p, load_kg, "horizontal", +1.0)  # just above: slips
        # Without the payload friction the same pressure moves the rod.
        assert not self._breakaway_holds(replace_params(leakage_kg_s_mpa=0.0), load_kg, "horizontal",
                                         0.3 * load_kg * p.gravity_m_s2 - 1.0)

    def test_no_effect_without_payload_or_vertically(self):
        u = _multi_step(1)

        def path(params, load_kg, orientation):
            rig = Rig(params, seed=2)
            rig.reset(position_mm=60.0, load_kg=load_kg, orientation=orientation)
            return [rig.step(float(v)) for v in u]

        mu = replace_params(payload_friction_n_per_n=0.5)
        assert path(mu, 0.0, "horizontal") == path(RigParameters(), 0.0, "horizontal")
        assert path(mu, 5.0, "vertical") == path(RigParameters(), 5.0, "vertical")
        slow, free = path(mu, 5.0, "horizontal"), path(RigParameters(), 5.0, "horizontal")
        assert slow != free

    def test_payload_inertia_is_in_the_moving_mass(self):
        # Same friction, same force: 10 kg horizontally accelerates slower than none.
        def first_move_mm(load_kg):
            rig = Rig()
            rig.reset(position_mm=50.0, load_kg=load_kg)
            return [rig.step(255).position_mm for _ in range(8)][-1] - 50.0

        assert 0.0 < first_move_mm(10.0) < 0.8 * first_move_mm(0.0)


# ----------------------------------------------------------------- replay
class TestReplay:
    def test_replay_is_step_without_the_sensors(self):
        rng = np.random.default_rng(1)
        u = np.round(rng.choice([-255.0, -120.0, 0.0, 0.0, 90.0, 255.0], size=40).repeat(10))
        for mode in ("averaged", "switching"):
            rig = Rig(replace_params(payload_friction_n_per_n=0.2), valve_mode=mode, seed=5)
            rig.reset(position_mm=70.0, load_kg=5.0)
            states, duties = [rig.state], []
            for v in u:
                m = rig.step(float(v))
                duties.append((m.valve_a_duty, m.valve_b_duty))
                states.append(rig.state)
            da, db = (np.array(d + (0,)) for d in zip(*duties))
            traj = rig.replay(da, db, position_mm=70.0, load_kg=5.0)
            assert traj.position_mm.tolist() == [s["position_mm"] for s in states]
            assert traj.p1_mpa.tolist() == [s["p1_mpa"] for s in states]
            assert traj.velocity_mm_s.tolist() == [s["velocity_mm_s"] for s in states]
            assert not traj.position_mm.flags.writeable

    def test_replay_leaves_the_episode_alone(self):
        rig, twin = Rig(seed=8), Rig(seed=8)
        rig.reset(position_mm=40.0)
        twin.reset(position_mm=40.0)
        a = [rig.step(150.0) for _ in range(20)]
        rig.replay([255] * 30, [0] * 30, position_mm=100.0, load_kg=10.0, orientation="vertical")
        a += [rig.step(-150.0) for _ in range(20)]
        b = [twin.step(150.0) for _ in range(20)] + [twin.step(-150.0) for _ in range(20)]
        assert a == b
        assert (rig.load_kg, rig.orientation) == (0.0, "horizontal")

    @pytest.mark.parametrize(
        "a, b, match",
        [
            ([0, 10, 0], [0, 5, 0], r"valve_a_duty and valve_b_duty are both open at sample 1 \(10, 5\)"),
            ([0, 256, 0], [0, 0, 0], r"valve_a_duty\[1\] must be an integer duty in 0..255; got 256.0"),
            ([0, 1.5, 0], [0, 0, 0], r"valve_a_duty\[1\] must be an integer duty in 0..255; got 1.5"),
            ([0, 0, 0], [0, 0], r"must have the same length; got 3 and 2"),
            ([0], [0], r"valve_a_duty must hold at least 2 samples; got 1"),
        ],
    )
    def test_bad_duties(self, a, b, match):
        with pytest.raises(ParameterError, match=match):
            Rig().replay(a, b, position_mm=10.0)
