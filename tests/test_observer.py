"""Tests of pneusid.observer: pole placement on the dual system."""

import control
import numpy as np
import pytest

from pneusid.errors import DesignError, ParameterError, ParameterTypeError
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import FORMS, realize

EQ1 = control.tf([0, 0.001269, 0.0004517, -0.0003498], [1, -1.932, 1.09, -0.1577], 0.01)


def _eig_matches(A, C, Kob, requested, tol):
    achieved = np.linalg.eigvals(np.asarray(A) - np.outer(Kob, np.ravel(C)))
    np.testing.assert_allclose(np.sort_complex(achieved), np.sort_complex(np.asarray(requested, complex)),
                               atol=tol)


@pytest.mark.parametrize("form", FORMS)
def test_paper_poles_are_placed_to_1e9(form):
    sys = realize(EQ1, form=form)
    obs = design_observer(sys.A, sys.C, PAPER_OBSERVER_POLES)
    assert obs.Kob.shape == (3,) and obs.method == "place"
    _eig_matches(sys.A, sys.C, obs.Kob, PAPER_OBSERVER_POLES, 1e-9)
    np.testing.assert_allclose(np.sort(obs.poles), np.sort(PAPER_OBSERVER_POLES), atol=1e-9)
    np.testing.assert_array_equal(obs.requested_poles, PAPER_OBSERVER_POLES)


def test_complex_pair_and_deadbeat_free_choice():
    sys = realize(EQ1, form="observable")
    poles = [0.3 + 0.2j, 0.3 - 0.2j, 0.1]
    obs = design_observer(sys.A, sys.C, poles)
    _eig_matches(sys.A, sys.C, obs.Kob, poles, 1e-9)
    assert np.isrealobj(obs.Kob)


def test_repeated_poles_fall_back_to_ackermann():
    sys = realize(EQ1, form="observable")
    poles = [0.2, 0.2, 0.05]
    with pytest.raises(ValueError, match="repeated more than rank"):  # the reason for the fallback
        control.place(sys.A.T, sys.C.T, poles)
    obs = design_observer(sys.A, sys.C, poles)
    assert obs.method == "acker"
    # the characteristic polynomial is exact even if a double root is sensitive
    np.testing.assert_allclose(np.poly(sys.A - np.outer(obs.Kob, sys.C)), np.poly(poles), atol=1e-12)


def test_observer_error_decays_per_eq14():
    sys = realize(EQ1, form="reachable")
    A, B, C = np.asarray(sys.A), np.asarray(sys.B).ravel(), np.asarray(sys.C).ravel()
    obs = design_observer(A, C, PAPER_OBSERVER_POLES)
    rng = np.random.default_rng(1)
    x, xh = rng.normal(size=3), np.zeros(3)
    for k in range(20):
        u = 100.0 * np.sin(0.3 * k)
        y = C @ x
        xh = A @ xh + B * u + obs.Kob * (y - C @ xh)
        x = A @ x + B * u
    assert np.linalg.norm(x - xh) < 1e-12 * max(1.0, np.linalg.norm(x))


def test_unobservable_pair():
    A = np.diag([0.5, 0.2, 0.9])
    C = [1.0, 0.0, 1.0]  # second mode invisible
    with pytest.raises(DesignError, match=r"not observable: rank .* is 2, expected 3"):
        design_observer(A, C, [0.1, 0.2, 0.3])


def test_unobservable_realisation_of_a_nonminimal_model():
    # pole-zero cancellation at 0.5: the reachable form is unobservable
    G = control.tf(np.polymul([0, 1], [1, -0.5]), np.polymul([1, -0.8], [1, -0.5]), 0.01)
    sys = realize(G, form="reachable")
    with pytest.raises(DesignError, match="not observable"):
        design_observer(sys.A, sys.C, [0.1, 0.2])


# Requested poles are an argument: their checks raise ParameterError
# (pneusid._validate's class, the same everywhere); DesignError stays for what
# no argument fixes -- an unobservable pair (above).
@pytest.mark.parametrize("bad", [[1.0, 0.1, 0.2], [0.1, -1.2, 0.2], [0.1, 0.2, 0.8 + 0.8j]])
def test_poles_outside_unit_circle(bad):
    sys = realize(EQ1)
    with pytest.raises(ParameterError, match=r"strictly inside the unit circle \(\|p\| < 1\)"):
        design_observer(sys.A, sys.C, bad)


def test_wrong_count_and_unpaired_complex():
    sys = realize(EQ1)
    with pytest.raises(ParameterError, match="poles must hold 3 values .* got 2"):
        design_observer(sys.A, sys.C, [0.1, 0.2])
    with pytest.raises(ParameterError, match="conjugate pairs"):
        design_observer(sys.A, sys.C, [0.1 + 0.1j, 0.1 + 0.1j, 0.3])
    with pytest.raises(ParameterTypeError, match=r"poles must be an array of numbers; got '0\.1 0\.2 0\.3' \(str\)"):
        design_observer(sys.A, sys.C, "0.1 0.2 0.3")
    with pytest.raises(ParameterTypeError, match="poles must hold numbers only"):
        design_observer(sys.A, sys.C, [0.1, True, 0.3])
    with pytest.raises(ParameterError, match="C must hold 3 entries"):
        design_observer(sys.A, [1.0, 0.0], [0.1, 0.2, 0.3])
    with pytest.raises(ParameterError, match=r"A must be finite; entry \[0, 0\] is nan"):
        design_observer(np.full((3, 3), np.nan), sys.C, [0.1, 0.2, 0.3])
