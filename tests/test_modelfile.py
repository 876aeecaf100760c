"""Tests of pneusid.modelfile: round trips, schema, format errors naming the field."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
import scipy.signal

from pneusid._files import sha256_of
from pneusid.errors import ModelFormatError, ParameterError, ParameterTypeError
from pneusid.model import PolynomialModel
from pneusid.identify import arx
from pneusid.modelfile import PAPER_EQ1, ModelFile, model_to_dict, read_model, write_model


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
    assert m.figures["fit_percent"] == fitted.validation.fit_percent
    assert m.figures["loss"] == fitted.validation.criteria.loss
    assert m.figures["data"] == "validation"
    assert m.provenance["logs"] == [{"file": "run.csv", "sha256": sha256_of(log), "role": "estimation"}]
    assert "created" in m.provenance and "pneusid_version" in m.provenance
    doc = json.loads(p.read_text())
    assert doc["format"] == "pneusid-model" and doc["version"] == 1
    assert set(doc) == {"format", "version", "a", "b", "ts_s", "units", "structure", "figures", "provenance"}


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
    with pytest.raises(ParameterTypeError, match=r"ArxResult, a ModelFile, a PolynomialModel or a mapping.*\(list\)"):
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
        (lambda d: d.update(version=2), r"\$\.version: unsupported model format version 2 \(this pneusid reads version 1\)"),
        (lambda d: d.pop("ts_s"), r"'ts_s' is a required property"),
        (lambda d: d.update(ts_s=-1), r"field 'ts_s'"),
        (lambda d: d["a"].__setitem__(0, 2.0), r"field 'a/0'"),
        (lambda d: d["b"].__setitem__(1, "x"), r"field 'b/1'"),
        (lambda d: d["structure"].update(na=2), r"field 'a' has 4 coefficients; structure na=2"),
        (lambda d: d["structure"].update(nk=2, nb=2), r"field 'b' must start with nk=2 zeros"),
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
