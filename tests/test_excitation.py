"""Tests of pneusid.excitation: continuous step, PRBS, comparator, PWM."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest

from pneusid import excitation
from pneusid.model import PolynomialModel
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.constants import DUTY_MAX
from pneusid.errors import ExcitationError, ParameterError, ParameterTypeError
from pneusid.excitation import (
    ExcitationDesign,
    comparator,
    continuous_step,
    predicted_position,
    prbs,
    pwm_states,
    pwm_time_grid,
)

# Eq. (1) of the paper, MATLAB z^-1 layout.
A_EQ1 = np.array([1.0, -1.932, 1.09, -0.1577])
B_EQ1 = np.array([0.0, 0.001269, 0.0004517, -0.0003498])


def _nonzero_runs(d: ExcitationDesign) -> tuple[np.ndarray, np.ndarray]:
    keep = d.run_levels != 0
    return d.run_levels[keep], d.run_lengths[keep]


def _appendix_comparator(u: float) -> tuple[int, int]:
    """Literal transcription of the paper's appendix (on a rounded input)."""
    x = int(np.sign(u) * np.floor(abs(u) + 0.5))
    if x > 0:
        return x, 0
    elif x < 0:
        return 0, -x
    return 0, 0


# ------------------------------------------------------------ continuous step


def test_continuous_step_structure():
    n = 3000
    d = continuous_step(n, seed=4)
    assert d.u_pwm.shape == (n,) and len(d) == n
    assert set(np.unique(d.u_pwm)) <= {-255.0, 0.0, 255.0}
    assert set(np.unique(d.u_pwm)) == {-255.0, 0.0, 255.0}
    assert int(d.run_lengths.sum()) == n and (d.run_lengths > 0).all()
    assert np.array_equal(np.repeat(d.run_levels, d.run_lengths), d.u_pwm)
    assert np.array_equal(d.time_s, np.arange(n) * d.ts_s)
    levels, _ = _nonzero_runs(d)
    assert (levels[1:] != levels[:-1]).all()  # nonzero runs alternate when not flipped
    assert d.seed == 4 and d.predictor == "speeds" and d.max_speed_mm_s == (150.0, 180.0)
    with pytest.raises(ValueError, match="read-only"):
        d.u_pwm[0] = 1.0  # arrays are read-only, the dataclass frozen
    with pytest.raises(dataclasses.FrozenInstanceError, match="cannot assign to field 'ts_s'"):
        d.ts_s = 0.02


@pytest.mark.parametrize("kw", [
    {},
    {"ratio": 1.0},
    {"ratio": 2.0},
    {"ratio": 0.7, "margin_mm": 50.0},
    {"max_speed_mm_s": (80.0, 300.0), "start_mm": 60.0},
    {"model": PolynomialModel(A_EQ1, B_EQ1, 0.01)},
    {"model": PolynomialModel(A_EQ1, B_EQ1, 0.01), "ratio": 1.6, "margin_mm": 35.0},
    {"run_range": (100, 200), "hold_samples": 0},
])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_predicted_position_stays_inside_band(kw, seed):
    d = continuous_step(4000, seed=seed, **kw)
    lo, hi = d.band_mm
    assert (lo, hi) == (d.stroke_mm[0] + d.margin_mm, d.stroke_mm[1] - d.margin_mm)
    x = predicted_position(d.u_pwm, ts_s=d.ts_s, start_mm=d.start_mm,
                           **{k: v for k, v in kw.items() if k in ("max_speed_mm_s", "model")})
    assert np.array_equal(x, d.predicted_position_mm)
    assert lo <= x.min() and x.max() <= hi


def test_ratio_sets_positive_over_negative_lengths_when_unconstrained():
    ratio = 1.37
    d = continuous_step(5000, ratio=ratio, seed=8, stroke_mm=(-1e9, 1e9), margin_mm=0.0,
                        start_mm=0.0, hold_samples=7)
    assert d.n_shortened == 0 and d.n_flipped == 0
    levels, lengths = _nonzero_runs(d)
    pos, neg = lengths[:-2:2], lengths[1:-1:2]  # complete (+, -) pairs, last run may be cut
    assert (levels[::2] == 255).all() and (levels[1::2] == -255).all()
    m = min(len(pos), len(neg))
    assert np.array_equal(pos[:m], np.round(ratio * neg[:m]).astype(int))
    lo, hi = d.run_lengths.min(), d.run_lengths.max()
    assert (d.run_lengths[d.run_levels == 0] == 7).all()
    assert neg.min() >= 20 and neg.max() <= 60 and lo >= 1 and hi <= round(ratio * 60)


