"""Tests of pneusid.pfc against an independent derivation of the PFC law."""

import control
import numpy as np
import pytest

from pneusid import pfc
from pneusid.errors import DesignError, ParameterError, ParameterTypeError
from pneusid.model import PolynomialModel
from pneusid.pfc import FORMS, MAX_HORIZON, design_pfc, pfc_gains, prediction_matrices, realize

# The paper's model, eq. (1) (SPEC section 2).
EQ1_NUM = [0, 0.001269, 0.0004517, -0.0003498]
EQ1_DEN = [1, -1.932, 1.09, -0.1577]
TS_S = 0.01


@pytest.fixture
def eq1():
    return control.tf(EQ1_NUM, EQ1_DEN, TS_S)


def _random_similarity(sys, seed):
    """The same model in a random state basis x = T z."""
    rng = np.random.default_rng(seed)
    n = sys.nstates
    T = rng.normal(size=(n, n)) + n * np.eye(n)
    Ti = np.linalg.inv(T)
    return control.ss(Ti @ sys.A @ T, Ti @ sys.B, sys.C @ T, sys.D, sys.dt)


def _realisations(G):
    out = {form: realize(G, form=form) for form in FORMS}
    out["random"] = _random_similarity(realize(G, form="observable"), seed=3)
    return out


def _simulate_held(A, B, C, x, u, steps):
    """y(k+steps) by stepping x(k+1) = A x + B u with u held (eq. 4, no matrices)."""
    for _ in range(steps):
        x = A @ x + B * u
    return C @ x


def _independent_u(A, B, C, x, r, lam, n1):
    """Solve y(k+n1) = w(k+n1) (eqs. 7-9) for u by linearity of the prediction in u."""
    y0 = _simulate_held(A, B, C, x, 0.0, n1)  # free response
    y1 = _simulate_held(A, B, C, x, 1.0, n1)  # free + H_n1
    w = r - (r - C @ x) * lam**n1
    return (w - y0) / (y1 - y0)


@pytest.mark.parametrize("lam", [0.3, 0.8, 0.95])
@pytest.mark.parametrize("n1", [1, 2, 5, 12])
def test_law_matches_independent_coincidence_solution(eq1, lam, n1):
    rng = np.random.default_rng(n1)
    for name, sys in _realisations(eq1).items():
        d = design_pfc(sys, lam=lam, n1=n1, form=None)
        A = np.asarray(sys.A)
        B = np.asarray(sys.B).ravel()
        C = np.asarray(sys.C).ravel()
        for _ in range(4):
            x = rng.normal(size=3) * 50
            r = rng.uniform(-100, 100)
            u_ref = _independent_u(A, B, C, x, r, lam, n1)
            u = -d.K @ x + d.beta * r
            assert u == pytest.approx(u_ref, rel=1e-9, abs=1e-9 * abs(d.beta) * 100), name
        # with r only: beta
        u_r = _independent_u(A, B, C, np.zeros(3), 1.0, lam, n1)
        assert d.beta == pytest.approx(u_r, rel=1e-10)


def test_two_point_law_is_least_squares_of_both_coincidences(eq1):
    sys = realize(eq1, form="reachable")
    A, B, C = np.asarray(sys.A), np.asarray(sys.B).ravel(), np.asarray(sys.C).ravel()
    lam, n1, n2 = 0.9, 2, 7
    d = design_pfc(sys, lam=lam, n1=n1, n2=n2, form=None)
    rng = np.random.default_rng(0)
    x, r = rng.normal(size=3) * 30, 40.0

    def errors(u):
        return np.array(
            [_simulate_held(A, B, C, x, u, n) - (r - (r - C @ x) * lam**n) for n in (n1, n2)]
        )

    e0, e1 = errors(0.0), errors(1.0)
    slope = e1 - e0
    u_ls = -(slope @ e0) / (slope @ slope)  # minimiser of |e0 + slope u|^2
    assert -d.K @ x + d.beta * r == pytest.approx(u_ls, rel=1e-9)


