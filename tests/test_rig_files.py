"""Rig parameter files (rig.json) and the command lines that read and write them:
``pneusid rig calibrate``, ``pneusid simulate --rig``, ``pneusid run --rig``."""

from __future__ import annotations

import dataclasses
import json
import re

import jsonschema
import pytest

from pneusid.cli import main
from pneusid.errors import RigFileError
from pneusid.logs import write_log
from pneusid.rig import (
    PAPER_TWIN_FILE,
    SIMULATOR_VERSION,
    Rig,
    RigParameters,
    paper_twin,
    parameters_hash,
    read_rig,
    write_rig,
)
from pneusid._jsonschema import validator


def _doc(path):
    return json.loads(path.read_text())


# ------------------------------------------------------------------ files
class TestRigFile:
    def test_round_trip_bit_for_bit(self, tmp_path):
        params = RigParameters(coulomb_friction_n=7.123456789012345, payload_friction_n_per_n=0.3, substeps=12)
        path = write_rig(tmp_path / "rig.json", params, provenance={"notes": "by hand"})
        back = read_rig(path)
        assert back.parameters == params and isinstance(back.parameters.substeps, int)
        assert back.simulator_version == SIMULATOR_VERSION and back.calibration is None
        assert back.provenance["notes"] == "by hand" and back.path == path
        doc = _doc(path)
        assert doc["parameters_hash"] == parameters_hash(params)
        assert Rig.from_file(path, seed=3).params == params

    def test_schema_lists_exactly_the_fields(self):
        schema = validator("rig.schema.json").schema
        props = schema["properties"]["parameters"]["properties"]
        fields = {f.name: f.type for f in dataclasses.fields(RigParameters)}
        assert set(props) == set(fields)
        for name, spec in props.items():
            assert spec["type"] == ("integer" if name in ("daq_bits", "substeps") else "number"), name
        jsonschema.Draft202012Validator.check_schema(schema)

    def test_missing_fields_take_their_defaults(self, tmp_path):
        path = tmp_path / "partial.json"
        doc = _doc(write_rig(tmp_path / "full.json", RigParameters()))
        doc["parameters"] = {"dead_volume_cm3": 12.5}
        del doc["parameters_hash"]
        path.write_text(json.dumps(doc))
        assert read_rig(path).parameters == RigParameters(dead_volume_cm3=12.5)

    @pytest.mark.parametrize(
        "change, match",
        [
            (lambda d: d.update(format="pneusid-model"), r"\$.format: expected 'pneusid-rig'; got 'pneusid-model'"),
            (lambda d: d.update(version=2), r"\$.version: unsupported rig format version 2"),
            (lambda d: d["parameters"].update(bore=40.0), r"Additional properties are not allowed \('bore' was unexpected\)"),
            (lambda d: d["parameters"].update(substeps=10.5), r"\$.parameters.substeps: 10.5 is not of type 'integer'"),
            (lambda d: d["parameters"].update(dead_volume_cm3="10"), r"\$.parameters.dead_volume_cm3: '10' is not of type 'number'"),
            (lambda d: (d["parameters"].update(dead_volume_cm3=-1.0), d.pop("parameters_hash")),
             r"\$.parameters: RigParameters.dead_volume_cm3 must be a finite number > 0"),
            (lambda d: d["parameters"].update(dead_volume_cm3=11.0),
             r"\$.parameters_hash does not match the parameters \(were they edited by hand\? remove parameters_hash"),
            (lambda d: d.pop("provenance"), r"'provenance' is a required property"),
        ],
    )
    def test_bad_files_name_the_field(self, tmp_path, change, match):
        path = write_rig(tmp_path / "rig.json", RigParameters())
        doc = _doc(path)
        change(doc)
        path.write_text(json.dumps(doc))
        with pytest.raises(RigFileError, match=match):
            read_rig(path)

    def test_not_json_missing_and_other_version(self, tmp_path):
        bad = tmp_path / "bad.json"
        bad.write_text("{not json")
        with pytest.raises(RigFileError, match=r"bad.json: not valid JSON \(line 1, column 2"):
            read_rig(bad)
        with pytest.raises(FileNotFoundError, match=r"nope.json: rig file not found"):
            read_rig(tmp_path / "nope.json")
        doc = _doc(write_rig(tmp_path / "old.json", RigParameters()))
        doc["simulator_version"] = "pneusid.rig/1"
        (tmp_path / "old.json").write_text(json.dumps(doc))
        with pytest.warns(UserWarning, match=r"written for simulator pneusid.rig/1; this is pneusid.rig/2"):
            read_rig(tmp_path / "old.json")

    def test_write_refuses_what_is_not_a_parameter_set(self, tmp_path):
        with pytest.raises(TypeError, match="parameters must be a RigParameters or a calibration result; got dict"):
            write_rig(tmp_path / "x.json", {"bore_mm": 40.0})
        write_rig(tmp_path / "x.json", RigParameters())
        with pytest.raises(FileExistsError, match="refusing to overwrite"):
            write_rig(tmp_path / "x.json", RigParameters(), overwrite=False)

    def test_shipped_twin(self):
        twin = read_rig(PAPER_TWIN_FILE)
        assert twin.parameters == paper_twin()
        assert twin.simulator_version == SIMULATOR_VERSION
        cal = twin.calibration
        assert cal["mode"] == "step-indices" and "not to logs" in cal["description"]
        assert "the paper's PFC-O" in cal["conditions"]["controller"]
        # Every calibrated estimate is in the parameters, with a finite SD.
        for e in cal["estimates"]:
            assert getattr(twin.parameters, e["name"]) == e["estimate"]
            assert e["lower"] < e["estimate"] < e["upper"] and e["standard_deviation"] > 0
        assert len(cal["fit"]) == 14  # 7 paper-valued cases x (IAE, rise time)