def test_explicit_run_lengths_are_cycled():
    base = np.array([30, 45, 12])
    d = continuous_step(2000, run_samples=base, ratio=1.5, hold_samples=4,
                        stroke_mm=(-1e9, 1e9), margin_mm=0.0, start_mm=0.0)
    levels, lengths = _nonzero_runs(d)
    neg = lengths[levels < 0][:-1]
    assert np.array_equal(neg, np.resize(base, len(neg)))
    pos = lengths[levels > 0][:-1]
    assert np.array_equal(pos, np.round(1.5 * np.resize(base, len(pos))).astype(int))
    assert d.seed is None  # nothing was drawn


def test_balanced_ratio_does_not_drift():
    # ratio = v_ret / v_ext makes each (+, -) pair return the rod where it was.
    v_ext, v_ret = 120.0, 180.0
    d = continuous_step(3000, ratio=v_ret / v_ext, run_samples=np.array([20, 40]),
                        max_speed_mm_s=(v_ext, v_ret), hold_samples=3)
    assert d.n_shortened == 0 and d.n_flipped == 0
    x = d.predicted_position_mm
    ends_of_pairs = np.cumsum(d.run_lengths)[3::4]  # after +, 0, -, 0
    ends_of_pairs = ends_of_pairs[ends_of_pairs < len(x)]
    np.testing.assert_allclose(x[ends_of_pairs], d.start_mm, atol=1e-9)


def test_seeding():
    a = continuous_step(1500, seed=11)
    b = continuous_step(1500, seed=11)
    c = continuous_step(1500, seed=12)
    r = continuous_step(1500, rng=np.random.default_rng(11))
    assert np.array_equal(a.u_pwm, b.u_pwm) and not np.array_equal(a.u_pwm, c.u_pwm)
    assert np.array_equal(a.u_pwm, r.u_pwm) and r.seed is None


def test_guard_shortens_when_drifting():
    d = continuous_step(3000, ratio=2.5, seed=0)
    assert d.n_shortened > 0
    lo, hi = d.band_mm
    x = d.predicted_position_mm
    # Drifting upwards, the guard rides the upper edge of the band: a shortened
    # run ends less than one sample's travel below it.
    assert 0 <= hi - x.max() < d.ts_s * d.max_speed_mm_s[0] and lo <= x.min()


def test_guard_flips_a_run_that_cannot_fit():
    d = continuous_step(500, start_mm=179.0, seed=0, min_run_samples=5)
    assert d.n_flipped >= 1
    assert d.run_levels[0] == -255  # an extension of 5 samples (7.5 mm) would leave the band
    assert d.predicted_position_mm.max() <= d.band_mm[1]


def test_prbs_leaves_stroke_continuous_step_does_not():
    n = 4000
    u_prbs = prbs(n, seed=0)
    design = continuous_step(n, seed=0)
    x_prbs = predicted_position(u_prbs, start_mm=design.start_mm)
    x_step = predicted_position(design.u_pwm, start_mm=design.start_mm)
    lo, hi = design.stroke_mm
    assert x_prbs.min() < lo or x_prbs.max() > hi
    assert lo <= x_step.min() and x_step.max() <= hi


def test_model_forms_agree():
    u = continuous_step(800, seed=3).u_pwm
    tf = control.tf(B_EQ1, A_EQ1, 0.01)

    ref = predicted_position(u, model=PolynomialModel(A_EQ1, B_EQ1, 0.01))
    assert np.array_equal(predicted_position(u, model=PAPER_EQ1), ref)  # a ModelFile
    np.testing.assert_allclose(predicted_position(u, model=tf), ref, rtol=1e-12, atol=1e-12)
    # against python-control's own simulation of the same transfer function
    resp = control.forced_response(tf, T=np.arange(len(u)) * 0.01, U=u)
    np.testing.assert_allclose(ref - 100.0, resp.outputs, rtol=1e-9, atol=1e-9)
    d = continuous_step(800, model=tf, seed=3)
    assert d.predictor == "model" and d.max_speed_mm_s is None


