"""Faults the controllers survive, on the shipped twin, in Python and in the compiled C header.

Each fault of :mod:`pneusid.faults` (a 2 s NaN outage, a sensor stuck for 2 s -- at the
setpoint and while the command is at +255 --, a sustained +500 mm offset) and setpoints
beyond the stroke (300 mm, -100 mm), on the plain PFC-O and the offset-free PFC-O of the
paper's model, run by the Python runtime and by the C header (gcc via ctypes). What must
hold in every run: |u| <= 255, the rod never reaches an end stop (it stays within 1 mm to
199 mm), and within 2 s of the fault clearing the rod is back within 1 mm of the setpoint
(and still is at the end of the run).
"""

import warnings

import numpy as np
import pytest

from pneusid.cbuild import CompilerNotFoundError
from pneusid.ccheck import CompiledController
from pneusid.codegen import c_header
from pneusid.controllers import setpoint_range_mm
from pneusid.errors import SensorFaultWarning
from pneusid.faults import SensorFault
from pneusid.gains import design_gains
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.observer import PAPER_OBSERVER_POLES
from pneusid.rig import Rig, paper_twin
from pneusid.simulate import closed_loop, single_step

#: (name, fault kind or None, fault start s, initial position mm, setpoint mm, run length s)
SCENARIOS = {
    "nan outage 2 s": ("nan", 3.0, 50.0, 100.0, 8.0),
    "stuck 2 s at the setpoint": ("stuck", 3.0, 50.0, 100.0, 8.0),
    "stuck 2 s while u = +255": ("stuck", 0.05, 100.0, 150.0, 6.0),
    "offset +500 mm 2 s": ("offset", 3.0, 50.0, 100.0, 8.0),
    "setpoint 300 mm": (None, 0.0, 100.0, 300.0, 8.0),
    "setpoint -100 mm": (None, 0.0, 100.0, -100.0, 8.0),
}
CASES = [(0.0, "horizontal"), (10.0, "vertical")]
FAULT_S = 2.0


@pytest.fixture(scope="module")
def gains():
    common = dict(lam=0.95, n1=2, observer_poles=PAPER_OBSERVER_POLES)
    return {"pfc-o": design_gains(PAPER_EQ1, **common),
            "offset-free": design_gains(PAPER_EQ1, disturbance_observer=True, **common)}


@pytest.fixture(scope="module")
def compiled(gains, tmp_path_factory):
    out = {}
    for name, g in gains.items():
        prefix = name.replace("-", "_")
        try:
            out[name] = lambda g=g, prefix=prefix, folder=tmp_path_factory.mktemp(prefix): CompiledController(
                c_header(g, prefix=prefix), prefix=prefix, design=g.design, folder=folder)
            out[name]().reset()  # compile now: skip the module's C runs without a compiler
        except CompilerNotFoundError as exc:
            pytest.skip(str(exc))
    return out


def _run(controller, scenario, load_kg, orientation, *, healthy=False):
    """The scenario on the twin: times, the rod's true position (every sample and the one
    after the last command), the commands, the readings. `healthy`: the same run with no
    fault and the setpoint as clamped, the reference of what the controller does unharmed."""
    kind, start, y0, r_mm, duration = SCENARIOS[scenario]
    if healthy:
        kind, r_mm = None, _target(r_mm)
    rig = Rig(paper_twin(), seed=1)
    # a run without a sensor fault has its window after the run
    plant = SensorFault(rig, kind or "nan", start_s=start if kind else duration + 1.0, duration_s=FAULT_S)
    r = single_step(r_mm - y0, duration_s=duration, initial_mm=y0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SensorFaultWarning)
        log = closed_loop(controller, plant, r, initial_position_mm=y0, load_kg=load_kg,
                          orientation=orientation, reset_at_reading=True)
    t = log.data["time_s"].to_numpy()
    return t, np.array(plant.true_position_mm), log.data["u_pwm"].to_numpy(), log.data["position_mm"].to_numpy()


def _target(r_mm):
    return float(np.clip(r_mm, *setpoint_range_mm()))


def _assert_survived(scenario, t, y, u, reference):
    """|u| <= 255, no end stop, and within 2 s of the fault clearing back within 1 mm of the
    setpoint -- of the band the same controller keeps without the fault (`reference`, the
    healthy run): plain PFC-O rests off the setpoint by its steady-state error, and at 10 kg
    vertical both laws hunt around it by stick-slip; a fault must leave no more than 1 mm
    on top of that."""
    kind, start, _, r_mm, _ = SCENARIOS[scenario]
    target = _target(r_mm)
    t_ref, y_ref, *_ = reference
    settled = np.abs(y_ref[:t_ref.size][t_ref >= t_ref[-1] - 2.0] - target)  # the healthy run's last 2 s
    assert np.all(np.abs(u) <= 255.0)
    assert 1.0 < y.min() and y.max() < 199.0, f"an end stop reached: {y.min():.2f} .. {y.max():.2f} mm"
    clear = start + FAULT_S if kind else 4.0  # a setpoint: 4 s to get there, then 2 s
    back = (t >= clear) & (t <= clear + 2.0)
    closest = np.abs(y[:t.size][back] - target).min()
    assert closest <= 1.0 + settled.min(), (
        f"not back within 1 mm (+ {settled.min():.2f} mm of its own) of {target:g} mm by {clear + 2:.2f} s: "
        f"{closest:.2f} mm")
    assert abs(y[-1] - target) <= 1.0 + settled.max()