@pytest.mark.parametrize("lam, n1", [(0.95, 2), (0.5, 1), (0.8, 6)])
def test_closed_loop_poles_do_not_depend_on_the_realisation(eq1, lam, n1):
    ref = design_pfc(eq1, lam=lam, n1=n1, form="observable").closed_loop_poles
    for name, sys in _realisations(eq1).items():
        poles = design_pfc(sys, lam=lam, n1=n1, form=None).closed_loop_poles
        np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(ref), atol=1e-9, err_msg=name)
        # and they are eig(A - B K) of that realisation, A - B K formed here from
        # the realisation's own matrices (K itself is checked against the
        # independent coincidence solution above)
        d = design_pfc(sys, lam=lam, n1=n1, form=None)
        A = np.asarray(sys.A)
        B = np.asarray(sys.B).ravel()
        acl = A - np.outer(B, d.K)
        np.testing.assert_allclose(d.closed_loop_matrix, acl, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(
            np.sort_complex(np.linalg.eigvals(acl)), np.sort_complex(poles), atol=1e-12
        )


def test_n1_one_first_order_places_the_pole_at_lambda():
    # For a first-order model and n1 = 1 the law is deadbeat onto the
    # trajectory: the closed-loop pole is lambda itself.
    G = control.tf([0, 0.3], [1, -0.9], 0.01)
    for lam in (0.2, 0.7):
        d = design_pfc(G, lam=lam, n1=1)
        assert d.closed_loop_poles[0] == pytest.approx(lam, abs=1e-12)


def test_unit_dc_gain_on_the_exact_model(eq1):
    d = design_pfc(eq1, lam=0.95, n1=2)
    n = d.n_states
    xs = np.linalg.solve(np.eye(n) - d.closed_loop_matrix, d.B * d.beta)
    assert d.C @ xs == pytest.approx(1.0, rel=1e-9)


def test_prediction_matrices_against_forced_response(eq1):
    sys = realize(eq1, form="observable")
    P, H = prediction_matrices(sys.A, sys.B, sys.C, 20)
    assert P.shape == (20, 3) and H.shape == (20,)
    # H is the step response y(1..20) of the model from rest
    t = np.arange(21) * TS_S
    resp = control.forced_response(sys, t, np.ones(21))
    np.testing.assert_allclose(H, resp.outputs[1:], rtol=1e-12)
    # P is the free response from each unit initial state
    for i in range(3):
        x0 = np.eye(3)[i]
        free = control.forced_response(sys, t, np.zeros(21), X0=x0)
        np.testing.assert_allclose(P[:, i], free.outputs[1:], rtol=1e-12, atol=1e-15)


def test_eq1_design_attributes(eq1):
    d = design_pfc(eq1, lam=0.95, n1=2)
    assert d.ts_s == TS_S and d.n1 == 2 and d.n2 is None and d.form == "observable"
    assert d.K.shape == (3,) and d.A.shape == (3, 3) and d.B.shape == (3,) and d.C.shape == (3,)
    assert d.h_n1 == pytest.approx(EQ1_NUM[1] * (1 - EQ1_DEN[1]) + EQ1_NUM[2], rel=1e-12)
    assert abs(d.dominant_pole) == pytest.approx(np.max(np.abs(d.closed_loop_poles)))
    assert np.all(np.abs(d.closed_loop_poles) < 1)
    with pytest.raises(ValueError, match="read-only"):
        d.K[0] = 1.0
    assert isinstance(d.statespace(), control.StateSpace)
    # the paper's poles (section 4.1, printed to 4 decimals) are kept for
    # reporting only: they are the printed values, and not what the law gives
    np.testing.assert_array_equal(np.sort(pfc.PAPER_EQ1_CLOSED_LOOP_POLES), [-0.6200, 0.5175, 0.9721])
    assert np.min(np.abs(np.sort(d.closed_loop_poles.real) - [-0.6200, 0.5175, 0.9721])) > 0.01


def test_paper_modelfile_gives_the_same_law(eq1):
    from pneusid.ident.modelfile import PAPER_EQ1

    a = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    b = design_pfc(eq1, lam=0.95, n1=2)
    np.testing.assert_allclose(a.K, b.K, rtol=1e-12)
    assert a.beta == pytest.approx(b.beta, rel=1e-12) and a.ts_s == 0.01


def test_every_model_type_gives_the_same_law(eq1):
    # one conversion (pneusid.model.as_model): the PolynomialModel, the
    # ModelFile composed of it and the transfer function agree bit for bit
    from pneusid.ident.modelfile import PAPER_EQ1

    b = design_pfc(eq1, lam=0.9, n1=3)
    for model in (PAPER_EQ1, PAPER_EQ1.model, PolynomialModel(EQ1_DEN, EQ1_NUM, TS_S)):
        np.testing.assert_array_equal(design_pfc(model, lam=0.9, n1=3).K, b.K)

    class FakeModelFile:  # duck typing is not a model: refused, by name
        def transfer_function(self):
            return eq1

    with pytest.raises(ParameterTypeError, match=r"model must be a pneusid PolynomialModel.*\(FakeModelFile\)"):
        design_pfc(FakeModelFile(), lam=0.9, n1=3)


# ----------------------------------------------------------------- bad input


# Argument checks raise ParameterError / ParameterTypeError (pneusid._validate,
# the same defect the same exception in every module); DesignError is kept for
# what no argument check can see: no control authority, a model PFC cannot use.
@pytest.mark.parametrize("lam", [0.0, 1.0, -0.2, 1.5, float("nan"), float("inf")])
def test_lambda_outside_open_unit_interval(eq1, lam):
    with pytest.raises(ParameterError, match=r"lam must be a finite number( > 0 and < 1)?; got"):
        design_pfc(eq1, lam=lam, n1=2)


def test_lambda_wrong_type(eq1):
    with pytest.raises(ParameterTypeError, match=r"lam must be a real number; got '0\.9' \(str\)"):
        design_pfc(eq1, lam="0.9", n1=2)


@pytest.mark.parametrize("n1, msg", [(0, "n1 must be an integer >= 1 and <= 500; got 0"),
                                     (-3, "n1 must be an integer >= 1"),
                                     (2.5, "n1 must be an integer; got 2.5"),
                                     (MAX_HORIZON + 1, f"n1 must be an integer >= 1 and <= {MAX_HORIZON}")])
def test_bad_n1(eq1, n1, msg):
    with pytest.raises(ParameterError, match=msg):
        design_pfc(eq1, lam=0.9, n1=n1)


def test_bad_n2(eq1):
    with pytest.raises(ParameterError, match="n2 must be greater than n1 = 3; got n2 = 3"):
        design_pfc(eq1, lam=0.9, n1=3, n2=3)


def test_no_control_authority_at_a_delay():
    # two samples of dead time: u(k) does not reach y(k+1)
    G = control.tf([0, 0, 0.5], [1, -0.5, 0], TS_S)
    with pytest.raises(DesignError, match="no control authority at n1=1"):
        design_pfc(G, lam=0.9, n1=1)
    design_pfc(G, lam=0.9, n1=2)  # fine one sample later


def test_no_control_authority_by_cancellation():
    # y(k) = u(k-1) - u(k-2): the held input's effect vanishes from n = 2 on
    G = control.tf([0, 1, -1], [1, 0, 0], TS_S)
    with pytest.raises(DesignError, match="no control authority at n1=2"):
        design_pfc(G, lam=0.9, n1=2)


def test_rejects_continuous_mimo_and_biproper():
    with pytest.raises(ParameterError, match="discrete-time"):
        design_pfc(control.tf([1], [1, 1]), lam=0.9, n1=1)
    with pytest.raises(DesignError, match="strictly proper"):
        design_pfc(control.tf([1, 0.2], [1, -0.5], TS_S), lam=0.9, n1=1)
    with pytest.raises(DesignError, match=r"strictly proper \(D = 0\)"):
        design_pfc(control.ss([[0.5]], [[1]], [[1]], [[0.3]], TS_S), lam=0.9, n1=1, form=None)
    mimo = control.ss(np.diag([0.5, 0.2]), np.eye(2), np.eye(2), np.zeros((2, 2)), TS_S)
    with pytest.raises(ParameterError, match="must be SISO"):
        design_pfc(mimo, lam=0.9, n1=1)
    with pytest.raises(ParameterTypeError, match=r"model must be a pneusid PolynomialModel.*\(list\)"):
        design_pfc([1, 2, 3], lam=0.9, n1=1)
    with pytest.raises(ParameterError, match="form must be one of"):
        realize(control.tf([0, 1], [1, -0.5], TS_S), form="jordan")


def test_design_rejects_unknown_keywords(eq1):
    with pytest.raises(TypeError, match="unexpected keyword argument 'horizon'"):
        design_pfc(eq1, lam=0.9, n1=2, horizon=4)
    with pytest.raises(TypeError, match="takes 1 positional argument but 3 were given"):
        design_pfc(eq1, 0.9, 2)  # options are keyword-only


def test_complex_poles_model_in_every_realisation():
    # an oscillatory second-order model exercises the complex branch of the modal form
    G = control.tf([0, 0.2, 0.1], np.poly([0.6 + 0.5j, 0.6 - 0.5j]).real, TS_S)
    modal = realize(G, form="modal")
    A = np.asarray(modal.A)
    assert A[0, 1] != 0 and A[1, 0] == pytest.approx(-A[0, 1])  # real 2x2 rotation block
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(G.poles()), atol=1e-12)
    ref = design_pfc(G, lam=0.7, n1=3).closed_loop_poles
    for form in FORMS:
        d = design_pfc(G, lam=0.7, n1=3, form=form)
        np.testing.assert_allclose(np.sort_complex(d.closed_loop_poles), np.sort_complex(ref), atol=1e-10)
        A, B, C = d.A, d.B, d.C
        x = np.array([1.0, -2.0])
        assert -d.K @ x + d.beta * 5.0 == pytest.approx(_independent_u(A, B, C, x, 5.0, 0.7, 3), rel=1e-9)