def test_speed_prediction_exact():
    ts, v_ext, v_ret = 0.01, 140.0, 190.0
    u = np.array([255.0, 255.0, -255.0, 0.0, 127.5, -51.0])
    x = predicted_position(u, ts_s=ts, start_mm=50.0, max_speed_mm_s=(v_ext, v_ret))
    ref = [50.0]
    for uk in u[:-1]:
        ref.append(ref[-1] + ts * (v_ext if uk > 0 else v_ret) * uk / 255.0)
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kw, error, match", [
    ({"margin_mm": 100.0}, ParameterError,
     r"margin_mm must be >= 0 and less than half the stroke \(100 mm\); got 100"),
    ({"margin_mm": -1.0}, ParameterError, r"margin_mm .* got -1"),
    ({"start_mm": 250.0}, ParameterError,
     r"start_mm must lie inside the stroke 0\.\.200 mm .* 20\.\.180 mm; got 250"),
    ({"start_mm": 10.0}, ParameterError, r"start_mm .* got 10"),
    ({"max_speed_mm_s": (0.0, 180.0)}, ParameterError,
     r"max_speed_mm_s\[0\] \(extension\) must be a finite number > 0; got 0"),
    ({"max_speed_mm_s": (150.0, -1.0)}, ParameterError, r"max_speed_mm_s\[1\] \(retraction\) must be"),
    ({"max_speed_mm_s": 150.0}, ParameterError,
     r"max_speed_mm_s \(extension, retraction\) must hold 2 entries; got 1"),
    ({"ratio": 0.0}, ParameterError, r"ratio must be a finite number > 0; got 0"),
    ({"ratio": float("nan")}, ParameterError, r"ratio must be a finite number"),
    ({"ts_s": -0.01}, ParameterError, r"ts_s must be a finite number > 0"),
    ({"amplitude": 300}, ParameterError, r"amplitude must be an integer >= 1 and <= 255; got 300"),
    ({"stroke_mm": (200.0, 0.0)}, ParameterError, r"stroke_mm must have lower < upper"),
    ({"run_range": (50, 10)}, ParameterError, r"run_range must have low <= high; got \(50, 10\)"),
    ({"run_samples": np.array([10, 0])}, ParameterError, r"run_samples\[1\] must be an integer >= 1; got 0"),
    ({"run_samples": [1.5]}, ParameterError, r"run_samples\[0\] must be an integer; got 1\.5"),
    ({"hold_samples": -2}, ParameterError, r"hold_samples must be an integer >= 0; got -2"),
    ({"first_level": 0}, ParameterError, r"first_level must be one of 1, -1"),
    ({"seed": 1, "rng": np.random.default_rng(1)}, ParameterError, r"give seed or rng, not both"),
    ({"model": PolynomialModel([1.0, -1.5], [0.0, 1.0], 0.01)}, ExcitationError,
     r"model is unstable \(pole of modulus 1\.5"),
    ({"model": control.tf([1.0], [1.0, 1.0])}, ParameterError, r"model must be discrete-time"),
    ({"model": control.tf([1.0, 0.0, 0.0], [1.0, -0.5], 0.01)}, ParameterError, r"model is improper"),
    ({"model": control.tf([1.0], [1.0, -0.5], 0.02)}, ParameterError,
     r"model sample time 0\.02 s differs from ts_s = 0\.01 s"),
])
def test_continuous_step_bad_requests(kw, error, match):
    # argument checks raise ParameterError (pneusid._validate, the same everywhere);
    # what no argument fixes -- an unstable model, an infeasible band -- ExcitationError
    with pytest.raises(error, match=match):
        continuous_step(1000, **kw)


def test_continuous_step_band_too_narrow():
    with pytest.raises(ExcitationError, match=r"cannot keep the predicted position inside 99\.5\.\.100\.5 mm"):
        continuous_step(1000, margin_mm=99.5, min_run_samples=5)


