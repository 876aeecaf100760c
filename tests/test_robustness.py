"""Margins and Ms (pneusid.robustness) against exact solutions, python-control, and simulation."""

import math

import control
import numpy as np
import pytest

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
    from pneusid.gains import read_gains, write_gains

    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    obs = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    g = read_gains(write_gains(tmp_path / "g.json", d, obs))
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


def test_a_high_order_loop_says_its_crossings_came_from_the_grid(tmp_path):
    # eq. (1) at n1 = 5 with faster observer poles: python-control finds the polynomial
    # roots ill-conditioned and falls back to its frequency grid. No warning reaches the
    # user; the margins say which method gave them, and agree with the exact polynomial
    # method forced on the same loop.
    import json
    import warnings

    from pneusid.gains import read_gains, write_gains

    d = design_pfc(PAPER_EQ1, lam=0.95, n1=5)
    obs = design_observer(d.A, d.C, (0.5, 0.4, 0.3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = margins(d, obs)
        low = margins(design_pfc(PAPER_EQ1, lam=0.95, n1=2), design_observer(d.A, d.C, PAPER_OBSERVER_POLES))
    assert (m.crossing_method, low.crossing_method) == ("frd", "poly")
    assert "python-control's frequency grid" in m.text() and "grid" not in low.text()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, *_ = control.stability_margins(loop_transfer(d, obs), method="poly")
    assert m.gain_margin == pytest.approx(gm, rel=1e-3) and m.phase_margin_deg == pytest.approx(pm, rel=1e-3)
    # written and read back with the method; a file without it reads as "not recorded"
    path = write_gains(tmp_path / "g.json", d, obs)
    assert read_gains(path).robustness["pfc-o"].crossing_method == "frd"
    doc = json.loads(path.read_text())
    for loop in doc["robustness"].values():
        del loop["crossing_method"]
    path.write_text(json.dumps(doc))
    assert read_gains(path).robustness["pfc-o"].crossing_method is None


def test_other_warnings_of_the_margin_computation_pass_on(monkeypatch):
    import warnings

    real = control.stability_margins

    def noisy(*a, **k):
        warnings.warn("something else", RuntimeWarning)
        return real(*a, **k)

    monkeypatch.setattr(control, "stability_margins", noisy)
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    with pytest.warns(RuntimeWarning, match="something else"):
        margins(d)