def test_observable_form_of_an_unobservable_state_space():
    G = control.tf(np.polymul([0, 1], [1, -0.5]), np.polymul([1, -0.8], [1, -0.5]), TS_S)
    reach = realize(G, form="reachable")
    with pytest.raises(DesignError, match="no observable canonical form"):
        realize(reach, form="observable")


# ------------------------------------------------------- the one PFC law, in batch


def test_pfc_gains_rows_are_design_pfc_bit_for_bit(eq1):
    sys = realize(eq1)
    A, B, C = np.asarray(sys.A), np.asarray(sys.B).ravel(), np.asarray(sys.C).ravel()
    lam = np.repeat([0.3, 0.8, 0.95], 12)
    n1 = np.tile(np.arange(1, 13), 3)
    g = pfc_gains(A, B, C, lam, n1)
    assert g.K.shape == (36, 3) and g.authority.all()
    for i in range(lam.size):
        d = design_pfc(eq1, lam=float(lam[i]), n1=int(n1[i]))
        assert np.array_equal(g.K[i], d.K) and g.beta[i] == d.beta and g.h_n1[i] == d.h_n1
    # two points, least squares, batched the same way
    g2 = pfc_gains(A, B, C, [0.9, 0.7], [2, 3], [7, 9])
    for i, (lam_i, a, b) in enumerate([(0.9, 2, 7), (0.7, 3, 9)]):
        d = design_pfc(eq1, lam=lam_i, n1=a, n2=b)
        assert np.array_equal(g2.K[i], d.K) and g2.beta[i] == d.beta