@pytest.mark.parametrize("load_kg, orientation", CASES)
@pytest.mark.parametrize("scenario", list(SCENARIOS))
@pytest.mark.parametrize("law", ["pfc-o", "offset-free"])
def test_python_controller_survives(gains, law, scenario, load_kg, orientation):
    c = gains[law].controller()
    t, y, u, _ = _run(c, scenario, load_kg, orientation)
    _assert_survived(scenario, t, y, u, _run(gains[law].controller(), scenario, load_kg, orientation, healthy=True))
    kind = SCENARIOS[scenario][0]
    if kind is None:
        assert c.n_faults == 0 and c.n_setpoint_clamps > 0
    elif scenario != "stuck 2 s at the setpoint":  # at rest the command is small: nothing to detect
        assert c.n_faults > 0


@pytest.mark.parametrize("load_kg, orientation", CASES)
@pytest.mark.parametrize("scenario", list(SCENARIOS))
@pytest.mark.parametrize("law", ["pfc-o", "offset-free"])
def test_compiled_controller_survives_and_is_python_bit_for_bit(gains, compiled, law, scenario, load_kg,
                                                                orientation):
    c = compiled[law]()
    t, y, u, _ = _run(c, scenario, load_kg, orientation)
    _assert_survived(scenario, t, y, u, _run(compiled[law](), scenario, load_kg, orientation, healthy=True))
    _, y_py, u_py, _ = _run(gains[law].controller(), scenario, load_kg, orientation)
    np.testing.assert_array_equal(u, u_py)
    np.testing.assert_array_equal(y, y_py)


def test_the_scenarios_are_what_they_say(gains):
    # the stuck sensor of "while u = +255" begins while the command is at +255, and the
    # faults are detected as what they are
    c = gains["offset-free"].controller()
    t, _, u, y_read = _run(c, "stuck 2 s while u = +255", 0.0, "horizontal")
    assert u[t.searchsorted(0.05)] == 255.0
    assert any("frozen" in reason for _, reason in c.faults)
    c = gains["offset-free"].controller()
    _run(c, "offset +500 mm 2 s", 0.0, "horizontal")
    reasons = [reason for _, reason in c.faults]
    assert len(reasons) == 200 and all("outside the stroke" in w for w in reasons)  # never good
    c = gains["offset-free"].controller()
    _run(c, "nan outage 2 s", 10.0, "vertical")
    assert len(c.faults) == 200


@pytest.mark.parametrize("law", ["pfc-o", "offset-free"])
def test_a_healthy_run_has_no_fault(gains, law):
    # the fault rules do not fire on the twin's own motion: the 8 load cases, a 100 mm step
    from pneusid.loadcases import LOAD_CASES

    for case in LOAD_CASES:
        c = gains[law].controller()
        with warnings.catch_warnings():
            warnings.simplefilter("error", SensorFaultWarning)
            closed_loop(c, Rig(paper_twin(), seed=3), single_step(100.0, duration_s=5.0), load_kg=case.load_kg,
                        orientation=case.orientation, reset_at_reading=True)
        assert c.n_faults == 0 and c.n_setpoint_clamps == 0, case.label()


@pytest.mark.parametrize("law", ["pfc-o", "offset-free"])
def test_the_batch_kernel_follows_the_runtime_through_every_fault(gains, law):
    # the readings of every scenario, replayed through the batched law of pneusid.montecarlo
    # (the scenarios of one setpoint as the columns of one batch) and compared with the
    # runtime's commands on them: bit for bit (stroke, frozen reading, restart, clamp)
    from pneusid.montecarlo import _law_arrays, _law_step

    groups = {}
    for scenario, (_, _, y0, r_mm, _) in SCENARIOS.items():
        t, _, u, y_read = _run(gains[law].controller(), scenario, 0.0, "horizontal")
        groups.setdefault((y0, r_mm), []).append((y_read, u))
    checked = 0
    for (y0, r_mm), runs in groups.items():
        m, n = len(runs), min(len(y) for y, _ in runs)
        ctrls = [gains[law].controller() for _ in runs]
        for c in ctrls:
            c.reset(position_mm=y0)  # as closed_loop(reset_at_reading=True) does
        L = _law_arrays(ctrls)
        st = {"x": np.array([c.state for c in ctrls]).T, "y_good": np.full(m, y0), "has_good": np.ones(m, dtype=bool),
              "since_good": np.ones(m, dtype=np.int64), "n_faults": np.zeros(m, dtype=np.int64),
              "frozen": np.zeros(m, dtype=bool), "frozen_ref": np.full(m, np.nan),
              "frozen_count": np.zeros(m, dtype=np.int64)}
        with np.errstate(invalid="ignore", over="ignore"):
            for k in range(n):
                u = _law_step(L, st, np.array([y[k] for y, _ in runs]), r_mm)
                np.testing.assert_array_equal(u, [u_run[k] for _, u_run in runs], err_msg=f"sample {k}")
        checked += int(st["n_faults"].sum())
    assert checked > 500  # the replays went through the faults
