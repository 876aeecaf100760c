"""Every file pneusid writes goes through here: atomically, and never where it must not.

A reader (or a crash) never sees a half-written file: the content goes to a
temporary file in the same directory, is flushed to disk, then renamed over the
target, which POSIX makes atomic within one file system.

Before any byte is written, :func:`check_target` refuses what no command may
ever do, as it would lose a measurement: write over a directory, over a raw log, over a file a
manifest lists, or write anything but a new raw log (and its manifest) inside
a *data folder* -- a folder holding a pneusid ``manifest.json``, such as the
shipped ``data/experiments`` -- or below one. Every writer of the project
(models, gains, C headers, report files, notebooks, logs) goes through
:func:`atomic_path`, so this is the one place the rule lives.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
from importlib import resources
from pathlib import Path
from typing import Any, Iterator

from pneusid.constants import MANIFEST_FORMAT, MANIFEST_NAME, MEASURED_COLUMNS
from pneusid.errors import OutputPathError

__all__ = [
    "ROLES",
    "MAX_ABS_NUMBER",
    "atomic_path",
    "atomic_write_text",
    "save_figure",
    "check_target",
    "check_output_folder",
    "data_folder_of",
    "is_raw_log",
    "sha256_of",
    "read_json_document",
    "jsonable",
    "write_json_document",
    "packaged_schema",
]

#: What a write is, as :func:`check_target` judges it: ``"output"`` (a derived
#: file: model, gains, header, report, notebook), ``"raw-log"`` (a new raw log,
#: never over an existing file), ``"manifest"`` (the ``manifest.json`` beside
#: raw logs, rewritten with a new run appended by :func:`pneusid.logs.write_log`).
ROLES = ("output", "raw-log", "manifest")

#: Largest magnitude a number in a pneusid JSON document may have. No quantity
#: in a model, gains or manifest file comes near it (gains of a PWM-to-mm plant
#: are ~1e-4..1e4, seeds < 2**128 ~ 3e38), and below it products of a few
#: entries (A·x, eig(A)) stay finite in double precision.
MAX_ABS_NUMBER = 1e100

# How much of a file's start is read to recognise a raw log or a manifest.
_SNIFF_BYTES = 1 << 16


def _head(path: Path) -> bytes | None:
    try:
        with open(path, "rb") as fh:
            return fh.read(_SNIFF_BYTES)
    except OSError:
        return None


def is_raw_log(path: str | os.PathLike) -> bool:
    """True when `path` is a file whose header line holds every raw-log column.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "run.csv"
    >>> _ = p.write_text("time_s,u_pwm,valve_a_duty,valve_b_duty,position_mm,p1_mpa\\n0,0,0,0,1,0.3\\n")
    >>> is_raw_log(p), is_raw_log(p.parent)
    (True, False)
    """
    p = Path(path)
    if not p.is_file():
        return False
    head = _head(p)
    if head is None:
        return True  # unreadable: treat as a raw log, never overwrite it
    first = head.split(b"\n", 1)[0].decode("utf-8-sig", errors="replace")
    columns = {c.strip() for c in first.split(",")}
    return set(MEASURED_COLUMNS) <= columns  # a measured log may hold no more than these


def _is_data_folder(folder: Path) -> bool:
    manifest = folder / MANIFEST_NAME
    if not manifest.is_file():
        return False
    head = _head(manifest)
    # An unreadable manifest.json counts as a data folder (the safe side).
    return head is None or MANIFEST_FORMAT.encode() in head


def data_folder_of(path: str | os.PathLike) -> Path | None:
    """The data folder `path` lies in (itself or its nearest ancestor), or None.

    A data folder is a folder holding a pneusid ``manifest.json`` (one whose
    text names the ``pneusid-manifest`` format).

    Examples
    --------
    >>> import tempfile, pathlib, json
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "manifest.json").write_text(json.dumps({"format": "pneusid-manifest"}))
    >>> data_folder_of(d / "sub" / "model.json") == d.resolve()
    True
    """
    p = Path(path).resolve()
    for folder in (p, *p.parents):
        if _is_data_folder(folder):
            return folder
    return None


def _listing_run(folder: Path, filename: str) -> str | None:
    """The id of the run of `folder`'s manifest that names `filename`, if any."""
    try:
        doc = json.loads((folder / MANIFEST_NAME).read_text(encoding="utf-8-sig"))
        for run in doc.get("runs", []):
            if isinstance(run, dict) and run.get("file") == filename:
                return str(run.get("id"))
    except (OSError, ValueError, AttributeError, RecursionError):
        return None
    return None


