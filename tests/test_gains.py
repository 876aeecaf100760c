"""Tests of the gains JSON: schema, exact round trip, provenance, bad files."""

import dataclasses
import json
import warnings

import control
import jsonschema
import numpy as np
import pytest

from pneusid import __version__
from pneusid._files import sha256_of
from pneusid.controllers import PFCOController
from pneusid.errors import GainsFormatError, ParameterError, ParameterTypeError, SensorFaultWarning
from pneusid.gains import Gains, build_gains, gains_schema, read_gains, write_gains
from pneusid.model import PolynomialModel
from pneusid.ident.modelfile import ModelFile
from pneusid.observer import ObserverDesign, design_observer
from pneusid.pfc import PfcDesign

EQ1_A = [1, -1.932, 1.09, -0.1577]
EQ1_B = [0, 0.001269, 0.0004517, -0.0003498]
EQ1 = control.tf(EQ1_B, EQ1_A, 0.01)


@pytest.fixture
def gains_file(tmp_path, design, observer):
    log = tmp_path / "run1.csv"
    log.write_text("time_s,u_pwm\n0,0\n")
    return write_gains(tmp_path / "gains.json",
                       build_gains(design, observer, model=EQ1, provenance={"logs": [log], "source": "test"}))


def _trajectory(controller, design, n=700, seed=0):
    """Outputs of `controller` on the model with noise and a setpoint profile."""
    rng = np.random.default_rng(seed)
    A, B, C = design.A, design.B, design.C
    x = np.zeros(3)
    r = np.where(np.arange(n) < n // 2, 100.0, 30.0)
    out = []
    for k in range(n):
        y = C @ x + rng.normal(scale=0.05)
        u = controller.step(y, r[k])
        out.append(u)
        x = A @ x + 1.1 * B * u  # mismatch: the observer works for its living
    return np.array(out)


def test_round_trip_controller_is_exactly_equal(gains_file, design, observer):
    g = read_gains(gains_file)
    original = PFCOController(design, observer)
    rebuilt = g.controller()
    u0, u1 = _trajectory(original, design), _trajectory(rebuilt, design)
    assert np.any(np.abs(u0) == 255.0) and np.any(np.abs(u0) < 255.0)
    assert np.array_equal(u0, u1)  # exact, not approximately
    assert np.array_equal(original.state, rebuilt.state)


def test_round_trip_fields_are_exact(gains_file, design, observer):
    g = read_gains(gains_file)
    # composed of the design objects themselves, every field bit for bit
    assert isinstance(g.design, PfcDesign) and isinstance(g.observer, ObserverDesign)
    assert isinstance(g.model, PolynomialModel)
    for f in dataclasses.fields(PfcDesign):
        np.testing.assert_array_equal(getattr(g.design, f.name), getattr(design, f.name), err_msg=f.name)
    for f in dataclasses.fields(ObserverDesign):
        np.testing.assert_array_equal(getattr(g.observer, f.name), getattr(observer, f.name), err_msg=f.name)
    assert g.design.n2 is None and g.design.ts_s == 0.01 and g.design.form == "observable"
    np.testing.assert_array_equal(g.model.a, EQ1_A)
    np.testing.assert_array_equal(g.model.b, EQ1_B)
    assert (g.model.input_unit, g.model.output_unit) == ("PWM counts", "mm") and g.model_source == "model"
    assert g.u_limit == 255.0
    doc = json.loads(gains_file.read_text())
    assert doc["saturation"] == {"u_min_pwm": -255.0, "u_max_pwm": 255.0}


def test_provenance(gains_file, tmp_path):
    g = read_gains(gains_file)
    prov = g.provenance
    # relative to the gains file's folder: no absolute machine path in the file (issue 10 §4)
    assert prov["logs"] == [{"file": "run1.csv", "sha256": sha256_of(tmp_path / "run1.csv")}]
    assert prov["pneusid_version"] == __version__ and prov["source"] == "test"
    assert prov["created"].endswith("Z") and prov["created"][:2] == "20"


def test_model_from_realisation_when_not_given(tmp_path, design, observer):
    p = write_gains(tmp_path / "g.json", build_gains(design, observer))
    g = read_gains(p)
    assert g.model_source == "realisation"
    np.testing.assert_allclose(g.model.a, EQ1_A, rtol=1e-12)
    np.testing.assert_allclose(g.model.b, EQ1_B, rtol=1e-9, atol=1e-15)


def test_modelfile_and_its_logs(tmp_path, design, observer):
    model = ModelFile(model=PolynomialModel(EQ1_A, EQ1_B, 0.01, output_unit="mm"),
                      provenance={"logs": [{"file": "ident.csv", "sha256": "ab" * 32}]})
    g = read_gains(write_gains(tmp_path / "g.json", build_gains(design, observer, model=model)))
    assert g.provenance["logs"] == [{"file": "ident.csv", "sha256": "ab" * 32}]
    assert np.array_equal(g.model.b, EQ1_B)

    class FakeModel:  # an object with a/b attributes is not a model (one as_model)
        a, b, ts_s = np.array(EQ1_A, float), np.array(EQ1_B, float), 0.01

    with pytest.raises(ParameterTypeError, match=r"model must be a pneusid PolynomialModel.*\(FakeModel\)"):
        write_gains(tmp_path / "h.json", build_gains(design, observer, model=FakeModel()))
    assert not (tmp_path / "h.json").exists()


def test_real_modelfile_provenance(tmp_path, design, observer):
    from pneusid.ident.modelfile import PAPER_EQ1, read_model, write_model

    log = tmp_path / "ident.csv"
    log.write_text("time_s,u_pwm\n0,0\n")
    model = read_model(write_model(tmp_path / "m.json", PAPER_EQ1, logs=[log]))
    g = read_gains(write_gains(tmp_path / "g.json",
                               build_gains(design, observer, model=model, provenance={"model_file": tmp_path / "m.json"})))
    assert [e["sha256"] for e in g.provenance["logs"]] == [sha256_of(log)]
    assert g.provenance["model_file"]["sha256"] == sha256_of(tmp_path / "m.json")
    assert np.array_equal(g.model.a, PAPER_EQ1.a) and np.array_equal(g.model.b, PAPER_EQ1.b)


def test_written_file_is_schema_valid_and_schema_is_valid(gains_file):
    schema = gains_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(json.loads(gains_file.read_text()), schema)


def test_sensor_fault_rule_travels(tmp_path, design, observer):
    g = read_gains(write_gains(tmp_path / "g.json", build_gains(design, observer, max_speed_mm_s=200.0)))
    c = g.controller()
    c.reset(position_mm=0.0)
    c.step(0.0, 10.0)
    with pytest.warns(SensorFaultWarning):
        assert c.step(2.5, 10.0) == 0.0  # > 200 mm/s * 0.01 s
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c.step(3.8, 10.0)  # two samples since the last good one: 4 mm allowed


def test_refuses_to_overwrite_when_asked(gains_file, design, observer):
    before = gains_file.read_bytes()
    with pytest.raises(FileExistsError, match=rf"{gains_file.name}: refusing to overwrite"):
        write_gains(gains_file, build_gains(design, observer), overwrite=False)
    assert gains_file.read_bytes() == before


# ---------------------------------------------------------------- bad files


def _mutate(path, fn):
    doc = json.loads(path.read_text())
    fn(doc)
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    "mutation, match",
    [
        (lambda d: d.update(version=4), r"\$\.version: unsupported gains format version 4 \(this pneusid reads versions 1, 2 and 3\)"),
        (lambda d: d.update(format="pneusid-model"), r"\$\.format: expected 'pneusid-gains'"),
        (lambda d: d["pfc"].update(lam=1.2), r"\$\.pfc\.lam: 1\.2 is greater than or equal to"),
        (lambda d: d["pfc"].pop("K"), r"\$\.pfc: 'K' is a required property"),
        (lambda d: d["pfc"].update(n1=2.5), r"\$\.pfc\.n1: 2\.5 is not of type 'integer'"),
        (lambda d: d["observer"]["Kob"].__setitem__(1, "x"), r"\$\.observer\.Kob\[1\]: 'x' is not of type 'number'"),
        (lambda d: d["provenance"]["logs"].append({"file": "a.csv", "sha256": "nothex"}),
         r"\$\.provenance\.logs\[1\]\.sha256: 'nothex' does not match"),
        (lambda d: d.update(extra=1), r"\$: Additional properties are not allowed \('extra'"),
        (lambda d: d["observer"].update(Kob=[1.0, 2.0]), r"\$\.observer\.Kob: expected 3 entries"),
        (lambda d: d["saturation"].update(u_min_pwm=-100.0), r"\$\.saturation: limits must be symmetric"),
        (lambda d: d["pfc"]["K"].__setitem__(0, 0.0), r"\$\.pfc\.closed_loop_poles: stored poles .* disagree"),
    ],
)
def test_bad_gains_file(gains_file, mutation, match):
    _mutate(gains_file, mutation)
    with pytest.raises(GainsFormatError, match=match) as info:
        read_gains(gains_file)
    assert str(gains_file) in str(info.value)


