"""Compile generated C with the machine's compiler and load it into Python.

The C that pneusid writes for a target -- the PFC-O header of
:func:`pneusid.codegen.c_header`, the guarded excitation of
:func:`pneusid.codegen.excitation_header` -- is checked here before it reaches
one: compiled by the machine's C compiler (``cc``, else ``gcc``) with the
strict flags :data:`CFLAGS` (C99, every warning an error), as a shared library
loaded with :mod:`ctypes`, so Python can run it sample by sample against its
own definition (``pneusid codegen --check``, the tests).

``-ffp-contract=off`` keeps the compiler from fusing ``a*b + c`` into one
rounding (GCC does by default in GNU mode on FMA targets): the generated C
then computes what :mod:`pneusid.law` computes, bit for bit.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
from collections.abc import Mapping
from pathlib import Path

from pneusid.errors import CodegenError

__all__ = ["CFLAGS", "COMPILERS", "CompilerNotFoundError", "find_compiler", "compile_object",
           "build_library"]

#: The flags every check compiles with: C99, all warnings, warnings as errors,
#: no fused multiply-add (the bit-for-bit comparison with Python).
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-ffp-contract=off")

#: Compiler commands tried in order.
COMPILERS = ("cc", "gcc")

_TIMEOUT_S = 120


class CompilerNotFoundError(CodegenError):
    """No C compiler on this machine: the generated C cannot be checked here."""


def find_compiler() -> str:
    """The path of the first of :data:`COMPILERS` on ``PATH``.

    Returns
    -------
    str

    Raises
    ------
    CompilerNotFoundError
        Neither ``cc`` nor ``gcc`` is on ``PATH``.

    Examples
    --------
    >>> import shutil
    >>> find_compiler() == (shutil.which("cc") or shutil.which("gcc"))  # doctest: +SKIP
    True
    """
    for name in COMPILERS:
        path = shutil.which(name)
        if path:
            return path
    raise CompilerNotFoundError(
        f"no C compiler on this machine ({' or '.join(COMPILERS)} not found on PATH): the "
        "generated C cannot be compiled or checked here"
    )


def _write_sources(folder: Path, sources: Mapping[str, str]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in sources.items():
        if Path(name).name != name:
            raise CodegenError(f"source file names must be bare names; got {name!r}")
        (folder / name).write_text(text, encoding="utf-8")


def _compile(args: list[str], what: str) -> None:
    proc = subprocess.run(args, capture_output=True, text=True, timeout=_TIMEOUT_S)
    if proc.returncode != 0:
        detail = " ".join((proc.stderr or proc.stdout).split())
        raise CodegenError(f"{what} does not compile with {' '.join(args[:1] + list(CFLAGS))}: {detail}")


def compile_object(sources: Mapping[str, str], main: str, *, folder: str | os.PathLike | None = None,
                   extra_flags: tuple[str, ...] = ()) -> Path:
    """Compile one translation unit (no link): does this C build with :data:`CFLAGS`?

    Parameters
    ----------
    sources : mapping of str to str
        File name -> text, written side by side (headers and the ``.c`` file).
    main : str
        The ``.c`` file of `sources` to compile.
    folder : path-like, keyword-only, optional
        Where to write the files (default: a new temporary folder).
    extra_flags : tuple of str, keyword-only
        More compiler flags after :data:`CFLAGS`.

    Returns
    -------
    pathlib.Path
        The object file.

    Raises
    ------
    CompilerNotFoundError
        No compiler.
    CodegenError
        The C does not compile (the message carries the compiler's diagnostics).
    """
    compiler = find_compiler()
    where = Path(tempfile.mkdtemp(prefix="pneusid-c-") if folder is None else folder)
    _write_sources(where, sources)
    obj = where / (Path(main).stem + ".o")
    _compile([compiler, *CFLAGS, *extra_flags, f"-I{where}", "-c", str(where / main), "-o", str(obj)],
             main)
    return obj


def build_library(sources: Mapping[str, str], main: str, *, folder: str | os.PathLike | None = None
                  ) -> ctypes.CDLL:
    """Compile `main` (with the headers of `sources`) as a shared library and load it.

    Parameters
    ----------
    sources : mapping of str to str
        File name -> text (headers and the ``.c`` file defining the exported functions).
    main : str
        The ``.c`` file of `sources`.
    folder : path-like, keyword-only, optional
        Where to write the files and the library (default: a new temporary folder).

    Returns
    -------
    ctypes.CDLL
        The loaded library; declare its functions' ``argtypes``/``restype`` before calling.

    Raises
    ------
    CompilerNotFoundError
        No compiler.
    CodegenError
        The C does not compile or link.
    """
    compiler = find_compiler()
    where = Path(tempfile.mkdtemp(prefix="pneusid-c-") if folder is None else folder)
    _write_sources(where, sources)
    lib = where / (Path(main).stem + ".so")
    _compile([compiler, *CFLAGS, "-fPIC", "-shared", f"-I{where}", str(where / main), "-o", str(lib),
              "-lm"], main)
    return ctypes.CDLL(str(lib))
