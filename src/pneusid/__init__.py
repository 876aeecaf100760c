"""pneusid: from raw pneumatic-rig logs to an identified ARX model, a tuned
PFC-O controller, and exported gains (after Osman et al., Arab J Sci Eng 2015).

Stages, one module each: ``logs`` (raw experiment logs) → ``excitation``
(continuous-step design, PWM comparator) → ``identify`` (ARX, validation) →
``pfc`` / ``observer`` (design; the design gate in ``gate``) →
``robustness`` (margins, Ms) → ``controllers`` (runtime objects) →
``tuning`` (λ/n1 grid) → ``simulate`` / ``metrics`` → ``gains`` (JSON export),
``codegen`` (C header) → ``report``. ``rig`` is the simulated stand-in for a
real DAQ (``rig.batch`` many of them at once); ``montecarlo`` evaluates designs
over load cases and parameter draws on an executor or a Dask cluster. Shared by the stages: ``model`` (the one model type and its
conversion to python-control), ``law`` (the PFC-O law of one sample, which the
runtime, the batch kernel and the C header follow), ``constants``,
``_validate`` (one converter per kind of argument) and ``errors``.
"""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("pneusid")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
