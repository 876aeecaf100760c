"""Identification: from an input/output record to a judged, stored model.

MATLAB System Identification Toolbox conventions throughout (``arx``, ``oe``,
``compare``, ``resid``, ``arxstruc``/``selstruc``, ``advice``). The modules, in
the order the stage runs:

- :mod:`~pneusid.ident.iddata` -- any CSV as an input/output record (MATLAB ``iddata``);
- :mod:`~pneusid.ident.data` -- the data every estimator takes (a RunLog, an
  IdData, arrays; validation data or a split), and the estimation data's trend;
- :mod:`~pneusid.ident.least_squares` -- the ARX regression solved by a blocked
  Householder QR;
- :mod:`~pneusid.ident.simulation` -- free run and k-step prediction
  (:func:`simulate`, :func:`predict`);
- :mod:`~pneusid.ident.validation` -- the figures every structure shares: fit %,
  loss, FPE, AIC, the residual tests (:func:`resid`, :func:`figures_of`);
- :mod:`~pneusid.ident.result` -- what every result shares
  (:class:`IdentifiedModel`) and its fit on new data (:func:`compare`);
- :mod:`~pneusid.ident.regression` -- least-squares ARX and the integrating ARX (:func:`arx`);
- :mod:`~pneusid.ident.orders` -- the order search (:func:`arxstruc`,
  :func:`selstruc`, :func:`delayest`);
- :mod:`~pneusid.ident.pem` -- the linear block B/(F I) and its prediction-error
  minimisation, shared by the output-error and Hammerstein models;
- :mod:`~pneusid.ident.output_error` -- output error by prediction-error
  minimisation (:func:`oe`);
- :mod:`~pneusid.ident.state_space` -- state space by N4SID, refined as an output-error
  model (:func:`n4sid`, :func:`ss`);
- :mod:`~pneusid.ident.block_oriented` -- the Hammerstein model, a static input
  nonlinearity in front of an OE or ARX block (:func:`hammerstein`);
- :mod:`~pneusid.ident.polynomial_narx` -- polynomial NARX by sysidentpy's
  FROLS (:func:`narx`);
- :mod:`~pneusid.ident.assessment` -- the same figures for a model from
  elsewhere (:func:`assess`), and the rod speed a model predicts;
- :mod:`~pneusid.ident.verdict` -- accept, caution or reject (:func:`judge`);
- :mod:`~pneusid.ident.modelfile` -- the model file (:func:`read_model`,
  :func:`write_model`);
- :mod:`~pneusid.ident.plot` -- the compare, resid and pole-zero figures;
- :mod:`~pneusid.ident.benchmarksets` -- published real-data benchmarks (cascaded
  tanks, EMPS, Silverbox) read with their protocols, to score the estimators on;
  reached through its module (``load``, ``find_folder`` ... are not re-exported);
- :mod:`~pneusid.ident.search` -- the structure and order search on held-out data by
  the benchmarks' protocol, also reached through its module (``search``, ``rank``).

Every name in a module's ``__all__`` is re-exported here: ``pneusid.ident.arx``,
``pneusid.ident.read_model``, ... The module names differ from the functions
they define, so that no function hides its module. A name without a leading
underscore that is not in its module's ``__all__`` (``estimation_and_validation``,
``solve_regression``, ``pem_fit``, ...) is the stage's shared core: public to the
modules of this subpackage, not part of its API.
"""

from pneusid.ident import (
    assessment,
    block_oriented,
    data,
    iddata,
    least_squares,
    modelfile,
    orders,
    output_error,
    pem,
    plot,
    polynomial_narx,
    regression,
    result,
    simulation,
    state_space,
    validation,
    verdict,
)
from pneusid.ident.assessment import *  # noqa: F403
from pneusid.ident.block_oriented import *  # noqa: F403
from pneusid.ident.data import *  # noqa: F403
from pneusid.ident.iddata import *  # noqa: F403
from pneusid.ident.least_squares import *  # noqa: F403
from pneusid.ident.modelfile import *  # noqa: F403
from pneusid.ident.orders import *  # noqa: F403
from pneusid.ident.output_error import *  # noqa: F403
from pneusid.ident.plot import *  # noqa: F403
from pneusid.ident.polynomial_narx import *  # noqa: F403
from pneusid.ident.regression import *  # noqa: F403
from pneusid.ident.result import *  # noqa: F403
from pneusid.ident.simulation import *  # noqa: F403
from pneusid.ident.state_space import *  # noqa: F403
from pneusid.ident.validation import *  # noqa: F403
from pneusid.ident.verdict import *  # noqa: F403

_MODULES = (iddata, data, least_squares, simulation, validation, result, regression, orders, pem,
            output_error, state_space, block_oriented, polynomial_narx, assessment, verdict, modelfile, plot)

__all__ = [name for module in _MODULES for name in module.__all__]
