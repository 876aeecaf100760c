"""Former home of ARX identification, kept so that existing scripts still import.

It re-exports, unchanged, the names it used to define; they now live in
:mod:`pneusid.ident` (``regression``, ``orders``, ``simulation``, ``validation``,
``result``, ``data``). New code imports them from there:
``from pneusid.ident import arx``.
"""

from pneusid.ident.data import Trend
from pneusid.ident.least_squares import regressor_matrix
from pneusid.ident.orders import arxstruc, delayest, selstruc
from pneusid.ident.regression import ArxResult, arx
from pneusid.ident.result import IdentifiedModel, compare
from pneusid.ident.simulation import predict, simulate
from pneusid.ident.validation import (
    DEFAULT_MAX_LAG,
    RESID_CONFIDENCE,
    Figures,
    InformationCriteria,
    ResidualTest,
    figures_of,
    fit_percent,
    information_criteria,
    polynomial_figures,
    resid,
)

__all__ = [
    "DEFAULT_MAX_LAG",
    "RESID_CONFIDENCE",
    "ArxResult",
    "Figures",
    "IdentifiedModel",
    "InformationCriteria",
    "ResidualTest",
    "Trend",
    "arx",
    "arxstruc",
    "selstruc",
    "delayest",
    "compare",
    "figures_of",
    "polynomial_figures",
    "fit_percent",
    "information_criteria",
    "predict",
    "regressor_matrix",
    "resid",
    "simulate",
]
