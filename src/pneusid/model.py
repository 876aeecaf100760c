"""One model type: a discrete SISO model as polynomials in z^-1, and its one
conversion to and from python-control.

The layout is MATLAB's (``idpoly``, ``arx``)::

    A(z^-1) y(k) = B(z^-1) u(k)
    a = [1, a1, ..., a_na]           (monic)
    b = [0]*nk + [b1, ..., b_nb]     (nk leading zeros: the input delay)

The paper's eq. (1) is such a model (u in PWM counts, y in mm, Ts = 0.01 s).
:class:`PolynomialModel` holds it; :class:`pneusid.ident.regression.ArxResult` and
:class:`pneusid.ident.modelfile.ModelFile` are composed of one (their ``.model``),
and :func:`as_model` turns anything the package accepts as "a model" into one,
refusing the rest with a message that names the argument.

The conversion to a :class:`control.TransferFunction` multiplies both
polynomials by z^n, n = max(len(a), len(b)) - 1, which gives the coefficient
lists in descending powers of z that python-control (and ``np.roots``) expect;
the conversion back divides by the leading denominator coefficient. Both are
written here only.

A model may also carry what the identification found beside its polynomials:
the operating point it describes deviations about (:class:`Offsets`,
``y - y0 = B/A (u - u0)``, MATLAB's ``getTrend``/``retrend``), whether its pole
at z = 1 was imposed (``integrator``: the position model of a cylinder), and
for a Hammerstein model the static input nonlinearity in front of B/A
(:class:`InputNonlinearity`: a deadband and a gain per direction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pneusid import _validate as v
from pneusid import law
from pneusid.errors import ParameterError, ParameterTypeError

if TYPE_CHECKING:  # python-control is imported where a conversion needs it (start-up of the CLI)
    import control

__all__ = ["STRUCTURES", "Offsets", "InputNonlinearity", "PolynomialModel", "ComposedModel", "as_model",
           "polynomials", "check_discrete_siso"]

#: Model structures a :class:`PolynomialModel` can carry (how it was identified):
#: ARX (A y = B u + e), ARX with a known pole at z = 1 (the increments fitted),
#: output error (y = B/F u + e), polynomial NARX (its linearisation at the
#: operating point is the polynomial model) and Hammerstein (a static input
#: nonlinearity in front of B/A).
STRUCTURES = ("arx", "arx-integrator", "oe", "ss", "narx", "hammerstein")

# |A(1)| below this (relative to sum |a_i|) is a pole at z = 1.
_INTEGRATOR_RTOL = 1e-9

_DEFAULT_INPUT_UNIT = "PWM counts"
_DEFAULT_OUTPUT_UNIT = "mm"


def polynomials(a: Any, b: Any, *, name: str = "model") -> tuple[np.ndarray, np.ndarray]:
    """MATLAB-layout polynomials ``a`` (monic) and ``b`` as finite float arrays.

    Parameters
    ----------
    a, b : array_like
        Coefficients in ascending powers of z^-1.
    name : str, keyword-only
        What the polynomials belong to, for messages (``"model a"``; "" for
        plain ``"a"``).

    Returns
    -------
    a, b : ndarray, shape (na + 1,) and (nk + nb,)

    Raises
    ------
    ParameterTypeError
        Not arrays of real numbers.
    ParameterError
        Not 1-D, not finite, or ``a[0] != 1``.

    Examples
    --------
    >>> polynomials([1, -0.5], [0, 2])
    (array([ 1. , -0.5]), array([0., 2.]))
    >>> polynomials([2, -1], [0, 1])
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: model a must be monic, [1, a1, ...] in powers of z^-1; got a[0] = 2.0
    """
    prefix = f"{name} " if name else ""
    a = v.vector(a, f"{prefix}a")
    b = v.vector(b, f"{prefix}b")
    if a[0] != 1.0:
        raise ParameterError(
            f"{prefix}a must be monic, [1, a1, ...] in powers of z^-1; got a[0] = {float(a[0])!r}"
        )
    return a, b


def check_discrete_siso(sys: Any, name: str = "model") -> float:
    """The sample time of a discrete single-input single-output python-control system.

    Raises
    ------
    ParameterError
        MIMO, continuous-time, or discrete with an unspecified sample time (``dt=True``).
    """
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ParameterError(
            f"{name} must be SISO (one input, one output); got {sys.ninputs} inputs and "
            f"{sys.noutputs} outputs"
        )
    dt = sys.dt
    if dt is True:
        raise ParameterError(f"{name} must have a numeric sample time; got dt=True (unspecified)")
    if dt is None or dt is False or dt == 0:
        raise ParameterError(f"{name} must be discrete-time (dt > 0); got a continuous-time model")
    return float(dt)


@dataclass(frozen=True)
class Offsets:
    """The operating point a model describes deviations about: ``y - y0 = G (u - u0)``.

    MATLAB keeps the same two numbers as a data set's trend (``getTrend``:
    ``InputOffset``, ``OutputOffset``) and applies them to new data with
    ``detrend(data, T)`` / ``retrend``. For the rig: ``u0`` in PWM counts, ``y0``
    in mm. A model with an imposed integrator has no output equilibrium, so its
    ``y0`` only shifts the position reference; its ``u0`` is the command at
    which the rod holds still.

    Examples
    --------
    >>> o = Offsets(u0=2.0, y0=100.0)
    >>> o.remove(np.array([2.0, 3.0]), np.array([100.0, 101.5]))
    (array([0., 1.]), array([0. , 1.5]))
    >>> o.restore_output(np.array([0.0, 1.5])).tolist()
    [100.0, 101.5]
    """

    u0: float = 0.0
    y0: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "u0", v.real(self.u0, "offsets u0"))
        object.__setattr__(self, "y0", v.real(self.y0, "offsets y0"))

    def remove(self, u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Deviations ``(u - u0, y - y0)`` of measured data."""
        return np.asarray(u, dtype=float) - self.u0, np.asarray(y, dtype=float) - self.y0

    def restore_output(self, y_deviation: np.ndarray) -> np.ndarray:
        """A model output (deviation) back in the measured units: ``y0 + y``."""
        return np.asarray(y_deviation, dtype=float) + self.y0


