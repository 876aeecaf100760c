"""Margins and Ms (pneusid.robustness) against exact solutions, python-control, and simulation."""

import math
from pathlib import Path

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

from pneusid.errors import DesignError, ParameterError

from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import PfcDesign, design_pfc
from pneusid.robustness import loop_transfer, margins, sensitivity_peak


def _first_order_design(a, b, k, ts=0.01):
    """State feedback u = -k x on x(k+1) = a x + b u: L(z) = k b / (z - a)."""
    A, B, C = np.array([[a]]), np.array([b]), np.array([1.0])
    p = a - b * k
    return PfcDesign(A=A, B=B, C=C, lam=abs(p), n1=1, n2=None, K=np.array([k]), beta=1.0, h_n1=b,
                     closed_loop_poles=np.array([p]), dominant_pole=p, ts_s=ts)


@pytest.mark.parametrize("a, b, k", [(0.9, 0.5, 0.6), (0.5, 1.0, 0.8), (0.99, 0.2, 2.0)])
def test_first_order_state_feedback_exact(a, b, k):
    ts = 0.01
    m = margins(_first_order_design(a, b, k, ts))
    kb = k * b
    # L(-1) = kb / (-1 - a) < 0: the -180 deg crossing is at Nyquist, GM = (1 + a) / (k b)
    # (python-control 0.10.2 itself misses this crossing: pneusid adds the ends of the circle)
    assert m.gain_margin == pytest.approx((1 + a) / kb, rel=1e-9)
    assert m.phase_crossover_rad_s == pytest.approx(math.pi / ts, rel=1e-9)
    # |e^{jw} - a| = k b  ->  cos w = (1 + a^2 - (k b)^2) / (2 a); PM = 180 deg - arg(e^{jw} - a)
    w = math.acos((1 + a * a - kb * kb) / (2 * a))
    pm = 180.0 - math.degrees(np.angle(np.exp(1j * w) - a))
    assert m.gain_crossover_rad_s == pytest.approx(w / ts, rel=1e-7)
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-7)
    assert m.delay_margin_samples == pytest.approx(math.radians(pm) / w, rel=1e-7)
    # S = (z - a) / (z - p), |S| monotone in cos w: the peak is at w = 0 or at Nyquist
    p = a - kb
    assert m.ms == pytest.approx(max(abs(1 - a) / abs(1 - p), (1 + a) / (1 + p)), rel=1e-9)


def test_pfc_o_compensator_against_the_hand_formula():
    # first order, observer gain l: F(z) = k l / (z - (a - b k - l)), G = b / (z - a)
    a, b, k, l = 0.95, 0.4, 1.1, 0.7
    d = _first_order_design(a, b, k)
    obs = design_observer(d.A, d.C, [a - l])
    assert obs.Kob[0] == pytest.approx(l)
    L = loop_transfer(d, obs)
    z = np.exp(1j * np.linspace(0.01, np.pi, 50))
    hand = k * l / (z - (a - b * k - l)) * b / (z - a)
    np.testing.assert_allclose(np.squeeze(L(z)), hand, rtol=1e-10)
    ms, _ = sensitivity_peak(d.A, d.B, d.C, d.K, obs.Kob, ts_s=d.ts_s)
    dense = np.exp(1j * np.linspace(1e-5, np.pi, 400001))
    brute = np.max(1 / np.abs(1 + k * l / (dense - (a - b * k - l)) * b / (dense - a)))
    assert ms[0] == pytest.approx(brute, rel=1e-8)


@pytest.mark.parametrize("with_observer", [True, False])
def test_ms_is_one_over_python_controls_stability_margin_on_eq1(with_observer):
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    obs = design_observer(d.A, d.C, PAPER_OBSERVER_POLES) if with_observer else None
    m = margins(d, obs)
    _, _, sm, *_ = control.stability_margins(loop_transfer(d, obs))
    assert m.ms == pytest.approx(1 / sm, rel=1e-7)
    assert m.stable