def test_not_json_and_nonfinite(tmp_path, gains_file):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(GainsFormatError, match=r"bad\.json: not valid JSON \(line 1"):
        read_gains(bad)
    text = gains_file.read_text()
    beta = json.loads(text)["pfc"]["beta"]
    gains_file.write_text(text.replace(f'"beta": {beta!r}', '"beta": NaN'))
    with pytest.raises(GainsFormatError, match="non-finite number NaN"):
        read_gains(gains_file)
    with pytest.raises(FileNotFoundError, match="missing.json"):
        read_gains(tmp_path / "missing.json")


def test_write_validates_too(tmp_path, design, observer):
    with pytest.raises(GainsFormatError, match=r"\$\.provenance: Additional properties are not allowed \('operator'"):
        write_gains(tmp_path / "g.json", build_gains(design, observer, provenance={"operator": "me"}))
    assert not (tmp_path / "g.json").exists()
    with pytest.raises(ParameterError, match=r"u_limit must be a finite number > 0 and <= 255; got -5\.0"):
        build_gains(design, observer, u_limit=-5.0)
    with pytest.raises(FileNotFoundError, match="provenance log"):
        write_gains(tmp_path / "g.json", build_gains(design, observer, provenance={"logs": [tmp_path / "nope.csv"]}))
    short = design_observer([[0.5]], [1.0], [0.1])
    with pytest.raises(GainsFormatError, match="observer gain has 1 entries; the design has 3"):
        write_gains(tmp_path / "g.json", build_gains(design, short))
    with pytest.raises(ParameterTypeError, match=r"u_limit must be a real number; got 'x' \(str\)"):
        write_gains(tmp_path / "g.json", build_gains(design, observer, u_limit="x"))
    with pytest.raises(ParameterTypeError, match="design must be a pneusid.pfc.PfcDesign"):
        write_gains(tmp_path / "g.json", build_gains({"K": [1.0]}, observer))


def test_a_gains_file_rewritten_from_what_it_read_is_the_same_document(gains_file, tmp_path):
    # the Gains object is the file: writing it again, as it is, gives the same JSON
    g = read_gains(gains_file)
    assert isinstance(g, Gains)
    again = write_gains(tmp_path / "again.json", g)
    a, b = json.loads(gains_file.read_text()), json.loads(again.read_text())
    for doc in (a, b):
        doc["provenance"].pop("created")
    assert a == b
