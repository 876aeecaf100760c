"""One converter per kind of input: the argument checks every module uses.

In the style of python-control's ``_ssmatrix`` and scipy.signal's
``_valid_inputs``: each helper converts one kind of argument and checks it,
and its message names the argument (``name``, which is the option the user
typed when the caller is the command line, e.g. ``"--step"``), what is
accepted and what came. The algorithms then read as the mathematics.

Every helper raises the same two exceptions for the same defects:

- :class:`pneusid.errors.ParameterTypeError` (a ``TypeError``) when the value
  is of the wrong type: a string, ``None`` or a bool where a number belongs;
- :class:`pneusid.errors.ParameterError` (a ``ValueError``) when the value
  has the right type but is out of range, not finite or of the wrong shape.

Both subclass :class:`pneusid.errors.PneusidError`, so the command line turns
either into exit status 2 with the one-line message.

Examples
--------
>>> integer(3.0, "n1", minimum=1)
3
>>> integer("3", "na")
Traceback (most recent call last):
...
pneusid.errors.ParameterTypeError: na must be an integer; got '3' (str)
>>> real(1e999, "--u-limit", minimum=0, include_minimum=False)
Traceback (most recent call last):
...
pneusid.errors.ParameterError: --u-limit must be a finite number > 0; got inf
"""

from __future__ import annotations

import logging
import math
import numbers
import warnings
from typing import Any, Iterable

import numpy as np

from pneusid.errors import ParameterError, ParameterTypeError

# Where progress=True reports (see progress).
_LOG = logging.getLogger("pneusid")

__all__ = [
    "describe",
    "real",
    "positive",
    "integer",
    "seed",
    "choice",
    "flag",
    "instance",
    "vector",
    "complex_vector",
    "matrix",
    "signal",
    "array",
    "progress",
    "readonly",
    "renamed",
    "renamed_attribute",
]


def describe(value: Any) -> str:
    """``repr`` of a value for a message, with its type where the repr hides it.

    >>> describe("3"), describe(2.5), describe(None)
    ("'3' (str)", '2.5', 'None')
    """
    if isinstance(value, str):
        text = repr(value if len(value) <= 60 else value[:57] + "...")
        return f"{text} (str)"
    if value is None or isinstance(value, (bool, np.bool_)):
        return repr(bool(value)) if value is not None else "None"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, numbers.Complex):
        return repr(complex(value))
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape}"
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def _range_text(minimum, maximum, include_minimum, include_maximum) -> str:
    parts = []
    if minimum is not None:
        parts.append(f"{'>=' if include_minimum else '>'} {minimum:g}")
    if maximum is not None:
        parts.append(f"{'<=' if include_maximum else '<'} {maximum:g}")
    return " and ".join(parts)


def _check_range(v, name, what, minimum, maximum, include_minimum, include_maximum, shown):
    low_bad = minimum is not None and (v < minimum if include_minimum else v <= minimum)
    high_bad = maximum is not None and (v > maximum if include_maximum else v >= maximum)
    if low_bad or high_bad:
        rng = _range_text(minimum, maximum, include_minimum, include_maximum)
        raise ParameterError(f"{name} must be {what} {rng}; got {shown}")