def test_sensitivity_peak_is_vectorised_over_designs():
    designs = [design_pfc(PAPER_EQ1, lam=lam, n1=n1) for lam, n1 in ((0.95, 2), (0.9, 3), (0.8, 5))]
    obs = design_observer(designs[0].A, designs[0].C, PAPER_OBSERVER_POLES)
    K = np.vstack([d.K for d in designs])
    ms, _ = sensitivity_peak(designs[0].A, designs[0].B, designs[0].C, K, obs.Kob, ts_s=0.01)
    one_by_one = [margins(d, obs).ms for d in designs]
    np.testing.assert_allclose(ms, one_by_one, rtol=1e-12)


def _closed_loop_radius_with_delay(d, obs, samples):
    L = loop_transfer(d, obs)
    if samples:
        L = L * control.tf([1], [1] + [0] * samples, d.ts_s)
    return max(abs(control.feedback(L, 1).poles()))


def test_delay_margin_against_simulated_delays():
    # the delay margin says how many samples of input delay the loop survives: check by
    # closing the loop with z^-d for the integers around it (eq. (1), the paper's design)
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    obs = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    for o in (obs, None):
        dm = margins(d, o).delay_margin_samples
        assert 1 < dm < 30
        assert _closed_loop_radius_with_delay(d, o, math.floor(dm)) < 1.0
        assert _closed_loop_radius_with_delay(d, o, math.ceil(dm)) > 1.0


def test_margins_travel_in_the_gains_file(tmp_path):
    from pneusid.gains import build_gains, read_gains, write_gains

    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    obs = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    g = read_gains(write_gains(tmp_path / "g.json", build_gains(d, obs)))
    assert g.robustness["pfc-o"].as_dict() == margins(d, obs).as_dict()
    assert g.robustness["state-feedback"].as_dict() == margins(d).as_dict()


@pytest.mark.parametrize("lam, n1", [(0.95, 2), (0.5, 3), (0.2, 10)])
def test_delay_margin_against_python_controls_crossings(lam, n1):
    # pneusid.robustness.delay_margin finds the gain crossovers on the frequency response;
    # python-control finds them as roots on the unit circle: the same margins
    d = design_pfc(PAPER_EQ1, lam=lam, n1=n1)
    obs = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    for o in (obs, None):
        _, pm, _, _, wc, _ = control.stability_margins(loop_transfer(d, o), returnall=True)
        ref = min(np.deg2rad(np.mod(pm, 360.0)) / (wc * d.ts_s))
        assert margins(d, o).delay_margin_samples == pytest.approx(ref, rel=1e-7)


# ---------------------------------------------------------------- the definition
# The gain margin is the factor k by which the loop gain can be scaled before the discrete
# closed loop first loses stability; the delay margin, the extra input delay that does it.
# The oracle below finds both from closed-loop eigenvalues alone, on a loop assembled here
# with python-control from the law's matrices (not pneusid's loop state space).

def _oracle_loop(d, obs):
    from pneusid import law

    if obs is None:
        return control.ss(d.A, np.reshape(d.B, (-1, 1)), np.reshape(d.K, (1, -1)), 0.0, d.ts_s)
    m = law.matrices(d, obs)
    plant = control.ss(d.A, np.reshape(d.B, (-1, 1)), np.reshape(d.C, (1, -1)), 0.0, d.ts_s)
    comp = control.ss(m.A - np.outer(m.B, m.K) - np.outer(m.Kob, m.C), m.Kob[:, None], m.K[None, :], 0.0, d.ts_s)
    return control.series(plant, comp)


def _radius(L, k):
    """Largest closed-loop pole modulus of the loop L (a python-control state space) with
    the gain scaled by k, negative feedback: eig(A - k B C) (L has no feedthrough)."""
    return max(abs(np.linalg.eigvals(L.A - k * L.B @ L.C)))


def _first_unstable_gain(L, *, up: bool, step=1.003, limit=(1e-3, 1e3)):
    """Walk k from 1 by `step` (0.3 %) up or down until the closed loop is unstable, then
    bisect; None when it stays stable to the limit."""
    f = step if up else 1 / step
    k_ok, k = 1.0, f
    while limit[0] < k < limit[1]:
        if _radius(L, k) >= 1.0 + 1e-10:
            for _ in range(30):
                mid = math.sqrt(k_ok * k)
                k_ok, k = (mid, k) if _radius(L, mid) < 1.0 + 1e-10 else (k_ok, mid)
            return k
        k_ok, k = k, k * f
    return None