def check_target(path: str | os.PathLike, *, role: str = "output", overwrite: bool = True,
                 name: str | None = None) -> Path:
    """Refuse a write pneusid must never make; return the target as a Path.

    Parameters
    ----------
    path : path-like
        The file about to be written.
    role : {"output", "raw-log", "manifest"}, keyword-only
        What is written (see :data:`ROLES`). Only a new raw log and its
        manifest may be written inside a data folder.
    overwrite : bool, keyword-only
        If False, an existing file is refused too (FileExistsError).
    name : str, keyword-only
        The option or argument that named the path (e.g. ``"-o"``), for the
        message; the message always names the path.

    Raises
    ------
    OutputPathError
        `path` is a directory; or, for an output, it is a raw log, or it lies
        inside a data folder (a listed run is named).
    FileExistsError
        A raw log, or a file with ``overwrite=False``, that exists already.

    Examples
    --------
    >>> import tempfile, pathlib, json
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "manifest.json").write_text(json.dumps({"format": "pneusid-manifest", "runs": []}))
    >>> check_target(d / "model.json", name="-o")
    Traceback (most recent call last):
    ...
    pneusid.errors.OutputPathError: -o ...model.json: inside the data folder ... (it holds manifest.json); pneusid writes nothing there but new raw logs -- write it outside that folder
    """
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}; got {role!r}")
    target = Path(path)
    label = f"{name} {target}" if name else str(target)
    if target.is_dir():
        raise OutputPathError(f"{label}: is a directory; expected the path of a file to write")
    if role == "raw-log":
        if target.exists() or target.is_symlink():
            raise FileExistsError(f"{label}: refusing to overwrite an existing raw log")
        return target
    if role == "manifest":
        if target.name != MANIFEST_NAME:
            raise ValueError(f"a manifest is named {MANIFEST_NAME!r}; got {target.name!r}")
        return target
    if is_raw_log(target):
        raise OutputPathError(
            f"{label}: is a raw log (its header holds the columns {', '.join(MEASURED_COLUMNS)}); "
            "pneusid never writes over a raw log -- choose another file name"
        )
    resolved = target.resolve()
    folder = data_folder_of(resolved.parent)
    if folder is not None:
        run = _listing_run(folder, resolved.name) if folder == resolved.parent else None
        if run is not None:
            raise OutputPathError(
                f"{label}: is listed in {folder / MANIFEST_NAME} as run {run!r}; pneusid never writes "
                "over a file a manifest lists -- choose another file name"
            )
        raise OutputPathError(
            f"{label}: inside the data folder {folder} (it holds {MANIFEST_NAME}); pneusid writes "
            "nothing there but new raw logs -- write it outside that folder"
        )
    if not overwrite and (target.exists() or target.is_symlink()):
        raise FileExistsError(f"{label}: refusing to overwrite an existing file")
    return target