def real(
    value: Any,
    name: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    include_minimum: bool = True,
    include_maximum: bool = True,
) -> float:
    """A finite real number (Python or NumPy scalar) as a ``float``, in range.

    Parameters
    ----------
    value : object
        The argument.
    name : str
        Its name in messages (a keyword argument's name, or a CLI option).
    minimum, maximum : float or None, keyword-only
        Bounds; None leaves that side open.
    include_minimum, include_maximum : bool, keyword-only
        Whether each bound itself is allowed.

    Returns
    -------
    float

    Raises
    ------
    ParameterTypeError
        Not a real number (strings, None, bools, complex numbers).
    ParameterError
        NaN, infinite or out of range.

    Examples
    --------
    >>> real(0.95, "lam", minimum=0, maximum=1, include_minimum=False, include_maximum=False)
    0.95
    >>> real(1.0, "lam", minimum=0, maximum=1, include_minimum=False, include_maximum=False)
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: lam must be a finite number > 0 and < 1; got 1.0
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterTypeError(f"{name} must be a real number; got {describe(value)}")
    v = float(value)
    if not math.isfinite(v):
        rng = _range_text(minimum, maximum, include_minimum, include_maximum)
        raise ParameterError(f"{name} must be a finite number{' ' + rng if rng else ''}; got {v!r}")
    _check_range(v, name, "a finite number", minimum, maximum, include_minimum, include_maximum, repr(v))
    return v


def positive(value: Any, name: str, *, maximum: float | None = None) -> float:
    """A finite real number > 0 (and <= `maximum` if given), as a ``float``.

    >>> positive(0.01, "ts_s")
    0.01
    >>> positive(-1, "--timeout")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: --timeout must be a finite number > 0; got -1.0
    """
    return real(value, name, minimum=0.0, include_minimum=False, maximum=maximum)


def integer(value: Any, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer (an integral-valued real number is accepted: ``2.0`` -> 2).

    Raises
    ------
    ParameterTypeError
        Not a number, a bool, or a string such as ``'3'``.
    ParameterError
        A non-integral value (2.5), or out of range.

    Examples
    --------
    >>> integer(2, "n1", minimum=1, maximum=500)
    2
    >>> integer(0, "n1", minimum=1)
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: n1 must be an integer >= 1; got 0
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterTypeError(f"{name} must be an integer; got {describe(value)}")
    if not isinstance(value, numbers.Integral):
        v = float(value)
        if not math.isfinite(v) or v != int(v):
            raise ParameterError(f"{name} must be an integer; got {describe(value)}")
    iv = int(value)
    _check_range(iv, name, "an integer", minimum, maximum, True, True, str(iv))
    return iv


def seed(value: Any, name: str = "seed") -> int:
    """A seed for ``numpy.random.default_rng``: an integer >= 0.

    >>> seed(-1)
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: seed must be an integer >= 0; got -1
    """
    return integer(value, name, minimum=0)


def choice(value: Any, name: str, choices: Iterable[Any]) -> Any:
    """One of `choices` (compared with ``==``), returned unchanged.

    >>> choice("vertical", "orientation", ("horizontal", "vertical"))
    'vertical'
    >>> choice("up", "orientation", ("horizontal", "vertical"))
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: orientation must be one of 'horizontal', 'vertical'; got 'up'
    """
    options = tuple(choices)
    try:
        ok = any(value == c and type(value) is type(c) for c in options)
    except Exception:  # an exotic object whose == raises
        ok = False
    if not ok:
        listed = ", ".join(repr(c) for c in options)
        shown = repr(value) if isinstance(value, (str, type(None))) else describe(value)
        raise ParameterError(f"{name} must be one of {listed}; got {shown}")
    return value


def flag(value: Any, name: str) -> bool:
    """A bool (``True``/``False``, or NumPy's bool); no truthiness of other types.

    >>> flag(np.True_, "force")
    True
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ParameterTypeError(f"{name} must be True or False; got {describe(value)}")


def instance(value: Any, name: str, types: type | tuple[type, ...], what: str | None = None) -> Any:
    """`value` unchanged if it is an instance of `types` (a result object such as a
    design or a set of options), else :class:`ParameterTypeError` naming `what` it must be.

    >>> instance(3, "n", int)
    3
    >>> instance({"K": 1}, "design", tuple, "a pneusid.pfc.PfcDesign")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterTypeError: design must be a pneusid.pfc.PfcDesign; got {'K': 1} (dict)
    """
    if isinstance(value, types):
        return value
    if what is None:
        names = types if isinstance(types, tuple) else (types,)
        what = " or ".join(f"a {t.__module__}.{t.__qualname__}" for t in names)
    raise ParameterTypeError(f"{name} must be {what}; got {describe(value)}")


def _as_float_array(value: Any, name: str) -> np.ndarray:
    if isinstance(value, (str, bytes)) or value is None:
        raise ParameterTypeError(f"{name} must be an array of real numbers; got {describe(value)}")
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as exc:  # ragged nested sequences
        raise ParameterError(f"{name} must be a rectangular array of real numbers ({exc})") from None
    if arr.dtype == object or arr.dtype.kind in "USVMmc":
        if arr.dtype.kind == "c":
            raise ParameterTypeError(f"{name} must hold real numbers; got complex values")
        # numpy would parse ["3"] as 3.0: a string is refused inside an array as it is alone
        if arr.dtype.kind in "USV" or any(isinstance(x, (str, bytes)) for x in arr.ravel().tolist()):
            raise ParameterTypeError(f"{name} must hold real numbers only; got {describe(value)}")
        try:
            arr = arr.astype(float)
        except (ValueError, TypeError):
            raise ParameterTypeError(f"{name} must hold real numbers only; got {describe(value)}") from None
    if arr.dtype.kind == "b":
        raise ParameterTypeError(f"{name} must hold real numbers; got booleans")
    return np.array(arr, dtype=float)


def _first_nonfinite(arr: np.ndarray) -> tuple[int, ...] | None:
    bad = ~np.isfinite(arr)
    if not bad.any():
        return None
    return tuple(int(i) for i in np.argwhere(bad)[0])


def _check_vector(arr: np.ndarray, name: str, size, min_size: int, finite: bool) -> None:
    """Shape, size and finiteness of a real or complex vector (vector, complex_vector)."""
    if arr.ndim != 1:
        raise ParameterError(f"{name} must be a vector (1-D); got shape {arr.shape}")
    if size is not None and arr.size != size:
        raise ParameterError(f"{name} must hold {size} entries; got {arr.size}")
    if size is None and arr.size < min_size:
        raise ParameterError(f"{name} must hold at least {min_size} entries; got {arr.size}")
    if finite:
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            x = arr[bad[0]]
            shown = repr(float(x)) if np.isrealobj(arr) else repr(complex(x))
            raise ParameterError(f"{name} must be finite; entry {int(bad[0])} is {shown}")


def vector(
    value: Any,
    name: str,
    *,
    size: int | None = None,
    min_size: int = 1,
    finite: bool = True,
) -> np.ndarray:
    """A 1-D float array (a scalar becomes one entry; (n, 1) and (1, n) are flattened).

    Parameters
    ----------
    value : array_like
    name : str
    size : int or None, keyword-only
        Exact number of entries required.
    min_size : int, keyword-only
        Least number of entries (ignored when `size` is given).
    finite : bool, keyword-only
        Refuse NaN and inf (the message names the first bad entry).

    Examples
    --------
    >>> vector([[1.0], [2.0]], "B", size=2)
    array([1., 2.])
    >>> vector([1.0, float("nan")], "K")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: K must be finite; entry 1 is nan
    """
    arr = _as_float_array(value, name)
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    elif arr.ndim == 0:
        arr = arr.reshape(1)
    _check_vector(arr, name, size, min_size, finite)
    return arr


def matrix(
    value: Any,
    name: str,
    *,
    square: bool = False,
    rows: int | None = None,
    cols: int | None = None,
    finite: bool = True,
) -> np.ndarray:
    """A 2-D float array, checked as python-control's ``_ssmatrix`` does.

    Examples
    --------
    >>> matrix([[0.5]], "A", square=True)
    array([[0.5]])
    >>> matrix([[1.0, 2.0]], "A", square=True)
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: A must be a square matrix; got shape (1, 2)
    """
    arr = _as_float_array(value, name)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2:
        raise ParameterError(f"{name} must be a 2-D matrix; got shape {arr.shape}")
    if square and arr.shape[0] != arr.shape[1]:
        raise ParameterError(f"{name} must be a square matrix; got shape {arr.shape}")
    if rows is not None and arr.shape[0] != rows:
        raise ParameterError(f"{name} has the wrong number of rows; expected {rows} instead of {arr.shape[0]}")
    if cols is not None and arr.shape[1] != cols:
        raise ParameterError(
            f"{name} has the wrong number of columns; expected {cols} instead of {arr.shape[1]}"
        )
    if finite:
        bad = _first_nonfinite(arr)
        if bad is not None:
            raise ParameterError(f"{name} must be finite; entry [{bad[0]}, {bad[1]}] is {float(arr[bad])!r}")
    return arr


def signal(value: Any, name: str, *, min_samples: int = 2, finite: bool = True) -> np.ndarray:
    """A sampled signal: 1-D float array of at least `min_samples` samples.

    Non-finite samples are named by their index (0-based, as in the array).

    Examples
    --------
    >>> signal([0.0, 1.0, 2.0], "u")
    array([0., 1., 2.])
    >>> signal([0.0], "setpoint_mm")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: setpoint_mm must hold at least 2 samples; got 1
    """
    arr = _as_float_array(value, name)
    if arr.ndim == 2 and 1 in arr.shape and arr.size > 1:
        arr = arr.reshape(-1)
    if arr.ndim != 1:
        raise ParameterError(f"{name} must be a 1-D signal; got shape {arr.shape}")
    if arr.size < min_samples:
        raise ParameterError(f"{name} must hold at least {min_samples} samples; got {arr.size}")
    if finite:
        bad = _first_nonfinite(arr)
        if bad is not None:
            raise ParameterError(f"{name} must be finite; sample {bad[0]} is {float(arr[bad])!r}")
    return arr


def complex_vector(value: Any, name: str, *, size: int | None = None, min_size: int = 1,
                   finite: bool = True) -> np.ndarray:
    """A 1-D complex array (real numbers allowed), e.g. requested poles.

    Examples
    --------
    >>> complex_vector([0.5, 0.1 + 0.2j, 0.1 - 0.2j], "poles", size=3)
    array([0.5+0.j , 0.1+0.2j, 0.1-0.2j])
    >>> complex_vector("0.1 0.2", "poles")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterTypeError: poles must be an array of numbers; got '0.1 0.2' (str)
    """
    if isinstance(value, (str, bytes)) or value is None:
        raise ParameterTypeError(f"{name} must be an array of numbers; got {describe(value)}")
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as exc:
        raise ParameterError(f"{name} must be a rectangular array of numbers ({exc})") from None
    items = np.asarray(value, dtype=object).ravel().tolist()  # the entries as given (True stays a bool)
    if arr.dtype.kind not in "iufc" or any(isinstance(x, (bool, np.bool_, str, bytes)) for x in items):
        raise ParameterTypeError(f"{name} must hold numbers only; got {describe(value)}")
    arr = np.array(arr, dtype=complex)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    _check_vector(arr, name, size, min_size, finite)
    return arr


def array(
    value: Any,
    name: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    ndim: int | None = None,
    min_ndim: int = 0,
    what: str = "a finite number",
) -> np.ndarray:
    """A float array of any shape, every entry finite and inside [minimum, maximum].

    The message names the first bad entry by its index (an integer for 1-D
    arrays, a tuple otherwise), e.g. a command sample out of the PWM range.

    Parameters
    ----------
    value : array_like
    name : str
    minimum, maximum : float or None, keyword-only
        Bounds, both included; None leaves that side open.
    ndim : int or None, keyword-only
        Exact number of dimensions required.
    min_ndim : int, keyword-only
        Least number of dimensions (1 refuses a scalar).
    what : str, keyword-only
        What an entry is, for the message ("a finite command").

    Examples
    --------
    >>> array([0, 128, 255], "duty", minimum=0, maximum=255)
    array([  0., 128., 255.])
    >>> array([0, 300], "duty", minimum=0, maximum=255, what="a duty")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: duty[1] = 300.0; expected a duty in 0..255
    """
    arr = _as_float_array(value, name)
    if ndim is not None and arr.ndim != ndim:
        raise ParameterError(f"{name} must have {ndim} dimension(s); got shape {arr.shape}")
    if arr.ndim < min_ndim:
        raise ParameterError(f"{name} must have at least {min_ndim} dimension(s); got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if minimum is not None:
        bad |= arr < minimum
    if maximum is not None:
        bad |= arr > maximum
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        where = f"[{index[0]}]" if len(index) == 1 else (f"[{index}]" if index else "")
        lo = "-inf" if minimum is None else f"{minimum:g}"
        hi = "inf" if maximum is None else f"{maximum:g}"
        rng = f" in {lo}..{hi}" if minimum is not None or maximum is not None else ""
        raise ParameterError(f"{name}{where} = {float(arr[index])!r}; expected {what}{rng}")
    return arr


def progress(value: Any, name: str = "progress", *, line=None):
    """A progress callback: None (or False) for none, True for lines logged, or a callable.

    True becomes a function that logs ``line(*args)`` (default: its single
    argument) at INFO on the ``pneusid`` logger (:mod:`logging`): the library
    reports, the application decides whether and where it is shown (the CLI
    and the notebooks pass a callable that prints); a callable is returned unchanged.

    >>> import logging, sys
    >>> log, shown = logging.getLogger("pneusid"), logging.StreamHandler(sys.stdout)
    >>> log.addHandler(shown); log.setLevel(logging.INFO)
    >>> report = progress(True, line=lambda done, total: f"{done}/{total}")
    >>> report(1, 3)
    1/3
    >>> log.removeHandler(shown); log.setLevel(logging.NOTSET)
    >>> progress("yes")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterTypeError: progress must be None, True or a callable; got 'yes' (str)
    """
    if value is None or value is False:
        return None
    if value is True:
        text = line if line is not None else str
        return lambda *args: _LOG.info("%s", text(*args))
    if not callable(value):
        raise ParameterTypeError(f"{name} must be None, True or a callable; got {describe(value)}")
    return value


def readonly(value: Any, dtype=float) -> np.ndarray:
    """A read-only copy of `value` as an array of `dtype`: the arrays of frozen results
    (a design, a model, an estimate) cannot be changed behind their back.

    >>> a = readonly([1, 2])
    >>> a, a.flags.writeable
    (array([1., 2.]), False)
    >>> readonly([3], int).dtype.kind
    'i'
    """
    a = np.array(value, dtype=dtype)
    a.setflags(write=False)
    return a


def renamed(value: Any, name: str, old_value: Any, old_name: str) -> Any:
    """The value of a keyword given under its new `name` or, with a DeprecationWarning,
    under its `old_name` (None: not given); both given is refused.

    >>> import warnings
    >>> renamed(0.01, "ts_s", None, "ts")
    0.01
    >>> with warnings.catch_warnings(record=True) as seen:
    ...     warnings.simplefilter("always")
    ...     renamed(None, "ts_s", 0.02, "ts"), str(seen[0].message)
    (0.02, 'ts= is deprecated: call it ts_s= (the sample time in seconds)')
    >>> renamed(0.01, "ts_s", 0.02, "ts")
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterTypeError: give ts_s= or its old name ts=, not both
    """
    if old_value is None:
        return value
    if value is not None:
        raise ParameterTypeError(f"give {name}= or its old name {old_name}=, not both")
    what = " (the sample time in seconds)" if name == "ts_s" else ""
    warnings.warn(f"{old_name}= is deprecated: call it {name}={what}", DeprecationWarning, stacklevel=3)
    return old_value


def renamed_attribute(module: str, name: str, renamed: dict[str, str], namespace: dict[str, Any]) -> Any:
    """The object a module's old public `name` now goes by, with a DeprecationWarning
    naming the new one: the body of that module's ``__getattr__`` (PEP 562) for one
    release after a rename; any other name raises the usual ``AttributeError``.

    Parameters
    ----------
    module : str
        The module's ``__name__``.
    name : str
        The attribute asked for.
    renamed : dict of str to str
        Old name → new name.
    namespace : dict
        The module's ``globals()``, holding the new names.

    Returns
    -------
    object
        ``namespace[renamed[name]]``.

    Raises
    ------
    AttributeError
        `name` is not an old name.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as seen:
    ...     warnings.simplefilter("always")
    ...     renamed_attribute("pkg.mod", "go", {"go": "run"}, {"run": len}) is len, str(seen[0].message)
    (True, 'pkg.mod.go is deprecated: call it pkg.mod.run')
    >>> renamed_attribute("pkg.mod", "stop", {"go": "run"}, {"run": len})
    Traceback (most recent call last):
    ...
    AttributeError: module 'pkg.mod' has no attribute 'stop'
    """
    if name not in renamed:
        raise AttributeError(f"module {module!r} has no attribute {name!r}")
    # stacklevel 3: past this helper and the module's __getattr__, to the line that used the old name
    warnings.warn(f"{module}.{name} is deprecated: call it {module}.{renamed[name]}", DeprecationWarning,
                  stacklevel=3)
    return namespace[renamed[name]]