def _assert_margins_are_the_definition(d, obs):
    m = margins(d, obs)
    assert m.stable
    L = _oracle_loop(d, obs)
    up = _first_unstable_gain(L, up=True)
    if up is None:
        assert m.gain_margin > 1e3 * 0.99
    else:
        assert m.gain_margin == pytest.approx(up, rel=0.01)
    down = _first_unstable_gain(L, up=False)
    if down is None:
        assert m.gain_margin_lower < 1e-3 * 1.01
    else:
        assert m.gain_margin_lower == pytest.approx(down, rel=0.01)
    # the phase margin: at every listed gain crossover |L| = 1 and PM = 180° - |arg L|, in [0, 180]
    for w, pm in m.gain_crossovers:
        v = complex(np.squeeze(L(np.exp(1j * w * d.ts_s))))
        assert abs(v) == pytest.approx(1.0, rel=1e-6)
        assert pm == pytest.approx(180.0 - abs(math.degrees(np.angle(v))), abs=1e-6)
    assert 0.0 <= m.phase_margin_deg <= 180.0 or m.phase_margin_deg == math.inf
    # the delay margin: the closed loop has a pole on the unit circle at the delays
    # (lag + 2 pi j) / theta of each gain crossover (lag: the clockwise angle from L to -1);
    # the margin is the first of them. Whole samples of delay below it keep the loop
    # stable (eigenvalues); the first whole sample above it is unstable, unless the next
    # of those delays (a second crossover turning the poles back in) comes before it
    # (a loop can regain stability at a longer delay)
    crossing_delays = sorted(
        (np.mod(np.angle(complex(np.squeeze(L(np.exp(1j * w * d.ts_s))))) - np.pi, 2 * np.pi) + 2 * np.pi * j)
        / (w * d.ts_s) for w, _ in m.gain_crossovers for j in range(3))
    dm = m.delay_margin_samples
    if not crossing_delays:
        assert dm == math.inf
        return m
    if abs(complex(np.squeeze(L(-1.0)))) < 1.0:
        assert dm == pytest.approx(crossing_delays[0], rel=1e-6)
    else:  # |L| >= 1 at Nyquist: a whole-sample delay may come first
        assert dm <= crossing_delays[0] * (1 + 1e-6)
        crossing_delays = sorted(crossing_delays + [dm])
    for delay in range(0, int(min(math.ceil(dm), 40)) + 1):
        if abs(delay - dm) < 0.01 or (delay > dm and delay >= crossing_delays[1] - 0.01):
            continue
        Ld = control.series(control.ss(control.tf([1], [1] + [0] * delay, d.ts_s)), L) if delay else L
        assert (_radius(Ld, 1.0) < 1.0) == (delay < dm), (delay, dm)
    return m


def _random_design(draw, kind: str, integrator: bool):
    from pneusid.observer import design_disturbance_observer

    n = draw(st.integers(2, 3))
    poles = [draw(st.floats(0.2, 0.97)) for _ in range(n - integrator)] + [1.0] * integrator
    zeros = [draw(st.floats(-0.9, 0.9)) for _ in range(draw(st.integers(0, n - 1)))]
    gain = draw(st.floats(0.05, 2.0))
    G = control.tf(gain * np.poly(zeros) if zeros else [gain], np.poly(poles), 0.01)
    d = design_pfc(G, lam=draw(st.floats(0.6, 0.97)), n1=draw(st.integers(1, 8)))
    obs_poles = sorted((draw(st.floats(0.0, 0.8)) for _ in range(n)), reverse=True)
    obs_poles = [p - 0.01 * i for i, p in enumerate(obs_poles)]  # distinct poles for placement
    if kind == "pfc":
        return d, None
    if kind == "pfc-o":
        return d, design_observer(d.A, d.C, obs_poles)
    return d, design_disturbance_observer(d.A, d.B, d.C, obs_poles, draw(st.floats(0.5, 0.97)))


