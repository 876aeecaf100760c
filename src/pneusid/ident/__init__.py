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
- :mod:`~pneusid.ident.friction` -- a positioning rod with Coulomb and viscous friction on
  its simulated speed, the integrator's Lur'e model (:func:`friction_integrator`);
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
- :mod:`~pneusid.ident.published_baselines` -- the publication's own ARX and polynomial-NARX
  procedure replicated on a benchmark record, a diagnostic of the record and protocol
  (``replicate``, ``periodic_input``), also reached through its module;
- :mod:`~pneusid.ident.search` -- the structure and order search on held-out data by
  the benchmarks' protocol, also reached through its module (``search``, ``rank``).

Every name in a module's ``__all__`` is re-exported here: ``pneusid.ident.arx``,
``pneusid.ident.read_model``, ... The module names differ from the functions
they define, so that no function hides its module. The re-export is lazy (a
module ``__getattr__``, PEP 562): ``pneusid identify`` with an ARX structure
loads the ARX modules only, not SciPy's signal package that OE and Hammerstein
need. A name without a leading
underscore that is not in its module's ``__all__`` (``estimation_and_validation``,
``solve_regression``, ``pem_fit``, ...) is the stage's shared core: public to the
modules of this subpackage, not part of its API.
"""

import importlib as _importlib

#: Public names of the stage, by the module that defines them (each module's ``__all__``).
_EXPORTS = {
    "iddata": ("IdData", "UNITS", "TIME_UNITS", "read_data", "read_csv_data", "read_mat_data", "read_tdms_data", "from_log"),
    "data": ("Trend",),
    "least_squares": ("regressor_matrix",),
    "simulation": ("simulate", "predict"),
    "validation": ("DEFAULT_MAX_LAG", "RESID_CONFIDENCE", "Figures", "InformationCriteria", "ResidualTest",
                   "figures_of", "fit_percent", "information_criteria", "polynomial_figures", "resid"),
    "result": ("IdentifiedModel", "compare"),
    "regression": ("ArxResult", "arx"),
    "orders": ("arxstruc", "selstruc", "delayest"),
    "pem": (),
    "output_error": ("OeResult", "oe"),
    "state_space": ("SsResult", "N4sidEstimate", "n4sid", "ss"),
    "block_oriented": ("LINEAR_BLOCKS", "HammersteinResult", "hammerstein"),
    "friction": ("FrictionResult", "friction_integrator"),
    "polynomial_narx": ("CRITERIA", "NarxResult", "narx"),
    "assessment": ("StepVelocity", "assess", "step_velocity"),
    "verdict": ("FIT_ACCEPT_PERCENT", "FIT_REJECT_PERCENT", "RESIDUAL_EFFECT_PERCENT", "RELATIVE_STD_LIMIT",
                "CONDITION_LIMIT", "STATUSES", "Check", "Verdict", "judge"),
    "modelfile": ("FORMAT", "VERSION", "READABLE_VERSIONS", "ModelFile", "PAPER_EQ1", "figures_to_dict",
                  "orders_of", "read_model", "write_model", "model_to_dict", "RIG_OUTPUT_UNIT",
                  "require_rig_output_unit", "RIG_INPUT_UNIT", "require_rig_input_unit"),
    "plot": ("compare_figure", "resid_figure", "pole_zero_figure", "write_plots", "PLOT_FILES"),
}
#: Modules reachable as attributes but not re-exported (their names are generic: ``load``, ``search``).
_OWN_NAMESPACE = ("benchmarksets", "published_baselines", "search")

_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}
_SUBMODULES = frozenset((*_EXPORTS, *_OWN_NAMESPACE))

__all__ = list(_MODULE_OF)


def __getattr__(name: str):
    """Import the module of a public name (or a module) on first use, and keep it (PEP 562)."""
    if name in _MODULE_OF:
        value = getattr(_importlib.import_module(f"{__name__}.{_MODULE_OF[name]}"), name)
    elif name in _SUBMODULES:
        value = _importlib.import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__, *_SUBMODULES})
