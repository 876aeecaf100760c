"""The project's exceptions, in one place.

Every error pneusid raises on bad input subclasses :class:`PneusidError`, which
subclasses :class:`ValueError`, so callers may catch either. Messages name the
culprit (file, column, row or parameter), what was expected and what came.
"""

__all__ = [
    "PneusidError",
    "ParameterError",
    "ParameterTypeError",
    "LogFormatError",
    "ManifestError",
    "ExcitationError",
    "IdentificationError",
    "ModelFormatError",
    "RigParameterError",
    "RigFileError",
    "DesignError",
    "UnsafeDesignError",
    "GainsFormatError",
    "OutputPathError",
    "PipelineError",
    "CodegenError",
    "SensorFaultWarning",
]


class PneusidError(ValueError):
    """Base class of every pneusid input error."""


class ParameterError(PneusidError):
    """An argument or option has a value outside what it accepts.

    Raised by :mod:`pneusid._validate` for every argument check, so the same
    defect (a negative horizon, a limit that is not finite, an unknown choice)
    raises the same exception in every module; the message names the argument
    (or the command-line option) the user typed, what it accepts and what came.
    """


class ParameterTypeError(ParameterError, TypeError):
    """An argument is of the wrong type (a string where a number belongs, ...).

    A :class:`TypeError` as the Python convention asks, and a
    :class:`ParameterError` so that one ``except PneusidError`` catches every
    bad input.
    """


class LogFormatError(PneusidError):
    """A raw experiment log (CSV) is missing, malformed or physically impossible."""


class ManifestError(PneusidError):
    """The experiment manifest is malformed or disagrees with the logs it names."""


class ExcitationError(PneusidError):
    """An excitation design was asked for with parameters that cannot be met."""


class IdentificationError(PneusidError):
    """The data or the model structure do not allow a sound ARX estimate."""


class ModelFormatError(PneusidError):
    """A model JSON file is of the wrong format, version or schema."""


class RigParameterError(PneusidError):
    """A simulator parameter or command is outside its physical range."""


class RigFileError(PneusidError):
    """A rig parameter file (``rig.json``) fails its schema or its format version."""


class DesignError(PneusidError):
    """A PFC / observer design was asked for with parameters that cannot work."""


class UnsafeDesignError(DesignError):
    """A design failed the design gate (:func:`pneusid.gate.check_design`): an
    unstable or ringing closed loop, a dominant pole far from λ, or a model
    identification rejected. Refused unless explicitly forced; a forced design is
    written marked unsafe and needs a second force to reach a target."""


class GainsFormatError(PneusidError):
    """A gains JSON file fails its schema or its format version."""


class OutputPathError(PneusidError, FileExistsError):
    """pneusid was asked to write a path it must never write.

    The path is an existing directory, a raw log, a file listed in a manifest,
    or lies inside a data folder (a folder holding a pneusid ``manifest.json``),
    where nothing but new raw logs is ever written. A :class:`FileExistsError`
    too, like the other refusals to overwrite.
    """


class PipelineError(PneusidError):
    """A notebook of the pipeline failed or was given bad parameters; the
    message names the notebook, the cell or parameter, and the error."""
class CodegenError(PneusidError):
    """C code cannot be generated with the options given (a prefix that is not a C identifier)."""


class SensorFaultWarning(RuntimeWarning):
    """A controller saw an impossible measurement and commanded the safe state."""
