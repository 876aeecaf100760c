"""Tests of ``pneusid design`` through pneusid.cli.main."""

import json
import re

import numpy as np
import pytest

from pneusid.cli import main
from pneusid.gains import read_gains
from pneusid.ident.modelfile import PAPER_EQ1, write_model
from pneusid.observer import design_observer
from pneusid.pfc import design_pfc


@pytest.fixture
def model_json(tmp_path):
    return write_model(tmp_path / "model.json", PAPER_EQ1)


def test_design_writes_gains_and_prints_them(tmp_path, model_json, capsys):
    out = tmp_path / "gains.json"
    rc = main(["design", "--model", str(model_json), "--lam", "0.95", "--n1", "2", "-o", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    assert f"beta = {d.beta:.6g}" in text
    assert f"K = [{', '.join(f'{v:.6g}' for v in d.K)}]" in text
    assert "observer poles eig(A - Kob C) = 0.05, 0.04, 0.001" in text
    g = read_gains(out)
    assert np.array_equal(g.design.K, d.K) and g.design.beta == d.beta
    # relative to the gains file (issue 10 §4: no absolute machine path)
    assert g.provenance["model_file"]["file"] == "model.json" and str(tmp_path) not in out.read_text()
    np.testing.assert_allclose(np.sort(g.observer.poles), [0.001, 0.04, 0.05], atol=1e-9)


def test_design_json_output(model_json, capsys):
    rc = main(["design", "--model", str(model_json), "--lam", "0.8", "--n1", "3", "--n2", "6",
               "--observer-poles", "0.2", "0.1", "0.05", "--form", "reachable", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    d = design_pfc(PAPER_EQ1, lam=0.8, n1=3, n2=6, form="reachable")
    o = design_observer(d.A, d.C, [0.2, 0.1, 0.05])
    assert doc["K"] == d.K.tolist() and doc["beta"] == d.beta and doc["n2"] == 6
    assert doc["Kob"] == o.Kob.tolist() and doc["gains_file"] is None
    np.testing.assert_allclose([p[0] for p in doc["closed_loop_poles"]], d.closed_loop_poles)


@pytest.mark.parametrize(
    "extra, match",
    [
        # the message names the option as typed (issue 8), not the library's argument
        (["--lam", "1.5", "--n1", "2"], r"--lam must be a finite number > 0 and < 1; got 1\.5"),
        (["--lam", "0.9", "--n1", "0"], r"--n1 must be an integer >= 1 and <= 500; got 0"),
        (["--lam", "0.9", "--n1", "2", "--observer-poles", "0.1", "1.1", "0.2"],
         r"--observer-poles must lie strictly inside the unit circle \(\|p\| < 1\); got 1\.1"),
        (["--lam", "0.9", "--n1", "2", "--observer-poles", "0.1", "0.2"],
         r"--observer-poles must hold 3 poles, one per state of the model; got 2"),
    ],
)
def test_design_bad_parameters_exit_2(model_json, capsys, extra, match):
    rc = main(["design", "--model", str(model_json), *extra])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("pneusid design: error:")
    assert re.search(match, err), err


@pytest.mark.parametrize(
    "mutation, match",
    [
        (lambda d: d.update(version=99), "version"),
        (lambda d: d.update(format="pneusid-gains"), "format"),
        (lambda d: d.pop("a"), "'a'"),
    ],
)
def test_design_bad_model_json(tmp_path, model_json, capsys, mutation, match):
    doc = json.loads(model_json.read_text())
    mutation(doc)
    bad = tmp_path / "bad_model.json"
    bad.write_text(json.dumps(doc))
    rc = main(["design", "--model", str(bad), "--lam", "0.9", "--n1", "2", "-o", str(tmp_path / "g.json")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "bad_model.json" in err and match in err
    assert not (tmp_path / "g.json").exists()


def test_design_missing_model(tmp_path, capsys):
    rc = main(["design", "--model", str(tmp_path / "nope.json"), "--lam", "0.9", "--n1", "2"])
    assert rc == 2
    assert "nope.json" in capsys.readouterr().err


# ----------------------------------------------------------- offset-free PFC-O (issue 12)
def test_design_disturbance_observer_writes_an_offset_free_gains_file(tmp_path, model_json, capsys):
    from pneusid.observer import design_disturbance_observer

    out = tmp_path / "gains.json"
    rc = main(["design", "--model", str(model_json), "--lam", "0.95", "--n1", "2", "--disturbance-observer",
               "--disturbance-pole", "0.9", "--hold-band", "0.2", "-o", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert text.startswith("offset-free PFC-O design for")
    assert "disturbance pole requested 0.9" in text and "hold band: valves shut while |r - y| < 0.2 mm" in text
    g = read_gains(out)
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    o = design_disturbance_observer(d.A, d.B, d.C, [0.05, 0.04, 0.001], 0.9)
    assert g.offset_free and g.hold_band_mm == 0.2 and g.compensation is None
    np.testing.assert_array_equal(g.observer.Kob, o.Kob)
    assert g.controller().disturbance


def test_design_input_compensation_from_a_hammerstein_model(tmp_path, capsys):
    from pneusid.model import InputNonlinearity, Offsets, PolynomialModel

    m = PolynomialModel(a=PAPER_EQ1.a, b=PAPER_EQ1.b, ts_s=0.01, structure="hammerstein",
                        offsets=Offsets(u0=3.0), nonlinearity=InputNonlinearity(deadband_positive=5.0,
                                                                                   gain_negative=1.2))
    path = write_model(tmp_path / "ham.json", m)
    out = tmp_path / "gains.json"
    assert main(["design", "--model", str(path), "--lam", "0.95", "--n1", "2", "--disturbance-observer",
                 "--input-compensation", "-o", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["disturbance_observer"] is True
    assert doc["input_compensation"] == {"u0_pwm": 3.0, "nonlinearity": {
        "deadband_positive": 5.0, "deadband_negative": 0.0, "gain_positive": 1.0, "gain_negative": 1.2}}
    g = read_gains(out)
    assert g.compensation.u0_pwm == 3.0 and g.compensation.nonlinearity.gain_negative == 1.2


@pytest.mark.parametrize("extra, message", [
    (["--disturbance-pole", "0.9"], r"--disturbance-pole needs --disturbance-observer"),
    (["--disturbance-observer", "--disturbance-pole", "1.0"], r"--disturbance-pole must be .*< 1"),
    (["--disturbance-observer", "--disturbance-pole", "-0.5"], r"--disturbance-pole must be .*>= 0"),
    (["--hold-band", "-1"], r"--hold-band must be .*>= 0"),
])
def test_design_offset_free_bad_options_name_the_option(model_json, capsys, extra, message):
    rc = main(["design", "--model", str(model_json), "--lam", "0.95", "--n1", "2", *extra])
    assert rc == 2
    assert re.search(message, capsys.readouterr().err)


# ----------------------------------------------------------- λ checked once, at the edge
def test_a_bad_lam_names_the_option_typed_and_the_library_argument(model_json, capsys):
    from pneusid.errors import ParameterError, ParameterTypeError

    for bad in ("0", "1", "-0.5", "nan"):
        assert main(["design", "--model", str(model_json), "--lam", bad, "--n1", "2"]) == 2
        err = capsys.readouterr().err
        assert re.search(r"^pneusid design: error: --lam must be a finite number > 0 and < 1; got ", err), err
    # the library's own edge names its keyword
    with pytest.raises(ParameterError, match=r"^lam must be a finite number > 0 and < 1; got 1\.0$"):
        design_pfc(PAPER_EQ1, lam=1.0, n1=2)
    with pytest.raises(ParameterTypeError, match=r"^lam must be a real number; got '0\.9' \(str\)$"):
        design_pfc(PAPER_EQ1, lam="0.9", n1=2)


def test_lam_is_checked_once_from_pneusid_design_to_the_c_header(tmp_path, model_json, capsys):
    # design -> gains file -> C header: one check of λ (design_pfc's), none by the CLI, build_gains,
    # write_gains or codegen; the gains file read back is the header's own edge (its schema)
    from unittest import mock

    import pneusid.pfc

    gains, header = tmp_path / "gains.json", tmp_path / "pfco.h"
    with mock.patch.object(pneusid.pfc, "lam_value", wraps=pneusid.pfc.lam_value) as check:
        assert main(["design", "--model", str(model_json), "--lam", "0.95", "--n1", "2", "-o", str(gains)]) == 0
        assert check.call_count == 1 and check.call_args.args == (0.95,)
        assert main(["codegen", "--gains", str(gains), "-o", str(header)]) == 0
        assert check.call_count == 1
    assert "0.95" in gains.read_text() and header.is_file()


def test_option_names_renames_only_the_mapped_argument():
    from pneusid.cli._common import option_names
    from pneusid.errors import ParameterError, ParameterTypeError

    with pytest.raises(ParameterTypeError, match=r"^--lam must be a real number"):
        with option_names(lam="--lam"):
            raise ParameterTypeError("lam must be a real number; got '1' (str)")
    with pytest.raises(ParameterError, match=r"^--lam-values\[2\] must be"):
        with option_names(lam_values="--lam-values"):
            raise ParameterError("lam_values[2] must be a finite number > 0 and < 1; got 1.0")
    with pytest.raises(ParameterError, match=r"^lam_tolerance must be"):  # another argument: as raised
        with option_names(lam="--lam"):
            raise ParameterError("lam_tolerance must be a finite number > 0; got 0.0")
