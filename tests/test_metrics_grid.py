"""The step metrics of every design of the tuning grid against references we did not write.

The grid measures its 570 saturated responses in blocks through
:func:`pneusid.metrics.batch_step_metrics` (one compiled sweep per response); here
every figure is held to python-control's ``step_info`` (overshoot, rise and settling
time, whose definitions ours follow) and to correctly rounded sums (``math.fsum``) of
the integrals as the module docstring defines them.
"""

import math

import control
import numpy as np
import pytest

from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.metrics import batch_step_metrics, step_metrics
from pneusid.pfc import design_pfc
from pneusid.simulate import pfco_batch
from pneusid.tuning import tune_grid

# Ours are pairwise sums of 1800 terms (numpy's order): far within 1e-12 of the exact sum.
SUM_RTOL = 1e-12


@pytest.fixture(scope="module")
def grid():
    df = tune_grid(PAPER_EQ1)
    d = design_pfc(PAPER_EQ1, lam=0.5, n1=1)  # the realisation the grid simulates
    n = d.A.shape[0]
    rows = df.index[df["authority"]].to_numpy()
    K = df.loc[rows, [f"K_{i + 1}" for i in range(n)]].to_numpy()
    N = int(round(df.attrs["duration_s"] / df.attrs["ts_s"]))
    run = pfco_batch(d.A, d.B, d.C, K, df.loc[rows, "beta"].to_numpy(), np.array(df.attrs["observer_Kob"]),
                     np.full(N, df.attrs["step_mm"]), ts_s=df.attrs["ts_s"], u_limit=df.attrs["u_limit"])
    return df.loc[rows], run


def test_the_whole_grid_is_measured(grid):
    df, run = grid
    assert len(df) > 500 and run.position_mm.shape == (len(df), 1800)


def test_overshoot_rise_and_settling_are_step_info_s(grid):
    df, run = grid
    t, step = run.time_s, 100.0
    for k, (y, rise, settle, over) in enumerate(zip(run.position_mm, df["rise_time_s"], df["settling_time_s"],
                                                     df["overshoot_percent"])):
        if not (np.isfinite(rise) and np.isfinite(settle)):
            continue  # step_info has no figure for a run that never rose or settled
        ref = control.step_info(y, T=t, yfinal=step)
        assert rise == pytest.approx(ref["RiseTime"], abs=1e-12), k
        assert settle == pytest.approx(ref["SettlingTime"], abs=1e-12), k
        assert over == pytest.approx(ref["Overshoot"], abs=1e-9), k
    assert np.isfinite(df["settling_time_s"]).sum() > 400


def test_integrals_are_correctly_rounded_sums_to_round_off(grid):
    df, run = grid
    t = run.time_s
    dt = np.append(np.diff(t), t[-1] - t[-2])
    for k, (y, u) in enumerate(zip(run.position_mm, run.u_pwm)):
        e = 100.0 - y
        assert df["iae_mm_s"].iloc[k] == pytest.approx(math.fsum(np.abs(e) * dt), rel=SUM_RTOL), k
        assert df["ise"].iloc[k] == pytest.approx(math.fsum(e * e * dt), rel=SUM_RTOL), k
        assert df["control_effort"].iloc[k] == pytest.approx(math.fsum(np.abs(u) * dt), rel=SUM_RTOL), k
        assert df["peak_abs_u"].iloc[k] == np.abs(u).max()
        settle = df["settling_time_s"].iloc[k]
        if np.isfinite(settle):  # the samples from the settling sample on
            s = int(round((settle - t[0]) / (t[1] - t[0])))
            tail = u[s:]
            assert df["u_sign_changes_settled"].iloc[k] == np.count_nonzero(tail[1:] * tail[:-1] < 0), k
            assert df["u_rms_settled_pwm"].iloc[k] == pytest.approx(
                math.sqrt(math.fsum(tail * tail) / tail.size), rel=SUM_RTOL), k
        else:
            assert np.isnan(df["u_rms_settled_pwm"].iloc[k])


def test_a_response_measures_the_same_alone_and_in_any_batch(grid):
    df, run = grid
    t, y, u = run.time_s, run.position_mm, run.u_pwm
    whole = batch_step_metrics(t, y, r_final=100.0, u=u).as_dict()
    rev = batch_step_metrics(t, y[::-1], r_final=100.0, u=u[::-1]).as_dict()
    for k in (0, 7, len(df) - 1):
        alone = step_metrics(t, y[k], r_final=100.0, u=u[k]).as_dict()
        for f, value in alone.items():
            np.testing.assert_array_equal(whole[f][k], value)
            np.testing.assert_array_equal(rev[f][len(df) - 1 - k], value)
            np.testing.assert_array_equal(df[f].iloc[k], value)


@pytest.mark.parametrize("n", [1, 7, 8, 9, 127, 128, 129, 1000, 1799, 1800, 4097])
def test_the_sweep_sums_as_np_sum_does_bit_for_bit(n):
    from pneusid.metrics import _pairwise_sum

    x = np.random.default_rng(n).normal(size=n) * np.exp(np.random.default_rng(n + 1).normal(size=n) * 5)
    assert _pairwise_sum(x, n) == np.sum(x)
