"""What every identification result shares, and its fit on new data (MATLAB ``compare``).

:class:`IdentifiedModel` is the base of every structure's result
(:class:`~pneusid.ident.regression.ArxResult`,
:class:`~pneusid.ident.output_error.OeResult`,
:class:`~pneusid.ident.block_oriented.HammersteinResult`,
:class:`~pneusid.ident.friction.FrictionResult`,
:class:`~pneusid.ident.polynomial_narx.NarxResult`): the model, the estimate and
its covariance, the figures on the estimation and validation data, and the
verdict (:mod:`pneusid.ident.verdict`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from pneusid import _validate as v
from pneusid.errors import ParameterTypeError
from pneusid.ident.data import Trend, as_pair
from pneusid.ident.simulation import INITIAL_CONDITIONS
from pneusid.ident.validation import Figures, fit_percent
from pneusid.ident.verdict import judge
from pneusid.model import ComposedModel, PolynomialModel

__all__ = ["IdentifiedModel", "compare"]


@dataclass(frozen=True, eq=False, kw_only=True)
class IdentifiedModel(ComposedModel):
    """What every identification result shares, whatever its structure.

    :class:`ArxResult` (``arx``, ``arx-integrator``), :class:`pneusid.ident.output_error.OeResult`,
    :class:`pneusid.ident.block_oriented.HammersteinResult` and
    :class:`pneusid.ident.polynomial_narx.NarxResult` all have: ``model`` (a
    :class:`pneusid.model.PolynomialModel`: the estimate itself, or for NARX its
    linearisation at the operating point), ``structure``, ``offsets``,
    ``parameters`` with ``covariance`` and ``std_errors``, ``condition_number``,
    ``estimation`` and ``validation`` :class:`Figures` (the latter None without
    validation data), the MATLAB figures of the data the model is judged on
    (``figures``, ``fit_percent``; ``loss``, ``fpe``, ``aic`` ... on the
    estimation data, as MATLAB's ``arx`` report gives them), and ``verdict``
    (:func:`pneusid.ident.verdict.judge`, computed on first access).

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
    parameters : ndarray, shape (d,)
        The estimate (names in ``parameter_names``).
    covariance : ndarray, shape (d, d)
    noise_variance : float
        ``V N / (N - d)`` of the residuals the estimate minimised.
    trend : Trend
        What was removed from the estimation data (MATLAB ``getTrend``).
    validation_trend : Trend or None
        What was removed from the validation data: the estimation data's own
        ``trend`` (MATLAB ``detrend(zv, getTrend(ze))``), or None without
        validation data.
    condition_number : float
        Of the column-scaled regression (or Jacobian) at the estimate.
    estimation_deviations, validation_deviations : tuple of ndarray
        ``(u, y)`` of the estimation and validation data as the model's
        deviations (the estimation data also with the residuals the fit left,
        ``(u, y, e)``; validation None without validation data): what
        ``estimation`` and ``validation`` are computed from on first access.
    figure_options : dict
        The options of the figures (``prediction_horizon``, ``initial``, ``max_lag``).

    Subclasses provide ``parameter_names``, ``whiteness_applies``, the figures
    of one data set (:meth:`figures_on`) and the simulation methods
    :meth:`simulate_deviations` and :meth:`predict_deviations` that
    :func:`compare` uses.
    """

    model: PolynomialModel
    parameters: np.ndarray
    covariance: np.ndarray = field(repr=False)
    noise_variance: float
    trend: Trend
    validation_trend: Trend | None = field(default=None, repr=False)
    condition_number: float = math.nan
    estimation_deviations: tuple = field(default=(), repr=False, compare=False)
    validation_deviations: tuple | None = field(default=None, repr=False, compare=False)
    figure_options: dict = field(default_factory=dict, repr=False, compare=False)

    #: Whether the residual whiteness test judges the model: False for output
    #: error (its noise model is 1; MATLAB: "for OE models ... pay less
    #: attention to the results of the whiteness of e").
    whiteness_applies: ClassVar[bool] = True

    def figures_on(self, u: np.ndarray, y: np.ndarray, residuals: np.ndarray | None = None) -> Figures:
        """The MATLAB figures of this model on data given as its deviations.

        Parameters
        ----------
        u, y : ndarray, shape (N,)
            Input and output deviations (:meth:`deviations` of measured data).
        residuals : ndarray, optional
            The one-step errors when already known (the estimation data's, from the fit).

        Returns
        -------
        Figures
            With :attr:`figure_options`.
        """
        raise NotImplementedError  # each structure computes its own outputs (figures_of does the rest)

    @functools.cached_property
    def estimation(self) -> Figures:
        """Figures on the estimation data (deviations); computed on first access."""
        return self.figures_on(*self.estimation_deviations)

    @functools.cached_property
    def validation(self) -> Figures | None:
        """Figures on the validation data (deviations), or None; computed on first access."""
        return None if self.validation_deviations is None else self.figures_on(*self.validation_deviations)

    @property
    def structure(self) -> str:
        """The model structure: arx, arx-integrator, oe, narx or hammerstein (the model's)."""
        return self.model.structure

    @property
    def n_parameters(self) -> int:
        """d, the number of estimated parameters (FPE/AIC use it)."""
        return int(np.asarray(self.parameters).size)

    @property
    def std_errors(self) -> np.ndarray:
        """Standard deviations of ``parameters`` (sqrt of the covariance diagonal)."""
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))

    @property
    def figures(self) -> Figures:
        """The validation figures when validation data was given, else the
        estimation figures."""
        return self.validation if self.validation is not None else self.estimation

    @property
    def figures_data(self) -> str:
        """Which data :attr:`figures` are on: "validation" or "estimation"."""
        return "validation" if self.validation is not None else "estimation"

    @property
    def fit_percent(self) -> float:
        """Free-run fit on the validation data (else the estimation data)."""
        return self.figures.fit_percent

    @property
    def loss(self) -> float:
        """Loss function on the estimation data (MATLAB ``Report.Fit.LossFcn``)."""
        return self.estimation.criteria.loss

    @property
    def fpe(self) -> float:
        """FPE on the estimation data (MATLAB ``fpe(sys)``)."""
        return self.estimation.criteria.fpe

    @property
    def aic(self) -> float:
        """Raw AIC on the estimation data (MATLAB ``aic(sys, 'aic')``)."""
        return self.estimation.criteria.aic

    @property
    def naic(self) -> float:
        """Normalised AIC, log V + 2d/N, on the estimation data (MATLAB ``aic(sys, 'nAIC')``)."""
        return self.estimation.criteria.naic

    @property
    def aicc(self) -> float:
        """Small-sample corrected AIC, AIC + 2d(d+1)/(N-d-1), on the estimation data (MATLAB ``aic(sys, 'AICc')``)."""
        return self.estimation.criteria.aicc

    @property
    def bic(self) -> float:
        """Bayesian information criterion, N log V + N(log 2π + 1) + d log N, on the estimation data (MATLAB ``aic(sys, 'BIC')``)."""
        return self.estimation.criteria.bic

    def deviations(self, u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured ``(u, y)`` as the model's deviations: the estimation data's trend
        (``self.trend``), then the rest of the operating point ``offsets`` (what an
        intercept or an output offset added), removed."""
        ud, yd = self.trend.remove(np.asarray(u, dtype=float), np.asarray(y, dtype=float))
        return ud - (self.offsets.u0 - self.trend.u_offset), yd - (self.offsets.y0 - self.trend.y_offset)

    @functools.cached_property
    def verdict(self):
        """Accept, caution or reject, with the reasons and the checks (:func:`pneusid.ident.verdict.judge`)."""
        return judge(self)


def compare(model: IdentifiedModel, u: Any, y: Any = None, *, k: int | None = None,
            initial: str = "estimate") -> float:
    """Fit percent of an identified model on data (MATLAB ``compare``): free run
    (k None) or k-step prediction.

    The data are first brought to the model's deviations with its own trend and
    offsets (those estimated on its estimation data), as MATLAB's ``compare``
    sees data detrended with ``getTrend`` of the estimation data.

    Parameters
    ----------
    model : IdentifiedModel
        An :class:`ArxResult`, or any other identification result
        (:class:`pneusid.ident.output_error.OeResult`, ...).
    u, y : array_like, shape (N,), or a RunLog / IdData in `u`
    k : int or None, keyword-only
        Prediction horizon; None = free-run simulation.
    initial : {"estimate", "zero", "data"}, keyword-only
        Initial conditions of the free run (see :func:`simulate`).

    Returns
    -------
    float
        Fit in percent, :func:`fit_percent`, on the deviations.

    Examples
    --------
    >>> from pneusid.ident import arx, simulate
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(500)
    >>> y = simulate([1, -0.8], [0, 1.0], u)
    >>> m = arx(u, y, 1, 1, 1, 0.01)
    >>> round(compare(m, u, y), 6)
    100.0
    """
    if not isinstance(model, IdentifiedModel):
        raise ParameterTypeError(f"model must be an identification result (ArxResult, ...); got {v.describe(model)}")
    uu, yy, _ = as_pair(u, y, "data")
    v.choice(initial, "initial", INITIAL_CONDITIONS)
    uu, yy = model.deviations(uu, yy)
    if k is None:
        return fit_percent(yy, model.simulate_deviations(uu, yy, initial=initial))
    return fit_percent(yy, model.predict_deviations(uu, yy, v.integer(k, "k", minimum=1)))
