"""Property tests of the readers (hypothesis): whatever the bytes or the JSON,
``read_log``, ``read_manifest``, ``read_model`` and ``read_gains`` return a valid
result or raise a :class:`pneusid.errors.PneusidError` -- never another
exception from deep inside numpy, pandas, csv or json.

Kept fast: a bounded number of examples, small inputs, no deadline (the first
example pays for imports).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pneusid.errors import PneusidError
from pneusid.gains import Gains, build_gains, read_gains, write_gains
from pneusid.logs import REQUIRED_COLUMNS, RunLog, read_log, read_manifest
from pneusid.ident.modelfile import PAPER_EQ1, ModelFile, read_model, write_model
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import design_pfc

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow],
                database=None)


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("hypothesis")

_json = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**30), 10**30)
    | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)


def _reads(reader, path: Path, result_type):
    try:
        result = reader(path)
    except PneusidError:
        return None
    assert isinstance(result, result_type)
    return result


# --------------------------------------------------------------------------- logs
@FAST
@given(raw=st.binary(max_size=600))
def test_arbitrary_bytes_as_a_log(folder, raw):
    path = folder / "bytes.csv"
    path.write_bytes(raw)
    _reads(read_log, path, RunLog)


_cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr),
    st.integers(-(10**400), 10**400).map(str),
    st.sampled_from(["", "nan", "NULL", " 1e308", "-0", "0x10", "1,5", '"2"', "1e-400"]),
    st.text(alphabet=st.characters(codec="utf-8", exclude_characters="\r\n,"), max_size=6),
)


@FAST
@given(rows=st.lists(st.lists(_cell, min_size=6, max_size=7), min_size=0, max_size=8),
       header=st.sampled_from([list(REQUIRED_COLUMNS), [*REQUIRED_COLUMNS, "setpoint_mm"],
                               ["time_s", "u_pwm", "position_mm"]]))
def test_csv_shaped_text_as_a_log(folder, rows, header):
    # closer to a log than random bytes: the right header, cells of every kind
    path = folder / "rows.csv"
    path.write_text(",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in rows), encoding="utf-8")
    log = _reads(read_log, path, RunLog)
    if log is not None:  # a valid result is a valid log
        t = log.time_s
        assert np.all(np.isfinite(t)) and np.all(np.diff(t) > 0) and np.all(np.abs(log.u_pwm) <= 255)


# --------------------------------------------------------------------------- JSON documents
@pytest.fixture(scope="module")
def valid(folder) -> dict[str, dict]:
    """A model, a gains and a manifest document the readers accept."""
    folder = folder / "valid"
    folder.mkdir(exist_ok=True)
    design = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    observer = design_observer(design.A, design.C, PAPER_OBSERVER_POLES)
    model = json.loads(write_model(folder / "model.json", PAPER_EQ1).read_text())
    gains = json.loads(write_gains(folder / "gains.json", build_gains(design, observer, model=PAPER_EQ1)).read_text())
    manifest = {"format": "pneusid-manifest", "version": 1, "runs": [{
        "id": "r1", "file": "r1.csv", "kind": "identification", "ts_s": 0.01, "load_kg": 0.0,
        "orientation": "horizontal", "controller": "open-loop",
        "provenance": {"source": "simulated", "simulator_version": "x", "seed": 1}}]}
    return {"model": model, "gains": gains, "manifest": manifest}


READERS = {
    "model": (read_model, ModelFile),
    "gains": (read_gains, Gains),
    "manifest": (lambda p: read_manifest(p, check_files=False), tuple),
}


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


def _replaced(doc, path, value):
    if not path:
        return value
    out = json.loads(json.dumps(doc))
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


def _check(folder: Path, kind: str, text: str) -> None:
    reader, result_type = READERS[kind]
    # documents go into their own subfolder: once a manifest is there it is a data folder
    path = folder / "docs" / ("manifest.json" if kind == "manifest" else f"{kind}.json")
    path.parent.mkdir(exist_ok=True)
    path.write_text(text, encoding="utf-8")
    _reads(reader, path, result_type)


@FAST
@given(kind=st.sampled_from(sorted(READERS)), doc=_json)
def test_arbitrary_json_as_a_document(folder, kind, doc):
    _check(folder, kind, json.dumps(doc))


@FAST
@given(kind=st.sampled_from(sorted(READERS)), data=st.data())
def test_a_valid_document_with_one_part_replaced(folder, valid, kind, data):
    # deep paths: every field of a real document, replaced by arbitrary JSON
    doc = valid[kind]
    path = data.draw(st.sampled_from(list(_paths(doc))))
    value = data.draw(_json | st.floats(min_value=-1e300, max_value=1e300) | st.sampled_from([1e999, -1e999]))
    _check(folder, kind, json.dumps(_replaced(doc, path, value), allow_nan=True).replace("Infinity", "1e999"))


@settings(max_examples=40, deadline=None, database=None)
@given(kind=st.sampled_from(sorted(READERS)), raw=st.binary(max_size=200))
def test_arbitrary_bytes_as_a_document(folder, kind, raw):
    reader, result_type = READERS[kind]
    path = folder / f"raw-{kind}.json"
    path.write_bytes(raw)
    _reads(reader, path, result_type)


def test_the_valid_documents_read(folder, valid):
    # the mutations start from documents the readers accept
    for kind, doc in valid.items():
        reader, result_type = READERS[kind]
        path = folder / "ok" / ("manifest.json" if kind == "manifest" else f"{kind}.json")
        path.parent.mkdir(exist_ok=True)
        path.write_text(json.dumps(doc))
        assert isinstance(reader(path), result_type)
