"""Atomic writes: a failure leaves neither a partial target nor a temp file."""

import os

import pytest

from pneusid._files import atomic_path, atomic_write_text, sha256_of


def test_atomic_write_replaces_whole(tmp_path):
    target = tmp_path / "a.txt"
    atomic_write_text(target, "old")
    atomic_write_text(target, "new")
    assert target.read_text() == "new"
    assert os.listdir(tmp_path) == ["a.txt"]


def test_failure_inside_keeps_old_content_and_no_temp(tmp_path):
    target = tmp_path / "a.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["a.txt"]


def test_no_overwrite_refuses_existing(tmp_path):
    target = tmp_path / "raw.csv"
    atomic_write_text(target, "x", overwrite=False)
    with pytest.raises(FileExistsError, match="raw.csv"):
        atomic_write_text(target, "y", overwrite=False)
    assert target.read_text() == "x"


def test_sha256_matches_hashlib(tmp_path):
    import hashlib

    target = atomic_write_text(tmp_path / "b.bin", "payload")
    assert sha256_of(target) == hashlib.sha256(b"payload").hexdigest()


def test_written_files_get_the_ordinary_mode(tmp_path):
    umask = os.umask(0)
    os.umask(umask)
    target = atomic_write_text(tmp_path / "m.txt", "x")
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask


@pytest.mark.parametrize(
    "text, match",
    [
        ("{not json", r"j\.json: not valid JSON \(line 1, column 2"),
        ('{"format": "x", "version": 1, "v": NaN}', r"j\.json: \$\.v: non-finite number NaN is not allowed in a x format file"),
        ('{"format": "x", "version": 1, "pfc": {"K": [1, -1e999]}}',
         r"j\.json: \$\.pfc\.K\[1\]: non-finite number -1e999 is not allowed in a x format file"),
        ('{"format": "x", "version": 1, "a b": [Infinity]}', r"j\.json: \$\['a b'\]\[0\]: non-finite number Infinity"),
        ('{"format": "x", "version": 1, "v": 1e300}', r"j\.json: \$\.v: 1e\+300 is beyond any plausible value"),
        ('{"format": "x", "version": 1, "v": 1' + "0" * 400 + "}",
         r"j\.json: \$\.v: an integer of 401 digits is beyond any plausible value"),
        ('{"format": "x", "version": 1, "v": 1' + "0" * 5000 + "}", r"j\.json: not valid JSON \(.*digits"),
        ("[" * 100000 + "]" * 100000, r"j\.json: not a x format file \(JSON nested too deeply\)"),
        ('{"format": "x", "version": true}', r"j\.json: \$\.version: unsupported x format version True"),
        ("[1, 2]", r"j\.json: expected a JSON object; got list"),
        ('{"format": "y", "version": 1}', r"j\.json: \$\.format: expected 'x'; got 'y'"),
        ('{"format": "x"}', r"j\.json: \$\.version: unsupported x format version None"),
    ],
)
def test_json_document_header_errors_name_the_file(tmp_path, text, match):
    from pneusid._files import read_json_document

    p = tmp_path / "j.json"
    p.write_text(text)
    with pytest.raises(ValueError, match=match):
        read_json_document(p, format="x", version=1, error=ValueError, what="x format")


def test_json_document_reads_a_good_header(tmp_path):
    from pneusid._files import read_json_document

    p = tmp_path / "j.json"
    p.write_text('{"format": "x", "version": 1, "runs": [1.5]}')
    assert read_json_document(p, format="x", version=1, error=ValueError, what="x") == {
        "format": "x", "version": 1, "runs": [1.5]}


def test_json_document_refuses_a_directory_and_latin1(tmp_path):
    from pneusid._files import read_json_document

    with pytest.raises(ValueError, match=r"is a directory; expected a x JSON file"):
        read_json_document(tmp_path, format="x", version=1, error=ValueError, what="x")
    p = tmp_path / "j.json"
    p.write_bytes('{"format": "x", "version": 1, "name": "caf\u00e9"}'.encode("latin-1"))
    with pytest.raises(ValueError, match=r"j\.json: not UTF-8 text \(invalid continuation byte at byte 42\)"):
        read_json_document(p, format="x", version=1, error=ValueError, what="x")
    p.write_bytes(b"\xef\xbb\xbf" + b'{"format": "x", "version": 1}')  # a BOM is fine
    assert read_json_document(p, format="x", version=1, error=ValueError, what="x")["version"] == 1