@dataclass(frozen=True)
class InputNonlinearity:
    """Static input nonlinearity of a Hammerstein model: a deadband and a gain per direction.

    ::

        v = gain_positive (u - deadband_positive)    u >  deadband_positive
        v = 0                                        -deadband_negative <= u <= deadband_positive
        v = gain_negative (u + deadband_negative)    u < -deadband_negative

    The linear block B/A is then driven by ``v``. On the rig the two valves
    move the rod at different speeds (extension slower than retraction), and a
    valve opens only beyond some duty; ``v`` is the command the linear block
    sees. The scale is shared with B: a Hammerstein estimate fixes
    ``gain_positive = 1`` and B carries the extension speed.

    Examples
    --------
    >>> f = InputNonlinearity(deadband_positive=10.0, deadband_negative=5.0, gain_negative=1.2)
    >>> f(np.array([-255.0, -3.0, 0.0, 8.0, 255.0])).tolist()
    [-300.0, 0.0, 0.0, 0.0, 245.0]
    >>> f.inverse(np.array([-300.0, 0.0, 245.0])).tolist()
    [-255.0, 0.0, 255.0]
    """

    deadband_positive: float = 0.0
    deadband_negative: float = 0.0
    gain_positive: float = 1.0
    gain_negative: float = 1.0

    def __post_init__(self) -> None:
        for name in ("deadband_positive", "deadband_negative"):
            object.__setattr__(self, name, v.real(getattr(self, name), name, minimum=0.0))
        for name in ("gain_positive", "gain_negative"):
            object.__setattr__(self, name, v.positive(getattr(self, name), name))

    def __call__(self, u: Any) -> np.ndarray:
        """``v = f(u)``, element-wise."""
        return law.input_map(np.asarray(u, dtype=float), 0.0, *self.parameters)

    def inverse(self, v_cmd: Any) -> np.ndarray:
        """The command of least magnitude that gives ``v``: ``u = f^-1(v)`` (0 for v = 0).

        What a controller designed on the linear block applies to the rig:
        it computes the ``v`` it wants and sends ``u = inverse(v)``.
        """
        return law.input_inverse(np.asarray(v_cmd, dtype=float), 0.0, *self.parameters)

    @property
    def parameters(self) -> tuple[float, float, float, float]:
        """``(deadband_positive, deadband_negative, gain_positive, gain_negative)``, as
        :func:`pneusid.law.input_map` takes them."""
        return (self.deadband_positive, self.deadband_negative, self.gain_positive, self.gain_negative)