def test_authority_does_not_depend_on_the_horizon_computed():
    # The bug this guards against: the authority test was relative to the
    # largest |H_i| over however many samples the caller had computed, so a
    # design with a tiny first Markov parameter (C B = 1e-9) was accepted
    # alone and refused inside a grid that computed H up to n1 = 30.
    G = control.tf([1e-9, 0.0012, 0.0005], EQ1_DEN, TS_S)
    sys = realize(G)
    A, B, C = np.asarray(sys.A), np.asarray(sys.B).ravel(), np.asarray(sys.C).ravel()
    alone = pfc_gains(A, B, C, 0.5, 1)
    in_grid = pfc_gains(A, B, C, np.full(30, 0.5), np.arange(1, 31))
    assert alone.refusal[0] is None and in_grid.refusal[0] is None
    assert np.array_equal(alone.K[0], in_grid.K[0]) and alone.beta[0] == in_grid.beta[0]
    d = design_pfc(G, lam=0.5, n1=1)
    assert np.array_equal(d.K, alone.K[0])
    # |H_1| = 1e-9 is all of C B: a small gain, not a cancellation
    np.testing.assert_allclose(alone.h_n1[0], 1e-9, rtol=1e-9)


def test_refusal_is_the_design_error_text():
    G = control.tf([0, 0, 0.5], [1, -0.5, 0], TS_S)  # a delay: H_1 = 0 exactly
    sys = realize(G)
    A, B, C = np.asarray(sys.A), np.asarray(sys.B).ravel(), np.asarray(sys.C).ravel()
    g = pfc_gains(A, B, C, [0.9, 0.9], [1, 2])
    assert g.refusal[1] is None and g.refusal[0].startswith("no control authority at n1=1")
    assert np.all(np.isnan(g.K[0])) and np.isnan(g.beta[0])
    with pytest.raises(DesignError) as info:
        design_pfc(G, lam=0.9, n1=1)
    assert str(info.value) == g.refusal[0]
    # in a random state basis C B is a cancellation of O(1) products (~1e-17):
    # still refused, because the scale is the size of those products
    rnd = _random_similarity(sys, seed=5)
    Ar, Br, Cr = np.asarray(rnd.A), np.asarray(rnd.B).ravel(), np.asarray(rnd.C).ravel()
    assert abs(Cr @ Br) < 1e-12
    assert pfc_gains(Ar, Br, Cr, 0.9, 1).refusal[0].startswith("no control authority at n1=1")
    assert pfc_gains(Ar, Br, Cr, 0.9, 2).refusal[0] is None


def test_pfc_gains_argument_checks():
    A, B, C = [[0.5]], [0.5], [1.0]
    with pytest.raises(ParameterError, match=r"lam\[1\] must be a finite number > 0 and < 1; got 1\.0"):
        pfc_gains(A, B, C, [0.5, 1.0], 1)
    with pytest.raises(ParameterError, match=r"n1\[0\] must be an integer >= 1"):
        pfc_gains(A, B, C, 0.5, [0, 1])
    with pytest.raises(ParameterError, match="n2 must be greater than n1 = 2; got n2 = 2"):
        pfc_gains(A, B, C, 0.5, 2, 2)
    with pytest.raises(ParameterError, match="must broadcast to one number of designs"):
        pfc_gains(A, B, C, [0.5, 0.6], [1, 2, 3])
    with pytest.raises(ParameterError, match="B must hold 1 entries; got 2"):
        pfc_gains(A, [0.5, 1.0], C, 0.5, 1)
