"""Identification: from an input/output record to a judged, stored model.

MATLAB System Identification Toolbox conventions throughout (``arx``, ``oe``,
``compare``, ``resid``, ``arxstruc``/``selstruc``, ``advice``). The modules, in
the order the stage runs:

- :mod:`~pneusid.ident.iddata` -- any CSV as an input/output record (MATLAB ``iddata``);
- :mod:`~pneusid.ident.regression` -- least-squares ARX and the integrating ARX
  (:func:`arx`), the order search (:func:`arxstruc`, :func:`selstruc`,
  :func:`delayest`), simulation, prediction and the validation figures every
  structure shares (fit %, loss, FPE, AIC, :func:`resid`);
- :mod:`~pneusid.ident.output_error` -- output error by prediction-error
  minimisation (:func:`oe`);
- :mod:`~pneusid.ident.block_oriented` -- the Hammerstein model, a static input
  nonlinearity in front of an OE or ARX block (:func:`hammerstein`);
- :mod:`~pneusid.ident.polynomial_narx` -- polynomial NARX by sysidentpy's
  FROLS (:func:`narx`);
- :mod:`~pneusid.ident.assessment` -- the same figures for a model from
  elsewhere (:func:`assess`), and the rod speed a model predicts;
- :mod:`~pneusid.ident.verdict` -- accept, caution or reject (:func:`judge`);
- :mod:`~pneusid.ident.modelfile` -- the model file (:func:`read_model`,
  :func:`write_model`);
- :mod:`~pneusid.ident.plot` -- the compare, resid and pole-zero figures.

Every public name of those modules is re-exported here: ``pneusid.ident.arx``,
``pneusid.ident.read_model``, ... The module names differ from the functions
they define, so that no function hides its module.
"""

from pneusid.ident import (
    assessment,
    block_oriented,
    iddata,
    modelfile,
    output_error,
    plot,
    polynomial_narx,
    regression,
    verdict,
)
from pneusid.ident.assessment import *  # noqa: F403
from pneusid.ident.block_oriented import *  # noqa: F403
from pneusid.ident.iddata import *  # noqa: F403
from pneusid.ident.modelfile import *  # noqa: F403
from pneusid.ident.output_error import *  # noqa: F403
from pneusid.ident.plot import *  # noqa: F403
from pneusid.ident.polynomial_narx import *  # noqa: F403
from pneusid.ident.regression import *  # noqa: F403
from pneusid.ident.verdict import *  # noqa: F403

_MODULES = (iddata, regression, output_error, block_oriented, polynomial_narx, assessment, verdict,
            modelfile, plot)

__all__ = [name for module in _MODULES for name in module.__all__]