# --------------------------------------------------------------------------- the write guard
RAW_HEADER = "time_s,u_pwm,valve_a_duty,valve_b_duty,position_mm,p1_mpa\n0,0,0,0,1,0.3\n0.01,0,0,0,1,0.3\n"


@pytest.fixture
def data_folder(tmp_path):
    import json

    d = tmp_path / "data"
    d.mkdir()
    (d / "run1.csv").write_text(RAW_HEADER)
    (d / "notes.txt").write_text("not listed")
    (d / "manifest.json").write_text(json.dumps({"format": "pneusid-manifest", "version": 1, "runs": [
        {"id": "run1", "file": "run1.csv"}, {"id": "odd", "file": "odd.json"}]}))
    return d


@pytest.mark.parametrize(
    "relpath, match",
    [
        ("data/run1.csv", r"data/run1\.csv: is a raw log \(its header holds the columns time_s, u_pwm"),
        ("data/odd.json", r"data/odd\.json: is listed in .*data/manifest\.json as run 'odd'"),
        ("data/notes.txt", r"data/notes\.txt: inside the data folder .*data \(it holds manifest\.json\)"),
        ("data/sub/deeper/model.json", r"model\.json: inside the data folder .*data \("),
        ("data", r"data: is a directory; expected the path of a file to write"),
        ("loose.csv", r"loose\.csv: is a raw log"),
    ],
)
def test_guard_refuses_and_changes_nothing(tmp_path, data_folder, relpath, match):
    from pneusid._files import check_target
    from pneusid.errors import OutputPathError

    (tmp_path / "loose.csv").write_text(RAW_HEADER)  # a raw log outside any manifest
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    with pytest.raises(OutputPathError, match=match):
        atomic_write_text(tmp_path / relpath, "{}")
    with pytest.raises(OutputPathError, match=r"^-o "):
        check_target(tmp_path / relpath, name="-o")
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before


def test_guard_lets_new_raw_logs_and_the_manifest_into_a_data_folder(data_folder):
    atomic_write_text(data_folder / "run2.csv", RAW_HEADER, role="raw-log")
    atomic_write_text(data_folder / "manifest.json", '{"format": "pneusid-manifest"}', role="manifest")
    with pytest.raises(FileExistsError, match=r"run2\.csv: refusing to overwrite an existing raw log"):
        atomic_write_text(data_folder / "run2.csv", RAW_HEADER, role="raw-log")
    with pytest.raises(ValueError, match=r"a manifest is named 'manifest\.json'; got 'm\.json'"):
        atomic_write_text(data_folder / "m.json", "{}", role="manifest")


def test_a_foreign_manifest_json_is_no_data_folder(tmp_path):
    (tmp_path / "manifest.json").write_text('{"name": "a web app"}')
    assert atomic_write_text(tmp_path / "model.json", "{}").read_text() == "{}"


def test_output_folder_check(data_folder, tmp_path):
    from pneusid._files import check_output_folder
    from pneusid.errors import OutputPathError

    assert check_output_folder(tmp_path / "reports", name="--out") == tmp_path / "reports"
    with pytest.raises(OutputPathError, match=r"^--out .*data/rep: inside the data folder"):
        check_output_folder(data_folder / "rep", name="--out")
    with pytest.raises(OutputPathError, match=r"run1\.csv: is a file; expected a folder"):
        check_output_folder(data_folder / "run1.csv")


def test_nbstrip_writes_through_the_guard(data_folder):
    # every writer goes through atomic_path: a notebook inside a data folder is not rewritten
    import nbformat

    from pneusid.errors import OutputPathError
    from pneusid.nbstrip import strip_outputs

    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("1", outputs=[nbformat.v4.new_output("stream", text="1\n")],
                                          execution_count=1)]
    path = data_folder / "n.ipynb"
    nbformat.write(nb, path)
    before = path.read_bytes()
    with pytest.raises(OutputPathError, match=r"n\.ipynb: inside the data folder"):
        strip_outputs(path)
    assert path.read_bytes() == before
