"""runstore.publish_runs: a producer's run folder is rebuilt whole, and only if it is ours."""

import dataclasses
import os

import numpy as np
import pytest

from pneusid.errors import LogFormatError, ManifestError
from pneusid.logs import MANIFEST_NAME, Provenance, read_log, read_manifest, write_log
from pneusid.rig import Rig
from pneusid.runstore import publish_runs

U = [255.0] * 30 + [0.0] * 10 + [-255.0] * 30


def _run(run_id, *, seed=2, u=U):
    return Rig(seed=seed).run(u, kind="identification", run_id=run_id)


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_first_write(tmp_path):
    logs = [_run("r1"), _run("r2", seed=3)]
    folder = tmp_path / "runs" / "01_excitation"
    paths = publish_runs(logs, folder)
    assert paths == (folder / "r1.csv", folder / "r2.csv")
    assert sorted(p.name for p in folder.iterdir()) == ["manifest.json", "r1.csv", "r2.csv"]
    assert [e.id for e in read_manifest(folder)] == ["r1", "r2"]
    for path, log in zip(paths, logs):
        back = read_log(path)
        assert back.entry == log.entry and back.is_simulated
        np.testing.assert_array_equal(back.position_mm, log.position_mm)
    mode = folder.stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o777 & ~umask  # not mkdtemp's 0700
    assert [p.name for p in (tmp_path / "runs").iterdir()] == ["01_excitation"]  # no staging left


def test_rerun_with_different_data_replaces_the_folder(tmp_path):
    folder = tmp_path / "runs"
    publish_runs([_run("r1"), _run("r2")], folder)
    # an engineer changed N_SAMPLES and SEED: other data, one run fewer
    new = _run("r1", seed=7, u=U[::-1] + U)
    (path,) = publish_runs([new], folder)
    assert sorted(p.name for p in folder.iterdir()) == ["manifest.json", "r1.csv"]
    assert [e.id for e in read_manifest(folder)] == ["r1"]
    back = read_log(path)
    assert back.entry.provenance.seed == 7 and len(back) == len(U) * 2
    np.testing.assert_array_equal(back.u_pwm, np.asarray(U[::-1] + U))
    np.testing.assert_array_equal(back.position_mm, new.position_mm)
    assert [p.name for p in tmp_path.iterdir()] == ["runs"]  # neither staging nor old folder left


def test_refuses_a_folder_with_an_unlisted_file(tmp_path):
    folder = tmp_path / "runs"
    publish_runs([_run("r1")], folder)
    (folder / "notes.txt").write_text("mine")
    before = _snapshot(folder)
    with pytest.raises(FileExistsError, match=r"runs holds 'notes.txt', which its manifest does not list"):
        publish_runs([_run("r1", seed=5)], folder)
    assert _snapshot(folder) == before
    assert [p.name for p in tmp_path.iterdir()] == ["runs"]


def test_refuses_a_folder_of_files_without_a_manifest(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "data.csv").write_text("1,2\n")
    with pytest.raises(FileExistsError, match=r"mine holds 'data.csv' but no manifest.json"):
        publish_runs([_run("r1")], folder)
    assert _snapshot(folder) == {"data.csv": b"1,2\n"}


def test_refuses_a_folder_with_a_measured_run(tmp_path):
    folder = tmp_path / "experiments"
    log = _run("m1")
    write_log(folder / "m1.csv", log.data, dataclasses.replace(log.entry, provenance=Provenance("measured")))
    other = _run("s1", seed=4)
    write_log(folder / "s1.csv", other.data, other.entry)
    before = _snapshot(folder)
    with pytest.raises(FileExistsError, match=r"experiments: run 'm1' \(m1.csv\) is measured, not simulated"):
        publish_runs([_run("m1", seed=9)], folder)
    assert _snapshot(folder) == before
    assert [p.name for p in tmp_path.iterdir()] == ["experiments"]


def test_refuses_a_file_in_place_of_the_folder(tmp_path):
    (tmp_path / "runs").write_text("x")
    with pytest.raises(FileExistsError, match="runs is not a folder"):
        publish_runs([_run("r1")], tmp_path / "runs")