# ------------------------------------------------------------------- CLI
@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """One short open-loop log of a twin with 12 N Coulomb friction, with its manifest."""
    folder = tmp_path_factory.mktemp("cli")
    truth = dataclasses.replace(RigParameters(), coulomb_friction_n=12.0)
    u = ([255.0] * 40 + [0.0] * 20 + [-255.0] * 40 + [0.0] * 20) * 4
    log = Rig(truth, seed=1).run(u, kind="identification", run_id="cli-log", position_mm=60.0)
    path = write_log(folder / log.entry.file, log.data, log.entry)
    return folder, path


class TestCalibrateCommand:
    def test_writes_a_rig_file_with_progress(self, logs, capsys, tmp_path):
        folder, path = logs
        out = tmp_path / "rig.json"  # never inside the data folder (the write guard of issue 8)
        assert main(["rig", "calibrate", str(path), "--params", "coulomb_friction_n",
                     "--bounds", "coulomb_friction_n=2:13", "-o", str(out)]) == 0
        text = capsys.readouterr().out
        assert "calibrate: start 1/1: cost" in text and ", iteration 1: cost" in text
        assert "coulomb_friction_n" in text and f"wrote {out}" in text
        rig = read_rig(out)
        assert rig.parameters.coulomb_friction_n == pytest.approx(12.0, rel=0.01)
        cal = rig.calibration
        assert cal["mode"] == "logs" and cal["data"][0]["file"] == "cli-log.csv"
        assert cal["estimates"][0]["lower"] == 2.0 and cal["estimates"][0]["upper"] == 13.0
        assert rig.provenance["source"] == "pneusid rig calibrate (logs)"

    @pytest.mark.parametrize(
        "args, message",
        [
            (["--params", "bore_mm"], r"'bore_mm' is not a calibratable RigParameters field; the calibratable fields are coulomb_friction_n, static_friction_n"),
            (["--params", "coulomb_friction_n", "--bounds", "coulomb_friction_n=9"], r"--bounds 'coulomb_friction_n=9': expected NAME=LO:HI"),
            (["--params", "coulomb_friction_n", "--bounds", "coulomb_friction_n=9:3"], r"bounds\['coulomb_friction_n'\] must satisfy lower < upper; got 9.0:3.0"),
            (["--params", "coulomb_friction_n", "--weight", "p1_mpa"], r"--weight 'p1_mpa': expected NAME=VALUE"),
            (["--params", "coulomb_friction_n", "--to-paper-tables"], r"give either LOG files or --to-paper-tables, not both"),
            (["--params", "coulomb_friction_n", "--gains", "g.json"], r"--gains applies to --to-paper-tables only"),
        ],
    )
    def test_bad_input_exits_2_naming_the_culprit(self, logs, capsys, tmp_path, args, message):
        _, path = logs
        folder = tmp_path  # outside the data folder, so only the named culprit can refuse
        assert main(["rig", "calibrate", str(path), *args, "-o", str(folder / "never.json")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("pneusid rig: error: ") and len(err.strip().splitlines()) == 1
        assert re.search(message, err), err
        assert not (folder / "never.json").exists()

    def test_a_file_that_is_not_a_log(self, tmp_path, capsys):
        notes = tmp_path / "notes.csv"
        notes.write_text("hello\n")
        assert main(["rig", "calibrate", str(notes), "--params", "coulomb_friction_n",
                     "-o", str(tmp_path / "r.json")]) == 2
        assert "notes.csv" in capsys.readouterr().err
        assert main(["rig", "calibrate", "--params", "coulomb_friction_n", "-o", str(tmp_path / "r.json")]) == 2
        assert "give the LOG files to calibrate on, or --to-paper-tables" in capsys.readouterr().err


@pytest.fixture(scope="module")
def gains(tmp_path_factory):
    """The paper's PFC-O as a gains file."""
    from pneusid.gains import build_gains, write_gains
    from pneusid.ident.modelfile import PAPER_EQ1
    from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
    from pneusid.pfc import design_pfc

    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    o = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    return write_gains(tmp_path_factory.mktemp("g") / "gains.json", build_gains(d, o, model=PAPER_EQ1))


class TestRigOption:
    def _iae(self, capsys, argv):
        assert main(argv) == 0
        return json.loads(capsys.readouterr().out)["metrics"]["iae_mm_s"]

    def test_simulate_uses_the_rig_file(self, gains, tmp_path, capsys):
        from pneusid.gains import read_gains
        from pneusid.metrics import step_metrics
        from pneusid.simulate import closed_loop, single_step

        slow = write_rig(tmp_path / "slow.json", dataclasses.replace(paper_twin(), inlet_conductance_dm3_s_bar=0.15))
        base = ["simulate", "--gains", str(gains), "--plant", "rig", "--json", "--duration", "3"]
        shipped = self._iae(capsys, base)
        mine = self._iae(capsys, base + ["--rig", str(slow)])
        # The same run done directly on Rig.from_file gives the printed figure.
        log = closed_loop(read_gains(gains).controller(), Rig.from_file(slow), single_step(100.0, duration_s=3.0))
        direct = step_metrics(log.time_s, log.position_mm, r_final=100.0, u=log.u_pwm).iae_mm_s
        assert mine == pytest.approx(direct, rel=1e-12)
        assert mine > 1.1 * shipped  # less inlet flow: slower rise, more error
        explicit = self._iae(capsys, base + ["--rig", str(PAPER_TWIN_FILE)])
        assert explicit == shipped  # the default is the shipped twin

    def test_simulate_rig_needs_the_rig_plant(self, gains, capsys):
        assert main(["simulate", "--gains", str(gains), "--rig", str(PAPER_TWIN_FILE)]) == 2
        err = capsys.readouterr().err
        assert f"--rig {PAPER_TWIN_FILE} needs --plant rig; got --plant model" in err

    def test_run_refuses_a_bad_rig_file_before_any_notebook(self, tmp_path, capsys):
        bad = tmp_path / "bad.json"
        bad.write_text("[]")
        assert main(["run", "--out", str(tmp_path / "rep"), "--rig", str(bad)]) == 2
        err = capsys.readouterr().err
        assert "bad.json: expected a JSON object; got list" in err
        assert not (tmp_path / "rep").exists()


def test_load_cases_run_the_rig_of_a_file_or_a_parameter_set(gains, tmp_path):
    from pneusid.errors import PneusidError
    from pneusid.loadcases import run_load_cases

    kw = dict(loads_kg=[5.0], orientations=["horizontal"], single_duration_s=2.0, profiles=("single-step",))
    by_file = run_load_cases(gains, rig=PAPER_TWIN_FILE, **kw)
    by_params = run_load_cases(gains, rig=paper_twin(), **kw)
    default = run_load_cases(gains, **kw)
    uncalibrated = run_load_cases(gains, rig=RigParameters(), **kw)
    assert by_file.table.equals(by_params.table)
    assert by_file.conditions["rig_file"] == str(PAPER_TWIN_FILE)
    assert by_params.conditions["rig_parameters_hash"] == parameters_hash(paper_twin())
    # no rig given: the shipped twin, as `pneusid simulate --plant rig` and the pipeline use
    assert default.table.equals(by_file.table)
    assert default.conditions["rig_parameters_hash"] == parameters_hash(paper_twin())
    assert not uncalibrated.table["iae_mm_s"].equals(by_file.table["iae_mm_s"])
    assert by_file.multistep.empty and list(by_file.runs) == [(5.0, "horizontal", "single-step")]
    log = by_file.runs[(5.0, "horizontal", "single-step")]
    assert log.entry.provenance.parameters_hash == parameters_hash(paper_twin())
    with pytest.raises(PneusidError, match=r"profiles must be one of 'single-step', 'multi-step'; got 'step'"):
        run_load_cases(gains, profiles=("step",), **{k: v for k, v in kw.items() if k != "profiles"})
    with pytest.raises(TypeError, match="rig must be a RigParameters or the path of a rig JSON file; got .* \\(dict\\)"):
        run_load_cases(gains, rig={"bore_mm": 40.0}, **kw)
