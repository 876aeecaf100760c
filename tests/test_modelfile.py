"""Tests of pneusid.ident.modelfile: round trips, schema, format errors naming the field."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
import scipy.signal

from pneusid._files import sha256_of
from pneusid.errors import ModelFormatError, ParameterError, ParameterTypeError
from pneusid.model import PolynomialModel
from pneusid.ident import arx
from pneusid.ident.modelfile import PAPER_EQ1, ModelFile, model_to_dict, read_model, write_model


@pytest.fixture
def fitted():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(800)
    a, b = [1.0, -1.5, 0.7], [0.0, 1.0, 0.5]
    y = scipy.signal.lfilter(b, a, u) + scipy.signal.lfilter([1.0], a, 0.1 * rng.standard_normal(800))
    return arx(u, y, 2, 2, 1, 0.01, split=0.6)


def test_round_trip_arx_result(tmp_path, fitted):
    log = tmp_path / "run.csv"
    log.write_text("not really a log, but hashed\n")
    p = write_model(tmp_path / "m.json", fitted, logs=[log])
    m = read_model(p)
    np.testing.assert_array_equal(m.a, fitted.a)
    np.testing.assert_array_equal(m.b, fitted.b)
    assert (m.na, m.nb, m.nk, m.ts_s) == (2, 2, 1, 0.01)
    assert m.input_unit == "PWM counts" and m.output_unit == "mm"
    # every figure named for its data
    assert m.figures["validation_fit_percent"] == fitted.validation.fit_percent
    assert m.figures["validation_loss"] == fitted.validation.criteria.loss
    assert m.figures["estimation_fit_percent"] == fitted.estimation.fit_percent
    assert m.figures["estimation_aic"] == fitted.aic  # the API's .aic is the estimation data's
    assert "fit_percent" not in m.figures and "aic" not in m.figures
    assert m.fit_percent == fitted.validation.fit_percent
    assert m.provenance["logs"] == [{"file": "run.csv", "sha256": sha256_of(log), "role": "estimation"}]
    assert "created" in m.provenance and "pneusid_version" in m.provenance
    assert m.verdict.status == fitted.verdict.status and m.verdict.reasons == fitted.verdict.reasons
    assert m.parameters["names"] == fitted.parameter_names
    np.testing.assert_array_equal(m.parameters["std"], fitted.std_errors)
    doc = json.loads(p.read_text())
    assert doc["format"] == "pneusid-model" and doc["version"] == 2
    assert set(doc) == {"format", "version", "structure", "a", "b", "ts_s", "units", "orders", "integrator",
                        "output_error", "offsets", "parameters", "figures", "verdict", "provenance"}


def test_every_structure_round_trips_with_its_offsets_map_and_verdict(tmp_path):
    from pneusid.ident.block_oriented import hammerstein
    from pneusid.ident.polynomial_narx import narx
    from pneusid.ident.output_error import oe

    rng = np.random.default_rng(3)
    u = np.repeat(rng.choice([-255.0, -120.0, 0.0, 120.0, 255.0], 240), 10)
    v = np.where(u < 0, 1.3 * u, u)
    y = 60.0 + np.cumsum(scipy.signal.lfilter([0.0, 0.003], [1.0, -0.6], v)) + 0.01 * rng.standard_normal(u.size)
    half = u.size // 2
    kw = dict(validation=(u[half:], y[half:]))
    results = {
        "arx-integrator": arx(u[:half], y[:half], 1, 1, 1, 0.01, integrator=True, intercept=True, **kw),
        "oe": oe(u[:half], y[:half], 1, 1, 1, 0.01, integrator=True, **kw),
        "hammerstein": hammerstein(u[:half], y[:half], 1, 1, 1, 0.01, integrator=True, **kw),
        "narx": narx(u[:half], y[:half], 0.01, degree=2, **kw),
    }
    for name, res in results.items():
        m = read_model(write_model(tmp_path / f"{name}.json", res))
        assert m.structure == name == res.structure
        np.testing.assert_array_equal(m.a, res.a)
        np.testing.assert_array_equal(m.b, res.b)
        assert (m.offsets.u0, m.offsets.y0) == (res.offsets.u0, res.offsets.y0)
        assert m.integrator == res.integrator and m.output_error == res.output_error
        assert m.verdict.status == res.verdict.status
        assert m.verdict.checks["stability"].passed == res.verdict.checks["stability"].passed
        assert m.figures["validation_fit_percent"] == res.validation.fit_percent
    h = read_model(tmp_path / "hammerstein.json")
    assert h.nonlinearity == results["hammerstein"].nonlinearity
    assert h.nonlinearity.gain_negative == pytest.approx(1.3, rel=0.01)
    n = read_model(tmp_path / "narx.json")
    assert n.narx["terms"] == list(results["narx"].terms)
    assert n.narx["coefficients"] == results["narx"].parameters.tolist()


def test_version_1_files_still_read(tmp_path):
    doc = {"format": "pneusid-model", "version": 1, "a": [1.0, -0.5], "b": [0.0, 2.0], "ts_s": 0.01,
           "units": {"input": "PWM counts", "output": "mm"}, "structure": {"na": 1, "nb": 1, "nk": 1},
           "figures": {"fit_percent": 88.0}, "provenance": {"source": "an old pneusid"}}
    p = tmp_path / "old.json"
    p.write_text(json.dumps(doc))
    m = read_model(p)
    assert m.structure == "arx" and (m.na, m.nb, m.nk) == (1, 1, 1) and m.b.tolist() == [0.0, 2.0]
    assert m.verdict.status == "unknown" and "carries no verdict" in m.verdict.reasons[0]
    assert (m.offsets.u0, m.offsets.y0) == (0.0, 0.0) and not m.integrator
    # written again, it is a version-2 file
    assert json.loads(write_model(tmp_path / "new.json", m).read_text())["version"] == 2


def test_transfer_function_equals_arx_model(fitted, tmp_path):
    m = read_model(write_model(tmp_path / "m.json", fitted))
    tf = m.transfer_function()
    assert tf.dt == 0.01
    theirs = fitted.transfer_function()
    np.testing.assert_allclose(np.sort_complex(tf.poles()), np.sort_complex(theirs.poles()), atol=1e-12)
    np.testing.assert_allclose(np.sort_complex(tf.zeros()), np.sort_complex(theirs.zeros()), atol=1e-12)
    assert control.dcgain(tf) == pytest.approx(control.dcgain(theirs))
    # the file holds the fitted model's polynomials exactly
    assert np.array_equal(m.model.a, fitted.model.a) and np.array_equal(m.model.b, fitted.model.b)


def test_paper_eq1_matches_spec_poles_and_zeros(tmp_path):
    tf = PAPER_EQ1.transfer_function()
    # SPEC §2: poles 0.9987, 0.7113, 0.2220; zeros -0.7323, 0.3764
    np.testing.assert_allclose(np.sort(tf.poles().real), [0.2220, 0.7113, 0.9987], atol=1e-4)
    np.testing.assert_allclose(np.sort(tf.zeros().real), [-0.7323, 0.3764], atol=1e-4)
    assert PAPER_EQ1.provenance == {"source": "Osman et al. 2015, eq. (1)"}
    back = read_model(write_model(tmp_path / "eq1.json", PAPER_EQ1))
    np.testing.assert_array_equal(back.a, PAPER_EQ1.a)
    assert back.provenance["source"] == "Osman et al. 2015, eq. (1)"


def test_mapping_of_fields_and_refuse_overwrite(tmp_path):
    p = write_model(tmp_path / "m.json", {"a": [1, -0.5], "b": [0, 0, 2.0], "ts_s": 0.1})
    m = read_model(p)
    assert (m.na, m.nb, m.nk) == (1, 1, 2)
    with pytest.raises(FileExistsError, match=r"m\.json: refusing to overwrite"):
        write_model(p, m, overwrite=False)
    with pytest.raises(ModelFormatError, match=r"missing \['ts_s'\]"):
        model_to_dict({"a": [1, -0.5], "b": [0, 1]})
    with pytest.raises(ParameterTypeError, match=r"identification result \(ArxResult, OeResult, ...\), a ModelFile, a PolynomialModel or a mapping.*\(list\)"):
        write_model(tmp_path / "x.json", [1, 2, 3])
    # a bare PolynomialModel is written with its own structure
    back = read_model(write_model(tmp_path / "p.json", PolynomialModel([1, -0.5], [0, 0, 2.0], 0.1)))
    assert (back.na, back.nb, back.nk) == (1, 1, 2) and back.ts_s == 0.1


def _good_doc():
    return model_to_dict(PAPER_EQ1)


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d.update(format="other"), r"\$\.format: expected 'pneusid-model'"),
        (lambda d: d.update(version=3), r"\$\.version: unsupported model format version 3 \(this pneusid reads versions 1 and 2\)"),
        (lambda d: d.pop("ts_s"), r"'ts_s' is a required property"),
        (lambda d: d.update(ts_s=-1), r"field 'ts_s'"),
        (lambda d: d["a"].__setitem__(0, 2.0), r"field 'a/0'"),
        (lambda d: d["b"].__setitem__(1, "x"), r"field 'b/1'"),
        (lambda d: d["orders"].update(na=2), r"field 'a' has 4 coefficients; orders na=2 needs 3"),
        (lambda d: d["orders"].update(nk=2, nb=2), r"field 'b' must start with nk=2 zeros"),
        (lambda d: d.update(structure="armax"), r"field 'structure'"),
        (lambda d: d.update(integrator=True), r"field 'a' has 4 coefficients; orders na=3 with an integrator needs 5"),
        (lambda d: (d.update(integrator=True), d["orders"].update(na=2)), r"integrator=True needs a pole at z = 1"),
        (lambda d: d.update(nonlinearity={"deadband_positive": 0, "deadband_negative": 0, "gain_positive": 1,
                                          "gain_negative": 1}), r"'nonlinearity' belongs to .* 'hammerstein'"),
        (lambda d: d.update(verdict={"status": "maybe", "reasons": [], "checks": {}}), r"field 'verdict/status'"),
        (lambda d: d["offsets"].pop("u0"), r"field 'offsets'.*'u0' is a required"),
        (lambda d: d["units"].pop("output"), r"field 'units'.*'output' is a required"),
        (lambda d: d.update(extra=1), r"Additional properties"),
        (lambda d: d["figures"].update(bad=[1, 2]), r"field 'figures/bad'"),
        (lambda d: d["provenance"].update(logs=[{"file": "x.csv", "sha256": "nothex"}]),
         r"field 'provenance/logs/0/sha256'"),
    ],
)
def test_bad_files_name_file_and_field(tmp_path, mutate, match):
    doc = _good_doc()
    mutate(doc)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(ModelFormatError, match=match) as info:
        read_model(p)
    assert str(p) in str(info.value)


def test_not_json_missing_and_write_validation(tmp_path):
    p = tmp_path / "m.json"
    p.write_text("{not json")
    with pytest.raises(ModelFormatError, match=rf"{p}: not valid JSON \(line 1"):
        read_model(p)
    with pytest.raises(ModelFormatError, match="model file not found"):
        read_model(tmp_path / "nope.json")
    p.write_text("[1, 2]")
    with pytest.raises(ModelFormatError, match="expected a JSON object"):
        read_model(p)
    # a ModelFile cannot even hold a bad sample time (its PolynomialModel refuses it) ...
    with pytest.raises(ParameterError, match="ts_s must be a finite number > 0; got 0.0"):
        ModelFile(model=PolynomialModel([1.0, -0.5], [0.0, 1.0], 0.0))
    # ... and fields given as a mapping meet the schema before anything is written
    bad = {"a": [1.0, -0.5], "b": [0.0, 1.0], "ts_s": 0.0}
    with pytest.raises(ModelFormatError, match=r"being written.*field 'ts_s'"):
        write_model(tmp_path / "w.json", bad)
    assert not (tmp_path / "w.json").exists()