@dataclass(frozen=True, eq=False)
class PolynomialModel:
    """A discrete SISO model ``A(z^-1) y = B(z^-1) u`` in MATLAB's layout.

    Attributes
    ----------
    a : ndarray, shape (na + 1,)
        ``[1, a1, ..., a_na]`` (read-only).
    b : ndarray, shape (nk + nb,)
        ``[0]*nk + [b1, ..., b_nb]`` (read-only).
    ts_s : float
        Sample time in seconds.
    input_unit, output_unit : str
        Units of u and y (the rig: "PWM counts", "mm").
    structure : str
        How the model was identified (:data:`STRUCTURES`; default "arx").
    offsets : Offsets
        The operating point: the polynomials relate ``u - u0`` to ``y - y0``
        (default 0, 0: the measured units themselves).
    integrator : bool
        True when the pole at z = 1 was imposed (A = A_delta (1 - z^-1)), not
        estimated; then A(1) must be 0. A position model of a cylinder has it.
    nonlinearity : InputNonlinearity or None
        For a Hammerstein model, the static map in front of B/A (B/A is then
        from ``v = f(u - u0)`` to ``y - y0``); None otherwise.
    output_error : bool
        The noise model: False for the equation-error (ARX) form
        ``A y = B u + e`` (noise model 1/A: one-step prediction uses past
        outputs), True for output error ``y = B/A u + e`` (noise model 1: the
        prediction is the simulation). True for structure "oe".

    Examples
    --------
    >>> m = PolynomialModel([1, -1.932, 1.09, -0.1577], [0, 0.001269, 0.0004517, -0.0003498], 0.01)
    >>> m.na, m.nb, m.nk, m.stable
    (3, 3, 1, True)
    >>> np.round(np.sort(m.poles.real), 4).tolist(), np.round(np.sort(m.zeros.real), 4).tolist()
    ([0.222, 0.7113, 0.9987], [-0.7323, 0.3764])
    >>> back = PolynomialModel.from_transfer_function(m.transfer_function())
    >>> np.array_equal(back.a, m.a) and np.array_equal(back.b, m.b)
    True
    """

    a: np.ndarray
    b: np.ndarray
    ts_s: float
    input_unit: str = _DEFAULT_INPUT_UNIT
    output_unit: str = _DEFAULT_OUTPUT_UNIT
    structure: str = "arx"
    offsets: Offsets = Offsets()
    integrator: bool = False
    nonlinearity: InputNonlinearity | None = None
    output_error: bool = False

    def __post_init__(self) -> None:
        a, b = polynomials(self.a, self.b)
        object.__setattr__(self, "a", v.readonly(a))
        object.__setattr__(self, "b", v.readonly(b))
        object.__setattr__(self, "ts_s", v.positive(self.ts_s, "ts_s"))
        for unit in ("input_unit", "output_unit"):
            if not isinstance(getattr(self, unit), str):
                raise ParameterTypeError(f"{unit} must be a string; got {v.describe(getattr(self, unit))}")
        v.choice(self.structure, "structure", STRUCTURES)
        v.instance(self.offsets, "offsets", Offsets)
        object.__setattr__(self, "integrator", v.flag(self.integrator, "integrator"))
        if self.integrator and abs(float(np.sum(a))) > _INTEGRATOR_RTOL * float(np.sum(np.abs(a))):
            raise ParameterError(
                f"integrator=True needs a pole at z = 1, i.e. sum(a) = A(1) = 0; got A(1) = {float(np.sum(a))!r}"
            )
        if self.nonlinearity is not None:
            v.instance(self.nonlinearity, "nonlinearity", InputNonlinearity)
        object.__setattr__(self, "output_error", v.flag(self.output_error, "output_error"))
        if self.structure in ("oe", "ss") and not self.output_error:
            raise ParameterError(f"structure={self.structure!r} is an output-error model: output_error must be True")
        if self.output_error and self.structure not in ("oe", "ss", "hammerstein"):
            raise ParameterError(f"output_error=True is the noise model of structures 'oe', 'ss' and 'hammerstein'; "
                                 f"got structure={self.structure!r}")
        if (self.nonlinearity is not None) != (self.structure == "hammerstein"):
            raise ParameterError(
                "nonlinearity is the input map of a Hammerstein model: give it exactly when "
                f"structure='hammerstein'; got structure={self.structure!r} and nonlinearity={self.nonlinearity!r}"
            )

    # -- structure --
    @property
    def na(self) -> int:
        """Number of poles of A (its degree in z^-1)."""
        return self.a.size - 1

    @property
    def nk(self) -> int:
        """Input delay in samples: the leading zeros of b."""
        nonzero = np.flatnonzero(self.b)
        return int(nonzero[0]) if nonzero.size else self.b.size

    @property
    def nb(self) -> int:
        """Number of B coefficients after the delay."""
        return self.b.size - self.nk

    @property
    def order(self) -> int:
        """n = max(len(a), len(b)) - 1, the order of the state-space realisation
        (delays beyond na add poles at the origin)."""
        return max(self.a.size, self.b.size) - 1

    # -- the one conversion --
    def _z_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) in descending powers of z: both polynomials times z^n."""
        n = self.order + 1
        num = np.concatenate([self.b, np.zeros(n - self.b.size)])
        den = np.concatenate([self.a, np.zeros(n - self.a.size)])
        num = np.trim_zeros(num, "f")
        return (num if num.size else np.zeros(1)), den

    def transfer_function(self) -> control.TransferFunction:
        """``B(z^-1)/A(z^-1)`` as a discrete :class:`control.TransferFunction` (dt = ts_s).

        Examples
        --------
        >>> tf = PolynomialModel([1, -0.5], [0, 2], 0.1).transfer_function()
        >>> tf.num[0][0], tf.den[0][0], tf.dt
        (array([2.]), array([ 1. , -0.5]), 0.1)
        """
        # python-control: loaded where a conversion needs it (start-up of the CLI)
        import control

        num, den = self._z_coefficients()
        return control.tf(num, den, self.ts_s)

    @classmethod
    def from_transfer_function(cls, tf: Any, *, input_unit: str = _DEFAULT_INPUT_UNIT,
                               output_unit: str = _DEFAULT_OUTPUT_UNIT,
                               name: str = "model") -> "PolynomialModel":
        """The polynomials of a discrete SISO :class:`control.TransferFunction`.

        The z-polynomials are divided by z^deg(den) and by the leading
        denominator coefficient: a and b both get deg(den) + 1 coefficients
        (the inverse of :meth:`transfer_function` when len(a) == len(b)).

        Raises
        ------
        ParameterTypeError
            `tf` is not a TransferFunction.
        ParameterError
            MIMO, continuous-time, improper (more zeros than poles), non-finite.
        """
        # python-control: loaded where a conversion needs it (start-up of the CLI)
        import control

        if not isinstance(tf, control.TransferFunction):
            raise ParameterTypeError(f"{name} must be a control.TransferFunction; got {v.describe(tf)}")
        dt = check_discrete_siso(tf, name)
        num = np.atleast_1d(np.asarray(tf.num[0][0], dtype=float))
        den = np.trim_zeros(np.atleast_1d(np.asarray(tf.den[0][0], dtype=float)), "f")
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))) or den.size == 0:
            raise ParameterError(f"{name} transfer function has non-finite or zero coefficients")
        num = np.trim_zeros(num, "f")
        if num.size > den.size:
            raise ParameterError(
                f"{name} is improper (numerator degree {num.size - 1} > denominator degree "
                f"{den.size - 1}): it cannot be causal"
            )
        a = den / den[0]
        b = np.concatenate([np.zeros(den.size - num.size), num]) / den[0]
        return cls(a=a, b=b, ts_s=dt, input_unit=input_unit, output_unit=output_unit)

    # -- properties --
    @property
    def poles(self) -> np.ndarray:
        """Poles in z: roots of z^n A(z^-1) (delays beyond na add poles at 0)."""
        return np.roots(self._z_coefficients()[1])

    @property
    def zeros(self) -> np.ndarray:
        """Zeros in z: roots of z^n B(z^-1)."""
        return np.roots(self._z_coefficients()[0])

    @property
    def stable(self) -> bool:
        """All poles strictly inside the unit circle (an imposed integrator's z = 1
        is not: see :attr:`free_poles` for the poles that were estimated)."""
        return bool(np.all(np.abs(self.poles) < 1.0))

    @property
    def free_poles(self) -> np.ndarray:
        """The estimated poles: all poles, less the imposed one at z = 1 when
        :attr:`integrator` is set (the roots of z^n A_delta(z^-1))."""
        if not self.integrator:
            return self.poles
        a_delta = np.polydiv(self._z_coefficients()[1], np.array([1.0, -1.0]))[0]
        return np.roots(a_delta)

    @property
    def dc_gain(self) -> float:
        """Steady-state gain ``B(1)/A(1)`` (±inf for a pure integrator, NaN for 0/0)."""
        den = float(np.sum(self.a))
        num = float(np.sum(self.b))
        if den == 0.0:
            return math.copysign(math.inf, num) if num != 0 else math.nan
        return num / den


class ComposedModel:
    """Read-through of a :class:`PolynomialModel` held as ``self.model``.

    What :class:`pneusid.ident.regression.ArxResult` and
    :class:`pneusid.ident.modelfile.ModelFile` share: they are composed of a model,
    and its polynomials, sample time, units, poles, zeros, stability, DC
    gain and transfer function are the model's own (not copies).
    """

    model: PolynomialModel

    @property
    def a(self) -> np.ndarray:
        """``[1, a1, ..., a_na]`` (the model's)."""
        return self.model.a

    @property
    def b(self) -> np.ndarray:
        """``[0]*nk + [b1, ..., b_nb]`` (the model's)."""
        return self.model.b

    @property
    def ts_s(self) -> float:
        """Sample time in seconds (the model's)."""
        return self.model.ts_s

    @property
    def input_unit(self) -> str:
        """Unit of u (the model's)."""
        return self.model.input_unit

    @property
    def output_unit(self) -> str:
        """Unit of y (the model's)."""
        return self.model.output_unit

    @property
    def poles(self) -> np.ndarray:
        """Poles in z (the model's): delays beyond na add poles at the origin."""
        return self.model.poles

    @property
    def zeros(self) -> np.ndarray:
        """Zeros in z (the model's)."""
        return self.model.zeros

    @property
    def stable(self) -> bool:
        """All poles strictly inside the unit circle (the model's)."""
        return self.model.stable

    @property
    def free_poles(self) -> np.ndarray:
        """The estimated poles, less an imposed integrator's z = 1 (the model's)."""
        return self.model.free_poles

    @property
    def offsets(self) -> Offsets:
        """The operating point (u0, y0) the polynomials describe deviations about (the model's)."""
        return self.model.offsets

    @property
    def integrator(self) -> bool:
        """Whether the pole at z = 1 was imposed (the model's)."""
        return self.model.integrator

    @property
    def nonlinearity(self) -> InputNonlinearity | None:
        """The Hammerstein input map, or None (the model's)."""
        return self.model.nonlinearity

    @property
    def output_error(self) -> bool:
        """True for an output-error noise model (the model's)."""
        return self.model.output_error

    @property
    def dc_gain(self) -> float:
        """Steady-state gain ``B(1)/A(1)`` (the model's)."""
        return self.model.dc_gain

    def transfer_function(self) -> control.TransferFunction:
        """``B(z^-1)/A(z^-1)`` as a discrete :class:`control.TransferFunction` (the model's)."""
        return self.model.transfer_function()


def as_model(obj: Any, name: str = "model") -> PolynomialModel:
    """The :class:`PolynomialModel` of anything the package accepts as a model.

    Parameters
    ----------
    obj : PolynomialModel, identification result, ModelFile, control.TransferFunction or control.StateSpace
        An identification result (:class:`pneusid.ident.result.IdentifiedModel`:
        ArxResult, OeResult, HammersteinResult, NarxResult) and a ModelFile
        give the model they are composed of; a python-control system
        (discrete, SISO, proper) is converted.
    name : str
        The argument's name, for messages.

    Returns
    -------
    PolynomialModel

    Raises
    ------
    ParameterTypeError
        `obj` is of none of the accepted types.
    ParameterError
        A python-control system that is MIMO, continuous-time or improper.

    Examples
    --------
    >>> import control
    >>> as_model(control.tf([0.5], [1, -0.5], 0.01)).b
    array([0. , 0.5])
    >>> as_model([1, 2, 3])
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterTypeError: model must be a pneusid PolynomialModel, an identification result (ArxResult, OeResult, ...) or a ModelFile, or a control.TransferFunction or StateSpace; got [1, 2, 3] (list)
    """
    if isinstance(obj, PolynomialModel):
        return obj
    if isinstance(obj, ComposedModel):  # an identification result or a model file: its own model
        return obj.model
    # python-control: loaded where a conversion needs it (start-up of the CLI)
    import control

    if isinstance(obj, control.StateSpace):
        check_discrete_siso(obj, name)
        obj = control.ss2tf(obj)
    if isinstance(obj, control.TransferFunction):
        return PolynomialModel.from_transfer_function(obj, name=name)
    raise ParameterTypeError(
        f"{name} must be a pneusid PolynomialModel, an identification result (ArxResult, OeResult, ...) or a ModelFile, or a "
        f"control.TransferFunction or StateSpace; got {v.describe(obj)}"
    )
