"""Tests of pneusid.model: offsets, the Hammerstein input map, the imposed integrator."""

from __future__ import annotations

import control
import numpy as np
import pytest

from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.model import STRUCTURES, InputNonlinearity, Offsets, PolynomialModel, as_model


def test_offsets_remove_and_restore_are_inverse():
    o = Offsets(u0=3.0, y0=-2.5)
    u, y = np.array([3.0, 4.0, 1.0]), np.array([0.0, 1.0, -2.5])
    du, dy = o.remove(u, y)
    np.testing.assert_array_equal(du, [0.0, 1.0, -2.0])
    np.testing.assert_array_equal(o.restore_output(dy), y)
    with pytest.raises(ParameterError, match=r"offsets y0 must be a finite number; got nan"):
        Offsets(0.0, float("nan"))
    with pytest.raises(ParameterTypeError, match=r"offsets u0 must be a real number; got '1' \(str\)"):
        Offsets("1", 0.0)


def test_input_nonlinearity_and_its_inverse():
    f = InputNonlinearity(deadband_positive=20.0, deadband_negative=10.0, gain_positive=0.5, gain_negative=2.0)
    u = np.array([-255.0, -10.0, -5.0, 0.0, 19.0, 20.0, 255.0])
    # by the definition, written out
    expected = [2.0 * (-255 + 10), 0.0, 0.0, 0.0, 0.0, 0.0, 0.5 * (255 - 20)]
    np.testing.assert_allclose(f(u), expected)
    # the inverse gives back every command outside the deadband, and the least command for v = 0
    outside = np.array([-255.0, -100.0, 30.0, 255.0])
    np.testing.assert_allclose(f.inverse(f(outside)), outside)
    assert f.inverse(np.array([0.0])).tolist() == [0.0]
    with pytest.raises(ParameterError, match=r"deadband_positive must be a finite number >= 0; got -1.0"):
        InputNonlinearity(deadband_positive=-1.0)
    with pytest.raises(ParameterError, match=r"gain_negative must be a finite number > 0; got 0.0"):
        InputNonlinearity(gain_negative=0.0)


def test_integrator_flag_needs_a_pole_at_one_and_free_poles_leave_it_out():
    a = np.convolve([1.0, -0.6], [1.0, -1.0])
    m = PolynomialModel(a, [0.0, 0.2], 0.01, structure="arx-integrator", integrator=True)
    np.testing.assert_allclose(np.sort(m.poles.real), [0.6, 1.0], atol=1e-12)
    np.testing.assert_allclose(m.free_poles, [0.6], atol=1e-12)
    assert not m.stable  # a pure integrator is not asymptotically stable; the verdict knows it was imposed
    # python-control agrees on the poles
    np.testing.assert_allclose(np.sort(control.poles(m.transfer_function()).real), [0.6, 1.0], atol=1e-12)
    with pytest.raises(ParameterError, match=r"integrator=True needs a pole at z = 1, i.e. sum\(a\) = A\(1\) = 0"):
        PolynomialModel([1.0, -0.6], [0.0, 0.2], 0.01, integrator=True)
    assert PolynomialModel([1.0, -0.6], [0.0, 0.2], 0.01).free_poles.tolist() == [0.6]


def test_structure_consistency_is_checked():
    assert STRUCTURES == ("arx", "arx-integrator", "oe", "ss", "narx", "hammerstein")
    with pytest.raises(ParameterError, match=r"structure must be one of 'arx', .*; got 'armax'"):
        PolynomialModel([1.0, -0.5], [0.0, 1.0], 0.01, structure="armax")
    with pytest.raises(ParameterError, match=r"structure='oe' is an output-error model: output_error must be True"):
        PolynomialModel([1.0, -0.5], [0.0, 1.0], 0.01, structure="oe")
    with pytest.raises(ParameterError, match=r"structure='ss' is an output-error model: output_error must be True"):
        PolynomialModel([1.0, -0.5], [0.0, 1.0], 0.01, structure="ss")
    with pytest.raises(ParameterError, match=r"nonlinearity is the input map of a Hammerstein model"):
        PolynomialModel([1.0, -0.5], [0.0, 1.0], 0.01, structure="hammerstein")
    with pytest.raises(ParameterError, match=r"nonlinearity is the input map of a Hammerstein model"):
        PolynomialModel([1.0, -0.5], [0.0, 1.0], 0.01, nonlinearity=InputNonlinearity())
    with pytest.raises(ParameterTypeError, match=r"offsets must be a pneusid.model.Offsets; got \(0, 0\) \(tuple\)"):
        PolynomialModel([1.0, -0.5], [0.0, 1.0], 0.01, offsets=(0, 0))
    ok = PolynomialModel([1.0, -0.5], [0.0, 1.0], 0.01, structure="hammerstein", output_error=True,
                         nonlinearity=InputNonlinearity(gain_negative=1.3))
    assert as_model(ok) is ok and ok.nonlinearity.gain_negative == 1.3