def test_continuous_step_type_errors():
    with pytest.raises(ParameterTypeError, match="n_samples must be an integer; got '10' \\(str\\)"):
        continuous_step("10")
    with pytest.raises(ParameterError, match="n_samples must be an integer; got 10.5"):
        continuous_step(10.5)
    assert len(continuous_step(10.0)) == 10  # an integral float is an integer, as everywhere
    with pytest.raises(ParameterError, match="n_samples must be an integer >= 1; got 0"):
        continuous_step(0)
    with pytest.raises(ParameterTypeError, match="model must be a pneusid PolynomialModel.*got 'eq1' \\(str\\)"):
        continuous_step(100, model="eq1")
    with pytest.raises(ParameterTypeError, match="model must be a pneusid PolynomialModel"):
        continuous_step(100, model=(A_EQ1, B_EQ1))  # bare polynomials carry no sample time
    with pytest.raises(TypeError, match="takes 1 positional argument but 2 were given"):
        continuous_step(100, 0.01)  # options are keyword-only
    with pytest.raises(TypeError, match="unexpected keyword argument 'speed'"):
        continuous_step(100, speed=3)  # unknown keywords rejected


# ------------------------------------------------------------------- PRBS


def test_prbs_values_hold_and_balance():
    hold, k = 7, 9
    n = (2**k - 1) * hold  # one full period of the 9-bit maximum-length sequence
    u = prbs(n, hold_samples=hold, seed=5, amplitude=200.0)
    assert u.shape == (n,) and set(np.unique(u)) == {-200.0, 200.0}
    change = np.flatnonzero(np.diff(u)) + 1
    assert (change % hold == 0).all()  # bits change only on the bit clock
    # MLS balance property: one more 'one' than 'zeros' per period.
    assert int(np.count_nonzero(u > 0) - np.count_nonzero(u < 0)) == hold
    assert np.array_equal(u, prbs(n, hold_samples=hold, rng=np.random.default_rng(5), amplitude=200.0))
    assert not np.array_equal(u, prbs(n, hold_samples=hold, seed=6, amplitude=200.0))


def test_prbs_bad_input():
    with pytest.raises(ParameterError, match="hold_samples must be an integer >= 1; got 0"):
        prbs(100, hold_samples=0)
    with pytest.raises(ParameterError, match="amplitude must be a finite number > 0 and <= 255; got 256"):
        prbs(100, amplitude=256.0)
    with pytest.raises(ParameterError, match="amplitude must be a finite number > 0"):
        prbs(100, amplitude=0.0)
    with pytest.raises(ParameterTypeError, match="n_samples must be an integer; got '3' \\(str\\)"):
        prbs("3")


# ------------------------------------------------------------- comparator


def test_comparator_matches_appendix_algorithm():
    rng = np.random.default_rng(0)
    u = np.concatenate([rng.uniform(-255, 255, 2000), np.arange(-255, 256),
                        [0.5, -0.5, 1.5, -1.5, 254.5, -254.5, 0.0, -0.0, 0.49]])
    a, b = comparator(u)
    assert a.dtype.kind == "i" and b.dtype.kind == "i" and a.shape == u.shape
    ref = np.array([_appendix_comparator(x) for x in u])
    assert np.array_equal(a, ref[:, 0]) and np.array_equal(b, ref[:, 1])
    assert not ((a > 0) & (b > 0)).any()
    assert a.min() >= 0 and a.max() <= DUTY_MAX and b.min() >= 0 and b.max() <= DUTY_MAX
    # exact integers map to themselves
    ints = np.arange(-255, 256)
    ai, bi = comparator(ints)
    assert np.array_equal(ai - bi, ints)


def test_comparator_rounds_half_away_from_zero():
    a, b = comparator([2.5, -2.5, 0.5, -0.5, 0.4999])
    assert a.tolist() == [3, 0, 1, 0, 0] and b.tolist() == [0, 3, 0, 1, 0]


@pytest.mark.parametrize("bad, index", [(300.0, 3), (float("nan"), 0), (-float("inf"), 5), (-255.5, 2)])
def test_comparator_bad_values_name_the_sample(bad, index):
    u = np.zeros(8)
    u[index] = bad
    with pytest.raises(ParameterError, match=rf"u_pwm\[{index}\] = .*expected a finite command in -255\.\.255"):
        comparator(u)