@settings(max_examples=60, deadline=None, derandomize=True, phases=[Phase.explicit, Phase.generate], suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data(), kind=st.sampled_from(["pfc", "pfc-o", "offset-free"]), integrator=st.booleans())
def test_margins_are_the_gain_and_delay_at_which_the_closed_loop_goes_unstable(data, kind, integrator):
    try:
        d, obs = _random_design(data.draw, kind, integrator)
    except (ParameterError, DesignError):  # no authority at n1, or a placement that cannot be met
        assume(False)
    m = margins(d, obs)
    assume(m.stable)
    _assert_margins_are_the_definition(d, obs)


def _integrating_offset_free():
    """A double integrator in the loop: an integrating plant and the disturbance estimate."""
    from pneusid.observer import design_disturbance_observer

    G = control.tf([0.02, 0.015], np.poly([1.0, 0.6]), 0.01)
    d = design_pfc(G, lam=0.95, n1=3)
    return d, design_disturbance_observer(d.A, d.B, d.C, [0.3, 0.2], 0.95)


def test_two_integrators_have_no_crossing_at_zero_frequency():
    # python-control takes the phase of L tending to -180° as ω -> 0 for a crossing, and
    # reports a gain margin below 1 there; the closed loop stays stable far below it
    d, obs = _integrating_offset_free()
    m = _assert_margins_are_the_definition(d, obs)
    assert m.gain_margin > 1 and m.gain_margin_lower == 0.0
    assert all(w > 0 for w, _ in m.phase_crossovers)
    gm_pc, *_ = control.stability_margins(loop_transfer(d, obs))
    assert _radius(_oracle_loop(d, obs), 0.5 * min(gm_pc, 1.0)) < 1.0  # python-control's "GM" is no margin


def test_a_conditionally_stable_loop_has_a_lower_gain_margin():
    # three integrators and a double lead zero: L = k0 (z - 0.9)^2 / ((z - 1)^3 (z - 0.2)),
    # unstable at low gain and at high gain, stable in between (k0 = 0.3 is in that band);
    # in controllable form K (zI - A)^-1 B = (K's polynomial) / den
    den = np.poly([1.0, 1.0, 1.0, 0.2])
    A = np.vstack([-den[1:], np.eye(4)[:3]])
    B = np.eye(4)[0]
    K = 0.3 * np.concatenate([[0.0], np.poly([0.9, 0.9])])
    p = np.linalg.eigvals(A - np.outer(B, K))
    d = PfcDesign(A=A, B=B, C=K, lam=0.5, n1=1, n2=None, K=K, beta=1.0, h_n1=1.0,
                  closed_loop_poles=p, dominant_pole=p[0], ts_s=0.01)
    m = _assert_margins_are_the_definition(d, None)
    assert 0.1 < m.gain_margin_lower < 0.5 < 2 < m.gain_margin
    assert "lower gain margin" in m.text()


def test_a_crossover_at_a_positive_phase_has_a_positive_phase_margin():
    # the ARX(3,3,1) design of the 0 kg rig log at lambda 0.95, n1 2: three gain crossovers,
    # one of them where L sits at +96.5°, 83.5° from -1 (python-control says -83.5°)
    from pneusid import arx
    from pneusid.logs import read_log

    log = read_log(Path(__file__).parents[1] / "data" / "experiments" / "identification_0kg_horizontal.csv")
    d = design_pfc(arx(log, na=3, nb=3, nk=1).model, lam=0.95, n1=2)
    obs = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    m = _assert_margins_are_the_definition(d, obs)
    _, pm_pc, *_ = control.stability_margins(loop_transfer(d, obs))
    assert len(m.gain_crossovers) == 3 and m.phase_margin_deg > 0
    assert m.phase_margin_deg == pytest.approx(abs(pm_pc), abs=1e-3)  # the same crossover, unwrapped
    assert f"phase margin {m.phase_margin_deg:.1f}°" in m.text()


def test_margins_of_paper_designs_are_the_definition():
    for lam, n1 in ((0.95, 2), (0.5, 3), (0.2, 10), (0.95, 5)):
        d = design_pfc(PAPER_EQ1, lam=lam, n1=n1)
        for o in (design_observer(d.A, d.C, PAPER_OBSERVER_POLES), design_observer(d.A, d.C, (0.5, 0.4, 0.3)), None):
            _assert_margins_are_the_definition(d, o)


