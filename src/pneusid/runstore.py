"""Keep a simulated run in a report folder, so reruns are idempotent and checked.

Raw logs are append-only (:func:`pneusid.logs.write_log` refuses to overwrite),
yet a notebook that produces a run is rerun again and again. :func:`store_run`
writes the run the first time; on a rerun it finds the run already in the
folder's manifest and checks that the fresh run equals the stored one -- a
determinism check (same seed, same numbers) instead of an overwrite.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from pneusid.errors import LogFormatError
from pneusid.logs import MANIFEST_NAME, RunLog, find_run, read_manifest, write_log

__all__ = ["store_run"]


def store_run(log: RunLog, directory: str | os.PathLike, *, run_id: str | None = None) -> RunLog:
    """Write `log` into `directory` (with its manifest entry), or verify the stored copy.

    Parameters
    ----------
    log : pneusid.logs.RunLog
        A run with a manifest entry, e.g. from :meth:`pneusid.rig.Rig.run`.
    directory : path-like
        Folder of the runs (created if needed), e.g. ``REPORT_DIR / "runs"``;
        never the shipped ``data/experiments``.
    run_id : str, keyword-only, optional
        Store under this id (file ``f"{run_id}.csv"``) instead of the log's own.

    Returns
    -------
    pneusid.logs.RunLog
        The run as read back from `directory`.

    Raises
    ------
    LogFormatError
        The folder already holds a run with this id whose data or entry differ
        from `log` (a rerun that did not reproduce; the message names the file
        and the first differing column).
    TypeError
        `log` has no manifest entry.

    Examples
    --------
    >>> import tempfile
    >>> from pneusid.rig import Rig
    >>> log = Rig(seed=1).run([255] * 20 + [-255] * 20, kind="identification", run_id="demo")
    >>> d = tempfile.mkdtemp()
    >>> store_run(log, d).run_id, store_run(log, d).run_id   # the second call only verifies
    ('demo', 'demo')
    """
    if getattr(log, "entry", None) is None:
        raise TypeError("log must be a RunLog with a manifest entry (e.g. from Rig.run)")
    entry = log.entry
    if run_id is not None:
        entry = dataclasses.replace(entry, id=run_id, file=f"{run_id}.csv")
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    known = {e.id for e in read_manifest(folder)} if (folder / MANIFEST_NAME).exists() else set()
    if entry.id not in known:
        write_log(folder / entry.file, log.data, entry)
        return find_run(entry.id, folder)
    stored = find_run(entry.id, folder)
    _check_same(stored, log.data, entry)
    return stored


def _check_same(stored: RunLog, data, entry) -> None:
    label = str(stored.path)
    if stored.entry != entry:
        raise LogFormatError(f"{label}: stored manifest entry {stored.entry} differs from the new run's {entry}")
    if list(stored.data.columns) != list(data.columns) or len(stored.data) != len(data):
        raise LogFormatError(
            f"{label}: stored run has columns {list(stored.data.columns)} x {len(stored.data)} rows; "
            f"the new run {list(data.columns)} x {len(data)}"
        )
    for name in data.columns:
        new = np.asarray(data[name], dtype=float)
        old = np.asarray(stored.data[name], dtype=float)
        if not np.array_equal(new, old):
            row = int(np.flatnonzero(new != old)[0]) + 1
            raise LogFormatError(
                f"{label}: column {name!r} row {row}: stored {old[row - 1]!r}, new run {new[row - 1]!r} "
                "(the rerun did not reproduce the stored run)"
            )
