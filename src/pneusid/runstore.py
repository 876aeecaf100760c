"""Publish the simulated runs of one producer as a whole, rebuilt run folder.

Raw logs are append-only: :func:`pneusid.logs.write_log` refuses to
overwrite a log, and nothing in pneusid modifies or deletes a measured one.
The pipeline's own *simulated* runs are different: a notebook that produces
them is rerun again and again, often with changed parameters (another
``N_SAMPLES``, ``SEED``, load list ...), and each rerun must simply give the
new runs. So every producer (one notebook) owns one run folder, e.g.
``REPORT_DIR / "runs" / "01_excitation"``, and :func:`publish_runs` rebuilds
that folder whole on every call: the runs are written through ``write_log``
into a fresh staging folder beside it, which then replaces the old folder by
renames. An interruption leaves the old set or the new set whole, never a mix.

Only a folder that is ours is replaced: it holds nothing but its
``manifest.json`` and the files that manifest lists, every listed run is
simulated, and its manifest says ``"published_by": "pneusid.runstore"`` (set
here). A folder with a measured run, with any file the manifest does not list,
or without that mark -- such as the shipped ``data/experiments``, simulated
though its runs are -- is refused; so is a folder inside a data folder.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from pneusid._files import data_folder_of, read_json_document
from pneusid.errors import ManifestError, OutputPathError
from pneusid.logs import MANIFEST_FORMAT, MANIFEST_NAME, MANIFEST_VERSION, RunLog, read_manifest, write_log

__all__ = ["PUBLISHER", "publish_runs"]

#: The ``published_by`` mark of the manifest of a run folder this module rebuilds.
PUBLISHER = "pneusid.runstore"


def publish_runs(logs: Iterable[RunLog], directory: str | os.PathLike) -> tuple[Path, ...]:
    """Rebuild `directory` to hold exactly `logs`, each with its manifest entry.

    Every log is written with :func:`pneusid.logs.write_log` (validated,
    atomic, listed in ``manifest.json``) into a staging folder created beside
    `directory`; then the old `directory`, if any, is renamed aside, the
    staging folder renamed into its place, and the old one deleted. On any
    failure the staging folder is removed and the old folder is left as it
    was.

    Parameters
    ----------
    logs : iterable of pneusid.logs.RunLog
        The producer's runs, each with a manifest entry (e.g. from
        :meth:`pneusid.rig.Rig.run` or :func:`pneusid.simulate.closed_loop`);
        stored as ``entry.file``. Run ids and files must be unique. An empty
        iterable leaves an empty folder.
    directory : path-like
        The run folder of ONE producer, e.g. ``REPORT_DIR / "runs" /
        "01_excitation"``; its parent is created if needed. Never the shipped
        ``data/experiments`` (refused: its runs are measured).

    Returns
    -------
    tuple of pathlib.Path
        The written logs, in the order of `logs`.

    Raises
    ------
    FileExistsError
        `directory` exists but is not ours to replace: it is not a folder, or
        it holds a file its manifest does not list (or has no manifest), or a
        listed run is not simulated, or its manifest is unreadable or lacks
        the ``published_by`` mark; or (OutputPathError) `directory` lies
        inside a data folder. The message names the folder and the offending
        file or run. Nothing is changed.
    TypeError
        `logs` is a single RunLog rather than an iterable of them, or an item
        is not a RunLog with a manifest entry.
    LogFormatError, ManifestError
        A log fails the checks of :func:`pneusid.logs.write_log` (e.g. two
        runs with one id); nothing is changed.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from pneusid.rig import Rig
    >>> d = pathlib.Path(tempfile.mkdtemp()) / "runs" / "demo"
    >>> a = Rig(seed=1).run([255] * 20 + [-255] * 20, kind="identification", run_id="a")
    >>> [p.name for p in publish_runs([a], d)]
    ['a.csv']
    >>> b = Rig(seed=2).run([-255] * 30, kind="identification", run_id="b")
    >>> [p.name for p in publish_runs([b], d)]   # a rerun rebuilds the folder
    ['b.csv']
    >>> sorted(p.name for p in d.iterdir())
    ['b.csv', 'manifest.json']
    """
    runs = _as_logs(logs)
    target = Path(directory)
    _check_replaceable(target)  # fail fast, before writing anything
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}-new-"))
    old = None
    try:
        _chmod_like_mkdir(staging)
        for log in runs:
            write_log(staging / log.entry.file, log.data, log.entry, published_by=PUBLISHER)
        _check_replaceable(target)  # again at the moment of the swap
        if target.exists():
            old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}-old-"))
            old.rmdir()  # only its unique name is wanted
            target.rename(old)
        try:
            staging.rename(target)
        except BaseException:
            if old is not None:
                old.rename(target)
            raise
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old)
    return tuple(target / log.entry.file for log in runs)


def _as_logs(logs) -> list[RunLog]:
    if isinstance(logs, RunLog) or isinstance(logs, (str, bytes)) or not isinstance(logs, Iterable):
        raise TypeError(f"logs must be an iterable of RunLog (e.g. [log]); got {type(logs).__name__}")
    runs = list(logs)
    for i, log in enumerate(runs):
        if not isinstance(log, RunLog) or log.entry is None:
            raise TypeError(
                f"logs[{i}] must be a RunLog with a manifest entry (e.g. from Rig.run); "
                f"got {type(log).__name__}{' without an entry' if isinstance(log, RunLog) else ''}"
            )
    return runs


def _check_replaceable(folder: Path) -> None:
    """Refuse (FileExistsError) unless `folder` is absent or a run folder of ours."""
    outer = data_folder_of(folder.parent)
    if outer is not None:
        raise OutputPathError(
            f"{folder}: inside the data folder {outer} (it holds {MANIFEST_NAME}); pneusid writes "
            "nothing there but new raw logs -- publish the runs outside it"
        )
    if not folder.exists() and not folder.is_symlink():
        return
    if folder.is_symlink() or not folder.is_dir():
        raise FileExistsError(f"{folder} is not a folder (a file or a link); refusing to replace it")
    names = {p.name: p for p in folder.iterdir()}
    if not names:
        return  # an empty folder: nothing in it to lose
    if MANIFEST_NAME not in names:
        raise FileExistsError(
            f"{folder} holds {sorted(names)[0]!r} but no {MANIFEST_NAME}; it is not a run folder, "
            "refusing to replace it"
        )
    try:
        entries = read_manifest(folder)
    except ManifestError as err:
        raise FileExistsError(f"{folder}: its manifest cannot be read ({err}); refusing to replace it") from err
    foreign = [e for e in entries if e.provenance.source != "simulated"]
    if foreign:
        raise FileExistsError(
            f"{folder}: run {foreign[0].id!r} ({foreign[0].file}) is {foreign[0].provenance.source}, "
            "not simulated; refusing to replace a folder with a measured log"
        )
    listed = {e.file for e in entries} | {MANIFEST_NAME}
    for name in sorted(names):
        path = names[name]
        if name not in listed:
            raise FileExistsError(
                f"{folder} holds {name!r}, which its manifest does not list; refusing to replace "
                "a folder with files pneusid did not write"
            )
        if path.is_symlink() or not path.is_file():
            raise FileExistsError(f"{folder}: {name!r} is not a plain file; refusing to replace the folder")
    publisher = read_json_document(folder / MANIFEST_NAME, format=MANIFEST_FORMAT, version=MANIFEST_VERSION,
                                   error=ManifestError, what="manifest format").get("published_by")
    if publisher != PUBLISHER:
        raise FileExistsError(
            f"{folder}: its {MANIFEST_NAME} has no \"published_by\": {PUBLISHER!r}, so it is a data folder, "
            "not a run folder pneusid.runstore rebuilds; refusing to replace it (if it is an old run folder "
            "of this producer, remove it and run again)"
        )


def _chmod_like_mkdir(folder: Path) -> None:
    # mkdtemp creates 0700; the published folder gets the mode a plain mkdir gives.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(folder, 0o777 & ~umask)