def check_output_folder(path: str | os.PathLike, *, name: str | None = None) -> Path:
    """Refuse a folder pneusid would write into that is, or lies in, a data folder.

    For folders that receive many outputs (the report folder of ``pneusid run``).

    Raises
    ------
    OutputPathError
        `path` is a file, or a data folder, or lies inside one.

    Examples
    --------
    >>> import tempfile, pathlib, json
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> check_output_folder(d / "reports", name="--out") == d / "reports"
    True
    >>> _ = (d / "manifest.json").write_text(json.dumps({"format": "pneusid-manifest"}))
    >>> check_output_folder(d / "reports", name="--out")
    Traceback (most recent call last):
    ...
    pneusid.errors.OutputPathError: --out ...reports: inside the data folder ... (it holds manifest.json); pneusid writes nothing there but new raw logs -- choose a folder outside it
    """
    folder = Path(path)
    label = f"{name} {folder}" if name else str(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputPathError(f"{label}: is a file; expected a folder")
    data = data_folder_of(folder)
    if data is not None:
        raise OutputPathError(
            f"{label}: inside the data folder {data} (it holds {MANIFEST_NAME}); pneusid writes "
            "nothing there but new raw logs -- choose a folder outside it"
        )
    return folder


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, overwrite: bool = True, role: str = "output") -> Iterator[Path]:
    """Yield a temporary path beside `path`; rename it onto `path` on success.

    Parameters
    ----------
    path : path-like
        The final file; :func:`check_target` judges it first.
    overwrite : bool, keyword-only
        If False, refuse (FileExistsError) when `path` already exists, both
        before writing and at the moment of the rename. A raw log is never
        overwritten, whatever this says.
    role : {"output", "raw-log", "manifest"}, keyword-only
        What is written (:data:`ROLES`).

    Raises
    ------
    OutputPathError, FileExistsError
        From :func:`check_target`; nothing is written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "x.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "x.txt").read_text()
    'hello'
    """
    if role == "raw-log":
        overwrite = False
    target = check_target(path, role=role, overwrite=overwrite)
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


def atomic_write_text(path: str | os.PathLike, text: str, *, overwrite: bool = True,
                      role: str = "output") -> Path:
    """Write `text` (UTF-8) to `path` atomically (see :func:`atomic_path`) and return the path."""
    with atomic_path(path, overwrite=overwrite, role=role) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG atomically (see :func:`atomic_path`) and return the path.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : path-like
        The PNG file.
    dpi : int, keyword-only
        Resolution.

    Returns
    -------
    Path
    """
    target = Path(path)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight")
    return target


def jsonable(obj: Any) -> Any:
    """`obj` in plain JSON types, the one conversion every JSON writer uses.

    NaN and infinities become None (JSON has no NaN), complex numbers
    ``[re, im]``, NumPy scalars and arrays Python numbers and lists, paths
    strings.

    >>> jsonable({"a": float("nan"), "p": [complex(0.5, -0.1)], "n": 3})
    {'a': None, 'p': [[0.5, -0.1]], 'n': 3}
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(val) for k, val in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(x) for x in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):  # NumPy arrays and scalars
        return jsonable(obj.tolist())
    if isinstance(obj, bool) or obj is None or isinstance(obj, (int, str)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, complex):
        return [jsonable(obj.real), jsonable(obj.imag)]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def write_json_document(path: str | os.PathLike, doc: Any, *, overwrite: bool = True,
                        role: str = "output") -> Path:
    """Write a (validated) JSON document atomically: indented, UTF-8, a final newline.

    The one layout of pneusid's JSON files (model, gains, rig, manifest, report
    tables). A NaN or infinity is refused (``ValueError``): the writers convert
    through :func:`jsonable` or check their numbers first, so none reaches a file.

    >>> import tempfile, pathlib
    >>> p = write_json_document(pathlib.Path(tempfile.mkdtemp()) / "d.json", {"a": [1, 2.5]})
    >>> print(p.read_text(), end="")
    {
      "a": [
        1,
        2.5
      ]
    }
    """
    text = json.dumps(doc, indent=2, allow_nan=False, ensure_ascii=False) + "\n"
    return atomic_write_text(path, text, overwrite=overwrite, role=role)


def packaged_schema(name: str) -> dict:
    """The JSON Schema ``pneusid/schemas/<name>`` shipped with the package (a fresh dict).

    >>> packaged_schema("gains.schema.json")["type"]
    'object'
    """
    return json.loads(resources.files("pneusid").joinpath("schemas", name).read_text("utf-8"))