def test_margins_raise_no_library_warning_on_a_high_order_loop():
    import warnings

    d = design_pfc(PAPER_EQ1, lam=0.95, n1=5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = margins(d, design_observer(d.A, d.C, (0.5, 0.4, 0.3)))
    assert m.crossing_method == "sweep" and "grid" not in m.text()


def test_older_margins_still_read(tmp_path):
    import json

    from pneusid.gains import read_gains, build_gains, write_gains

    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    obs = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    path = write_gains(tmp_path / "g.json", build_gains(d, obs))
    doc = json.loads(path.read_text())
    for loop in doc["robustness"].values():  # as python-control wrote them, before the sweep
        for key in ("gain_margin_lower", "lower_phase_crossover_rad_s", "gain_crossovers", "phase_crossovers"):
            del loop[key]
        loop["crossing_method"] = "frd"
    path.write_text(json.dumps(doc))
    m = read_gains(path).robustness["pfc-o"]
    assert (m.crossing_method, m.gain_margin_lower, m.gain_crossovers) == ("frd", None, None)
    assert "python-control's frequency grid" in m.text()
    for loop in doc["robustness"].values():
        del loop["crossing_method"]
    path.write_text(json.dumps(doc))
    assert read_gains(path).robustness["pfc-o"].crossing_method is None


@pytest.mark.slow
def test_every_gains_file_of_the_pipeline_has_the_gain_margin_of_the_definition(report):
    from pneusid.gains import read_gains

    files = sorted(report.glob("gains*.json"))
    assert {"gains.json", "gains_robust.json", "gains_robust_offset_free.json"} <= {p.name for p in files}
    for path in files:
        g = read_gains(path)
        for loop, obs in (("pfc-o", g.observer), ("state-feedback", None)):
            stored = g.robustness[loop]
            up = _first_unstable_gain(_oracle_loop(g.design, obs), up=True)
            assert stored.gain_margin == pytest.approx(up, rel=0.01), (path.name, loop)


def test_the_delay_margin_is_the_first_delay_that_destabilises():
    # a PFC-O loop with three gain crossovers (found by the property test above): an extra
    # delay of 1.02 samples brings the one at 224 rad/s onto -1, and a whole second sample
    # is stable again, the crossover at 198 rad/s having turned the poles back in at 1.94
    G = control.tf(1.7095 * np.poly([0.84637]), np.poly([0.88755, 0.22492, 0.95883]), 0.01)
    d = design_pfc(G, lam=0.84637, n1=3)
    obs = design_observer(d.A, d.C, [0.6, 0.0, -0.0149])
    m = _assert_margins_are_the_definition(d, obs)
    L = _oracle_loop(d, obs)
    radius = [_radius(control.series(control.ss(control.tf([1], [1] + [0] * k, d.ts_s)), L) if k else L, 1.0)
              for k in range(5)]
    assert 1 < m.delay_margin_samples < 1.1 and len(m.gain_crossovers) == 3
    assert radius[1] < 1 and radius[2] < 1 and radius[4] > 1


def test_a_whole_sample_delay_caps_the_margin_when_the_loop_exceeds_one_at_nyquist():
    # found by the property test: |L(-1)| = 2.04, so one sample of delay (L(-1) -> -L(-1))
    # destabilises the loop although the crossovers alone would allow 1.42 samples
    G = control.tf(1.935 * np.poly([0.76572, -0.61128]), np.poly([0.96725, 0.61947, 1.0]), 0.01)
    d = design_pfc(G, lam=0.66921, n1=1)
    obs = design_observer(d.A, d.C, [0.65615, 0.49, -0.02])
    L = _oracle_loop(d, obs)
    assert abs(complex(np.squeeze(L(-1.0)))) > 1
    m = _assert_margins_are_the_definition(d, obs)
    assert m.delay_margin_samples == 1.0
    one = control.series(control.ss(control.tf([1], [1, 0], d.ts_s)), L)
    assert _radius(one, 1.0) > 1 > _radius(L, 1.0)
