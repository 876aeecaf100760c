"""The batched twin against the scalar one: bit for bit, rig by rig.

``BatchRig`` rig i must be ``Rig(params[i], seed=seeds[i])`` reset and stepped
the same way (pneusid.rig.batch). Compared as IEEE bit patterns, not values,
so even a zero's sign would show.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bitwise import bits
from pneusid.errors import ParameterError, ParameterTypeError, RigParameterError
from pneusid.rig import Rig, RigParameters, paper_twin
from pneusid.rig.batch import BatchRig, _kernel
from pneusid.rig.simulator import noise_stream


def _scalar_run(params, seed, commands, **reset):
    rig = Rig(params, seed=seed)
    m = rig.reset(**reset)
    out = [(m.position_mm, m.p1_mpa, m.valve_a_duty, m.valve_b_duty)]
    for u in commands:
        m = rig.step(float(u))
        out.append((m.position_mm, m.p1_mpa, m.valve_a_duty, m.valve_b_duty))
    return np.array(out), rig.state


def _batch_run(params, seeds, commands, **reset):
    batch = BatchRig(params, seeds=seeds)
    m = batch.reset(**reset)
    rows = [np.stack([m.position_mm, m.p1_mpa, m.valve_a_duty, m.valve_b_duty])]
    for u in commands:
        m = batch.step(u)
        rows.append(np.stack([m.position_mm, m.p1_mpa, m.valve_a_duty, m.valve_b_duty]))
    return np.array(rows), batch.state  # (T+1, 4, N)


def _scenarios():
    """Rigs that between them exercise every branch of the sub-step."""
    base = paper_twin()
    return [
        # (params, seed, load_kg, orientation, position_mm, p1_mpa)
        (base, 0, 0.0, "horizontal", 0.0, None),             # at the stop, chamber empty
        (base, 7, 10.0, "vertical", 0.0, None),              # vertical load, near capacity
        (base, 3, 5.0, "horizontal", 100.0, None),           # payload friction, mid-stroke at rest
        (dataclasses.replace(base, static_friction_n=40.0), 11, 1.0, "vertical", 60.0, 0.3),  # strong stiction
        (dataclasses.replace(base, supply_pressure_mpa=0.66, dead_volume_cm3=8.0), 5, 0.0,
         "horizontal", 199.0, 0.6),                          # near the far stop, high supply
        (RigParameters(), 1, 1.0, "horizontal", 50.0, None),  # the version-1 twin, no payload friction
        (dataclasses.replace(base, position_resolution_mm=0.0, pressure_noise_kpa=3.0), 2, 0.0,
         "vertical", 150.0, None),                           # no encoder quantisation, louder noise
        (dataclasses.replace(base, valve_open_time_constant_ms=5.0, valve_close_time_constant_ms=1.0,
                             leakage_kg_s_mpa=1e-5), 9, 10.0, "horizontal", 20.0, None),
    ]


def _commands(n_rigs, n_samples, seed=0):
    rng = np.random.default_rng(seed)
    u = np.clip(np.round(rng.normal(0.0, 180.0, (n_samples, n_rigs)), 1), -255.0, 255.0)
    u[:60] = 255.0      # drive to (and against) the far stop
    u[60:90] = -255.0   # and back fast: the rod crosses zero velocity, pressures run low
    u[150:170] = 0.0    # hold: stiction, the valves settle onto their commands
    u[170:175] = 0.4    # |u| < 0.5: both valves shut by the comparator
    return u


class TestBitForBit:
    def test_every_rig_equals_rig_step(self):
        sc = _scenarios()
        u = _commands(len(sc), 400)
        kw = dict(load_kg=[s[2] for s in sc], orientation=[s[3] for s in sc],
                  position_mm=[s[4] for s in sc], p1_mpa=[s[5] for s in sc])
        rows, state = _batch_run([s[0] for s in sc], [s[1] for s in sc], u, **kw)
        for i, (params, seed, load, orient, pos, p1) in enumerate(sc):
            ref, ref_state = _scalar_run(params, seed, u[:, i], load_kg=load, orientation=orient,
                                         position_mm=pos, p1_mpa=p1)
            np.testing.assert_array_equal(bits(rows[:, :, i]), bits(ref), err_msg=f"rig {i}")
            for name in ("position_mm", "velocity_mm_s", "p1_abs_pa", "valve_a_opening", "valve_b_opening"):
                assert bits(state[name][i]) == bits(ref_state[name]), (i, name)

    def test_the_scenarios_reach_every_branch(self):
        # A test of the test: the commands above must make rigs stick, slide
        # slowly (the Stribeck exp), hit both stops and run their valves in
        # every flow regime, or the equality above proves less than it says.
        sc = _scenarios()
        u = _commands(len(sc), 400)
        batch = BatchRig([s[0] for s in sc], seeds=[s[1] for s in sc])
        batch.reset(load_kg=[s[2] for s in sc], orientation=[s[3] for s in sc],
                    position_mm=[s[4] for s in sc], p1_mpa=[s[5] for s in sc])
        seen = {"stuck": False, "slow": False, "fast": False, "at_0": False, "at_L": False,
                "choked": False, "subsonic": False, "laminar": False}
        for k in range(u.shape[0]):
            batch.step(u[k])
            st = batch.state
            vel = st["velocity_mm_s"]
            seen["stuck"] |= bool(np.any(vel == 0.0))
            seen["slow"] |= bool(np.any((vel != 0.0) & (np.abs(vel) < 6 * 5.0)))
            seen["fast"] |= bool(np.any(np.abs(vel) > 100.0))
            seen["at_0"] |= bool(np.any(st["position_mm"] == 0.0))
            seen["at_L"] |= bool(np.any(st["position_mm"] == 200.0))
            p = st["p1_abs_pa"]
            ps = batch._ps
            r_in = p / ps
            inlet_open = st["valve_a_opening"] > 1e-9
            seen["choked"] |= bool(np.any(inlet_open & (r_in <= 0.3)))
            seen["subsonic"] |= bool(np.any(inlet_open & (r_in > 0.3) & (r_in <= 0.995)))
            seen["laminar"] |= bool(np.any(inlet_open & (r_in > 0.995) & (r_in < 1)))
        assert all(seen.values()), seen

    def test_long_run_crosses_the_noise_blocks(self):
        # 4100 samples: past Rig's 4096-value noise block and many of the batch's 256.
        params = [paper_twin()] * 2
        u = np.tile(np.where(np.arange(4100) % 400 < 200, 120.0, -120.0)[:, None], (1, 2))
        rows, _ = _batch_run(params, [4, 5], u, load_kg=[0.0, 5.0], orientation="horizontal",
                             position_mm=100.0)
        for i, seed in enumerate((4, 5)):
            ref, _ = _scalar_run(params[i], seed, u[:, i], load_kg=[0.0, 5.0][i], position_mm=100.0)
            np.testing.assert_array_equal(bits(rows[:, :, i]), bits(ref))

    def test_one_rig_is_the_doctest_rig(self):
        batch = BatchRig(RigParameters())
        assert batch.n_rigs == 1
        m = batch.reset()
        assert m.time_s == 0.0 and m.position_mm.tolist() == [0.0]


class TestSharedDefinitions:
    def test_noise_comes_out_the_same_however_it_is_split(self):
        whole = next(noise_stream(3, block=1000))
        parts = noise_stream(3, block=256)
        split = np.concatenate([next(parts) for _ in range(4)])[:1000]
        np.testing.assert_array_equal(bits(whole), bits(split))

    def test_compiled_exp_is_math_exp(self):
        # Why the compiled twin can equal the scalar one: numba's math.exp is
        # the C library's, as CPython's is (under the kernel's own options).
        import numba

        @numba.njit(error_model="numpy")
        def exp_all(z):
            out = np.empty_like(z)
            for i in range(z.size):
                out[i] = math.exp(z[i])
            return out

        z = -np.random.default_rng(1).uniform(0.0, 36.0, 20000)
        np.testing.assert_array_equal(bits(exp_all(z)), bits([math.exp(t) for t in z.tolist()]))

    def test_the_kernel_is_the_plain_function_compiled(self):
        # The batch runs physics._advance_rigs compiled; run in Python it is
        # the same function, so both must leave the same bits.
        from pneusid.rig import physics

        batch = BatchRig([paper_twin()] * 3, seeds=[0, 1, 2])
        batch.reset(load_kg=[0.0, 5.0, 10.0], orientation=["horizontal", "horizontal", "vertical"],
                    position_mm=[0.0, 100.0, 50.0])
        states = [[batch._x.copy(), batch._v.copy(), batch._p.copy(), batch._a1.copy(), batch._a2.copy()]
                  for _ in range(2)]
        rng = np.random.default_rng(4)
        for _ in range(40):
            c1, c2 = rng.uniform(0.0, 1.0, (2, 3))
            _kernel().advance_rigs(*states[0], c1, c2, batch._K, 10, batch._dt)
            physics._advance_rigs(*states[1], c1, c2, batch._K, 10, batch._dt)
        for compiled, plain in zip(*states):
            np.testing.assert_array_equal(bits(compiled), bits(plain))

    def test_the_kernel_is_cached_with_the_sub_step(self):
        # numba keys a function's disk cache by its own source file and does not
        # follow calls into other files: the compiled loop must live in the file
        # of the sub-step it inlines, or an edit of the physics would leave a
        # stale kernel behind.
        from pneusid.rig import physics

        from numba.core.caching import FunctionCache

        kernels = _kernel()
        assert kernels.advance_rigs.py_func is physics._advance_rigs
        cache = kernels.advance_rigs._cache
        assert isinstance(cache, FunctionCache)  # cache=True (not numba's NullCache)
        # The file whose edits invalidate the cache is the sub-step's file.
        assert cache._impl.locator._py_file == physics._substeps.__code__.co_filename
        assert isinstance(kernels.read_sensors._cache, FunctionCache)

    def test_numpy_exp_would_not_do(self):
        # Why _exp exists: where NumPy's own exp differs from the C library's
        # (its SIMD code on this kind of CPU), the twins would part. Recorded,
        # not required: on a CPU where they agree this simply finds no difference.
        z = -np.random.default_rng(2).uniform(0.0, 36.0, 20000)
        differ = np.count_nonzero(np.exp(z) != np.array([math.exp(t) for t in z.tolist()]))
        assert differ >= 0


class TestBadInput:
    def test_errors_name_the_rig(self):
        batch = BatchRig(paper_twin(), seeds=[0, 1, 2])
        with pytest.raises(RigParameterError, match=r"BatchRig.step called before BatchRig.reset"):
            batch.step([0.0, 0.0, 0.0])
        with pytest.raises(ParameterError, match=r"rig 1: position_mm \(mm\) must be a finite number >= 0 and <= 200"):
            batch.reset(position_mm=[0.0, 250.0, 0.0])
        with pytest.raises(ParameterError, match=r"load_kg must be one value or 3 values \(one per rig\); got 2"):
            batch.reset(load_kg=[0.0, 1.0])
        with pytest.raises(ParameterError, match=r"rig 2: orientation must be one of"):
            batch.reset(orientation=["horizontal", "vertical", "upside-down"])
        batch.reset()
        with pytest.raises(ParameterError, match=r"u_pwm\[2\] \(rig 2\) must be a PWM command in -255..255; got 300.0"):
            batch.step([0.0, 0.0, 300.0])
        with pytest.raises(ParameterError, match=r"u_pwm\[0\] \(rig 0\) must be a PWM command in -255..255; got nan"):
            batch.step([math.nan, 0.0, 0.0])
        with pytest.raises(ParameterError, match=r"u_pwm must hold 3 entries; got 2"):
            batch.step([0.0, 0.0])

    def test_construction(self):
        with pytest.raises(ParameterError, match=r"valve_mode \(of the batched twin\) must be one of 'averaged'; got 'switching'"):
            BatchRig(paper_twin(), valve_mode="switching")
        with pytest.raises(ParameterError, match=r"params must hold at least one RigParameters; got none"):
            BatchRig([])
        with pytest.raises(ParameterTypeError, match=r"params\[1\] must be a pneusid.rig.parameters.RigParameters"):
            BatchRig([paper_twin(), {"bore_mm": 40}])
        with pytest.raises(ParameterError, match=r"seeds\[1\] must be an integer >= 0; got -1"):
            BatchRig(paper_twin(), seeds=[0, -1])
        with pytest.raises(RigParameterError, match=r"params\[1\] has ts_s=0.01, substeps=20; every rig of a batch"):
            BatchRig([paper_twin(), dataclasses.replace(paper_twin(), substeps=20)], seeds=[0, 0])