def test_a_failure_while_writing_leaves_the_old_folder_byte_identical(tmp_path):
    folder = tmp_path / "runs"
    publish_runs([_run("r1"), _run("r2")], folder)
    before = _snapshot(folder)
    bad = _run("bad", seed=3)
    bad_data = bad.data.copy()
    bad_data.loc[5, "position_mm"] = np.nan  # fails write_log's validation
    bad = dataclasses.replace(bad, data=bad_data)
    with pytest.raises(LogFormatError, match=r"bad.csv.*position_mm"):
        publish_runs([_run("r1", seed=8), bad, _run("r3")], folder)  # bad is in the middle
    assert _snapshot(folder) == before
    assert [p.name for p in tmp_path.iterdir()] == ["runs"]  # no staging folder behind


def test_duplicate_ids_are_refused_and_change_nothing(tmp_path):
    folder = tmp_path / "runs"
    publish_runs([_run("r1")], folder)
    before = _snapshot(folder)
    with pytest.raises(ManifestError, match="r1"):
        publish_runs([_run("r1", seed=5), _run("r1", seed=6)], folder)
    assert _snapshot(folder) == before
    assert [p.name for p in tmp_path.iterdir()] == ["runs"]


def test_needs_runlogs_with_entries(tmp_path):
    log = _run("r1")
    with pytest.raises(TypeError, match=r"logs must be an iterable of RunLog \(e.g. \[log\]\); got RunLog"):
        publish_runs(log, tmp_path / "runs")
    bare = dataclasses.replace(log, entry=None)
    with pytest.raises(TypeError, match=r"logs\[1\] must be a RunLog with a manifest entry.*without an entry"):
        publish_runs([log, bare], tmp_path / "runs")
    assert not (tmp_path / "runs").exists()


def test_an_empty_folder_and_empty_logs(tmp_path):
    folder = tmp_path / "runs"
    folder.mkdir()
    assert publish_runs([], folder) == ()
    assert list(folder.iterdir()) == []
    publish_runs([_run("r1")], folder)
    assert publish_runs([], folder) == ()  # the producer has no runs now
    assert not (folder / MANIFEST_NAME).exists() and list(folder.iterdir()) == []


def test_refuses_an_unmarked_folder_of_simulated_runs_like_the_shipped_data(tmp_path):
    # data/experiments is simulated too: only the published_by mark makes a folder ours
    from pneusid.rig.experiments import SHIPPED_RUNS, regenerate

    folder = tmp_path / "experiments"
    regenerate(folder, runs=SHIPPED_RUNS[:1])
    assert all(e.provenance.source == "simulated" for e in read_manifest(folder))
    before = _snapshot(folder)
    with pytest.raises(FileExistsError, match=r'experiments: its manifest.json has no "published_by"'):
        publish_runs([_run("r1")], folder)
    assert _snapshot(folder) == before


def test_refuses_a_run_folder_inside_a_data_folder(tmp_path):
    from pneusid.errors import OutputPathError

    data = tmp_path / "data"
    write_log(data / "m1.csv", _run("m1").data, _run("m1").entry)
    before = _snapshot(data)
    with pytest.raises(OutputPathError, match=r"runs/x: inside the data folder .*data \(it holds manifest.json\)"):
        publish_runs([_run("r1")], data / "runs" / "x")
    assert _snapshot(data) == before and not (data / "runs").exists()


def test_the_mark_is_written_and_kept_when_a_run_is_appended(tmp_path):
    import json

    folder = tmp_path / "runs"
    publish_runs([_run("r1")], folder)
    assert json.loads((folder / MANIFEST_NAME).read_text())["published_by"] == "pneusid.runstore"
    extra = _run("r2", seed=4)
    write_log(folder / "r2.csv", extra.data, extra.entry)  # e.g. pneusid simulate --log-dir
    doc = json.loads((folder / MANIFEST_NAME).read_text())
    assert doc["published_by"] == "pneusid.runstore" and [r["id"] for r in doc["runs"]] == ["r1", "r2"]
    publish_runs([_run("r3")], folder)  # still ours: rebuilt whole
    assert [e.id for e in read_manifest(folder)] == ["r3"]
