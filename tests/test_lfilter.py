"""pneusid._lfilter.lfilter against scipy.signal.lfilter, the function it stands in for."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import scipy.signal

from pneusid._lfilter import lfilter

FILTERS = {
    "first order": ([0.0, 0.5], [1.0, -0.5]),
    "integrating ARX(3,3,1)": ([0.0, 0.0012, 0.0005, -0.0003], np.convolve([1.0, -1.0], [1.0, -0.93, 0.16])),
    "unstable": ([1.0], [1.0, -1.001]),
    "FIR": ([0.2, 0.3, 0.5], [1.0]),
    "a0 != 1, long b": ([0.1, 0.2, 0.3, 0.4, 0.5], [2.0, -1.0]),
    "long a, short b": ([1.0], [1.0, -0.5, 0.2, -0.1, 0.05]),
}


@pytest.mark.parametrize("name", FILTERS)
@pytest.mark.parametrize("n", [1, 3, 500])
def test_equals_scipy_without_state(name, n):
    b, a = FILTERS[name]
    x = np.random.default_rng(n).normal(size=n)
    expected = scipy.signal.lfilter(b, a, x)
    np.testing.assert_allclose(lfilter(b, a, x), expected, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("name", FILTERS)
@pytest.mark.parametrize("n", [1, 2, 7, 500])
def test_equals_scipy_with_state(name, n):
    b, a = FILTERS[name]
    m = max(len(a), len(b)) - 1
    if m == 0:
        pytest.skip("a static gain has no state")
    rng = np.random.default_rng(100 + n)
    x, zi = rng.normal(size=n), rng.normal(size=m)
    y_ref, zf_ref = scipy.signal.lfilter(b, a, x, zi=zi)
    y, zf = lfilter(b, a, x, zi=zi)
    np.testing.assert_allclose(y, y_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(zf, zf_ref, rtol=1e-10, atol=1e-12)


def test_chunks_chain_like_one_run():
    """Filtering in two pieces with the state carried over equals one run (scipy's contract)."""
    b, a = FILTERS["integrating ARX(3,3,1)"]
    x = np.random.default_rng(5).normal(size=1000)
    zi = np.zeros(max(len(a), len(b)) - 1)
    y1, z = lfilter(b, a, x[:400], zi=zi)
    y2, _ = lfilter(b, a, x[400:], zi=z)
    np.testing.assert_allclose(np.concatenate([y1, y2]), lfilter(b, a, x), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name", FILTERS)
def test_empty_signal(name):
    b, a = FILTERS[name]
    assert lfilter(b, a, np.zeros(0)).shape == (0,)


def test_wrong_state_length_is_named():
    with pytest.raises(ValueError, match="zi must have length 1; got 2"):
        lfilter([1.0], [1.0, -0.5], [1.0], zi=[0.0, 0.0])


def test_identify_command_path_does_not_import_scipy_signal(tmp_path):
    """Why the module exists: `pneusid identify` on a rig log answers without scipy.signal."""
    from pathlib import Path

    log = Path(__file__).resolve().parents[1] / "data" / "experiments" / "identification_0kg_horizontal_rig2.csv"
    code = (
        "import sys\n"
        "from pneusid.cli import main\n"
        f"sys.argv = ['pneusid', 'identify', {str(log)!r}, '--na', '3', '--nb', '3', '--nk', '1',"
        f" '-o', {str(tmp_path / 'm.json')!r}]\n"
        "try:\n    main()\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
        "print('scipy.signal' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False", out.stdout + out.stderr
