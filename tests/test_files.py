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
        ('{"format": "x", "version": 1, "v": NaN}', r"j\.json: non-finite number NaN is not allowed in a x format file"),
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