def test_comparator_shapes_and_types():
    u = np.zeros((2, 3))
    u[1, 2] = 999
    with pytest.raises(ParameterError, match=r"u_pwm\[\(1, 2\)\] = 999\.0"):
        comparator(u)
    a, b = comparator(np.array(-17))
    assert a.shape == () and int(b) == 17
    with pytest.raises(ParameterTypeError, match="u_pwm must hold real numbers only"):
        comparator(["1", "2"])


# -------------------------------------------------------------------- PWM


def test_pwm_on_fraction_exact_with_one_point_per_count():
    duty = np.arange(256)
    states = pwm_states(duty, ts_s=0.01, carrier_hz=100.0)
    per_sample = states.reshape(len(duty), -1)
    assert per_sample.shape[1] == 255
    # mean on-fraction equals duty/255 exactly: count of on points == duty
    assert np.array_equal(per_sample.sum(axis=1), duty)
    assert not per_sample[0].any() and per_sample[-1].all()


@pytest.mark.parametrize("carrier_hz, spp", [(100.0, 64), (500.0, 32), (300.0, 255), (1000.0, 10)])
def test_pwm_on_fraction_within_carrier_resolution(carrier_hz, spp):
    rng = np.random.default_rng(1)
    duty = np.concatenate([[0, 255, 1, 254, 128], rng.integers(0, 256, 50)])
    ts = 0.01
    states = pwm_states(duty, ts_s=ts, carrier_hz=carrier_hz, samples_per_period=spp)
    m = round(ts * carrier_hz * spp)
    assert states.shape == (len(duty) * m,)
    frac = states.reshape(len(duty), m).mean(axis=1)
    assert np.all(np.abs(frac - duty / 255) < 1.0 / spp)
    np.testing.assert_allclose(frac, np.ceil(duty * spp / 255) / spp, rtol=0, atol=1e-12)
    assert pwm_time_grid(len(duty), ts_s=ts, carrier_hz=carrier_hz, samples_per_period=spp).shape \
        == states.shape


def test_valves_never_on_together_broadcast():
    d = continuous_step(300, seed=2)
    u = d.u_pwm.copy()
    u[::5] = np.random.default_rng(3).uniform(-255, 255, u[::5].size)  # partial duties too
    a, b = comparator(u)
    both = pwm_states(np.stack([a, b]), ts_s=d.ts_s, carrier_hz=200.0, samples_per_period=50)
    assert both.shape == (2, 300 * 100)
    assert np.array_equal(both[0], pwm_states(a, ts_s=d.ts_s, carrier_hz=200.0, samples_per_period=50))
    assert not (both[0] & both[1]).any()
    assert both[0].any() and both[1].any()


def test_pwm_bad_input():
    with pytest.raises(ParameterError, match=r"duty\[2\] = 256\.0; expected a duty in 0\.\.255"):
        pwm_states([0, 10, 256])
    with pytest.raises(ParameterError, match=r"duty\[0\] = -1\.0"):
        pwm_states([-1])
    with pytest.raises(ParameterError, match=r"whole number of fine points per sample"):
        pwm_states([10], ts_s=0.01, carrier_hz=33.3, samples_per_period=1)
    with pytest.raises(ParameterError, match=r"duty must have at least 1 dimension\(s\); got shape \(\)"):
        pwm_states(5)
    with pytest.raises(ParameterError, match="carrier_hz must be a finite number > 0"):
        pwm_states([5], carrier_hz=0.0)


def test_module_exports_exist():
    for name in excitation.__all__:
        assert hasattr(excitation, name), name


def test_scalar_comparator_duties_equal_the_vectorised_comparator():
    from pneusid.excitation import comparator_duties

    u = np.r_[np.arange(-255, 256), np.linspace(-255, 255, 2001)]
    a, b = comparator(u)
    scalar = np.array([comparator_duties(float(v)) for v in u])
    np.testing.assert_array_equal(scalar[:, 0], a)
    np.testing.assert_array_equal(scalar[:, 1], b)