def sha256_of(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes (provenance of logs and models)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# --------------------------------------------------------------------------- JSON documents
class _NonFinite(float):
    """A JSON number that is not a finite double (``1e999``, ``NaN``), with its text."""

    text: str

    def __new__(cls, text: str, value: float):
        obj = super().__new__(cls, value)
        obj.text = text
        return obj


def _parse_float(text: str) -> float:
    v = float(text)
    return v if math.isfinite(v) else _NonFinite(text, v)


def _parse_constant(text: str) -> float:
    # json.loads accepts NaN/Infinity by default; none of our documents may
    # carry them (a gain that is not a finite number must not reach a target).
    return _NonFinite(text, float(text.replace("Infinity", "inf")))


def _json_path(parent: str, key: Any) -> str:
    if isinstance(key, int):
        return f"{parent}[{key}]"
    return f"{parent}.{key}" if key.isidentifier() else f"{parent}[{key!r}]"


def _bad_number(doc: Any) -> tuple[str, str] | None:
    """(JSON path, what is wrong) of the first number out of range, in document order."""
    stack: list[tuple[str, Any]] = [("$", doc)]
    while stack:  # iterative: a deeply nested document must not exhaust the stack
        where, node = stack.pop()
        if isinstance(node, dict):
            stack.extend((_json_path(where, k), v) for k, v in reversed(list(node.items())))
        elif isinstance(node, list):
            stack.extend((_json_path(where, i), v) for i, v in reversed(list(enumerate(node))))
        elif isinstance(node, _NonFinite):
            return where, f"non-finite number {node.text} is not allowed"
        elif isinstance(node, (int, float)) and not isinstance(node, bool) and abs(node) > MAX_ABS_NUMBER:
            shown = f"{node:.6g}" if isinstance(node, float) else f"an integer of {len(str(abs(node)))} digits"
            return where, f"{shown} is beyond any plausible value (|x| <= {MAX_ABS_NUMBER:g})"
    return None


def read_json_document(path: str | os.PathLike, *, format: str, version: int | tuple[int, ...],
                       error: type[Exception],
                       what: str) -> dict:
    """Read one of pneusid's versioned JSON documents and check its header.

    The model, gains and manifest files all start ``{"format": ..., "version": ...}``;
    this reads the file and checks that header and that every number is finite
    and plausible, so each reader then only validates its own schema.

    Parameters
    ----------
    path : path-like
        The file (a missing file raises FileNotFoundError).
    format : str, keyword-only
        The expected ``"format"`` value.
    version : int or tuple of int, keyword-only
        The version(s) this pneusid reads.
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
        A directory; not UTF-8 (a BOM is allowed); not JSON (line and column
        given), or nested too deep; a number that is NaN, infinite (``1e999``)
        or beyond :data:`MAX_ABS_NUMBER` (its JSON path given, e.g.
        ``$.pfc.K[0]``); not an object; a wrong format or version. The message
        names the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "d.json"
    >>> _ = p.write_text('{"format": "x", "version": 2}')
    >>> read_json_document(p, format="x", version=1, error=ValueError, what="x format")
    Traceback (most recent call last):
    ...
    ValueError: ...d.json: $.version: unsupported x format version 2 (this pneusid reads version 1)
    >>> _ = p.write_text('{"format": "x", "version": 1, "K": [0.5, 1e999]}')
    >>> read_json_document(p, format="x", version=1, error=ValueError, what="x format")
    Traceback (most recent call last):
    ...
    ValueError: ...d.json: $.K[1]: non-finite number 1e999 is not allowed in a x format file
    """
    p = Path(path)
    if p.is_dir():
        raise error(f"{p}: is a directory; expected a {what} JSON file")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start}); expected a UTF-8 JSON file") from None
    try:
        doc = json.loads(text, parse_float=_parse_float, parse_constant=_parse_constant)
    except json.JSONDecodeError as exc:
        raise error(f"{p}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    except RecursionError:
        raise error(f"{p}: not a {what} file (JSON nested too deeply)") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise error(f"{p}: not valid JSON ({exc})") from None
    bad = _bad_number(doc)
    if bad is not None:
        raise error(f"{p}: {bad[0]}: {bad[1]} in a {what} file")
    if not isinstance(doc, dict):
        raise error(f"{p}: expected a JSON object; got {type(doc).__name__}")
    if doc.get("format") != format:
        raise error(f"{p}: $.format: expected {format!r}; got {_short(doc.get('format'))}")
    versions = (version,) if isinstance(version, int) else tuple(version)
    if doc.get("version") not in versions or isinstance(doc.get("version"), bool):
        names = [str(x) for x in versions]
        readable = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
        raise error(
            f"{p}: $.version: unsupported {what} version {_short(doc.get('version'))} "
            f"(this pneusid reads version{'s' if len(versions) > 1 else ''} {readable})"
        )
    return doc


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
