"""Atomic file writing: every file pneusid writes goes through here.

A reader (or a crash) never sees a half-written file: the content goes to a
temporary file in the same directory, is flushed to disk, then renamed over the
target, which POSIX makes atomic within one file system.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "sha256_of", "read_json_document"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, overwrite: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside `path`; rename it onto `path` on success.

    Parameters
    ----------
    path : path-like
        The final file.
    overwrite : bool, keyword-only
        If False, refuse (FileExistsError) when `path` already exists, both
        before writing and at the moment of the rename.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "x.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "x.txt").read_text()
    'hello'
    """
    target = Path(path)
    if not overwrite and target.exists():
        raise FileExistsError(f"{target}: refusing to overwrite an existing file")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    # mkstemp creates 0600; give the file the mode an ordinary open() would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        if overwrite:
            os.replace(tmp, target)
        else:
            # os.link fails if the target appeared meanwhile: no silent clobbering.
            os.link(tmp, target)
            tmp.unlink()
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def atomic_write_text(path: str | os.PathLike, text: str, *, overwrite: bool = True) -> Path:
    """Write `text` (UTF-8) to `path` atomically and return the path."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, overwrite: bool = True) -> Path:
    """Write `data` to `path` atomically and return the path."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def sha256_of(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes (provenance of logs and models)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class _NonFiniteNumber(ValueError):
    pass


def _refuse_constant(name: str):
    # json.loads accepts NaN/Infinity by default; none of our documents may
    # carry them (a gain that is not a finite number must not reach a target).
    raise _NonFiniteNumber(name)


def read_json_document(path: str | os.PathLike, *, format: str, version: int, error: type[Exception],
                       what: str) -> dict:
    """Read one of pneusid's versioned JSON documents and check its header.

    The model, gains and manifest files all start ``{"format": ..., "version": ...}``;
    this reads the file and checks that header, so each reader then only
    validates its own schema.

    Parameters
    ----------
    path : path-like
        The file (a missing file raises FileNotFoundError).
    format : str, keyword-only
        The expected ``"format"`` value.
    version : int, keyword-only
        The version this pneusid reads.
    error : exception class, keyword-only
        What to raise (a :class:`pneusid.errors.PneusidError` subclass).
    what : str, keyword-only
        The document's name in messages, e.g. ``"gains format"``.

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    error
        Not UTF-8, not JSON (line and column given), a NaN/Infinity constant,
        not an object, or a wrong format or version; the message names the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "d.json"
    >>> _ = p.write_text('{"format": "x", "version": 2}')
    >>> read_json_document(p, format="x", version=1, error=ValueError, what="x format")
    Traceback (most recent call last):
    ...
    ValueError: ...d.json: $.version: unsupported x format version 2 (this pneusid reads version 1)
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"), parse_constant=_refuse_constant)
    except json.JSONDecodeError as exc:
        raise error(f"{p}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    except _NonFiniteNumber as exc:
        raise error(f"{p}: non-finite number {exc} is not allowed in a {what} file") from None
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not UTF-8 text ({exc.reason})") from None
    if not isinstance(doc, dict):
        raise error(f"{p}: expected a JSON object; got {type(doc).__name__}")
    if doc.get("format") != format:
        raise error(f"{p}: $.format: expected {format!r}; got {doc.get('format')!r}")
    if doc.get("version") != version:
        raise error(
            f"{p}: $.version: unsupported {what} version {doc.get('version')!r} "
            f"(this pneusid reads version {version})"
        )
    return doc
