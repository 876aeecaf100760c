"""Structure and order search on held-out data: each structure's candidates fitted
on the estimation part, the one of least simulation RMSE on the selection part kept.

The rule every structure follows (the protocol of the published benchmarks,
:mod:`pneusid.ident.benchmarksets`): fit on ``train``, score the free run on
``select`` after its first ``n_init`` samples (the state fitted on those
alone, :func:`pneusid.ident.benchmarksets.simulation_rmse`), keep the least.
The test record plays no part. With ``refit`` the kept candidate is then fitted
again on the whole estimation record (training and selection parts), as the
published baselines make their final estimate once the orders are chosen
(Champneys et al. 2024: "obtained through validation, final estimate on full
training+val dataset"). :func:`rank` orders the kept models of several
structures by the same score; :func:`rank_structures` runs every structure's
search on the same data and ranks them (``pneusid identify --structure all``,
notebook 02, the report).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import pandas as pd

from pneusid.errors import IdentificationError, ParameterError, ParameterTypeError
from pneusid.ident.benchmarksets import simulation_rmse
from pneusid.ident.block_oriented import hammerstein
from pneusid.ident.data import is_runlog
from pneusid.ident.friction import friction_integrator
from pneusid.ident.iddata import IdData, from_log
from pneusid.ident.output_error import oe
from pneusid.ident.polynomial_narx import narx
from pneusid.ident.regression import arx
from pneusid.ident.result import compare
from pneusid.ident.state_space import ss

__all__ = ["SEARCH_STRUCTURES", "RANK_INIT_SAMPLES", "RANK_MAX_ORDER", "Candidate", "SearchResult",
           "StructureRanking", "candidates", "search", "rank", "rank_structures"]

# Every candidate is fitted on data less the training part's mean (the model
# keeps it as its operating point): a linear model through the origin would
# have to explain the levels by its gain (the published baselines scale the
# same way, by the training data's mean and spread).
_MEAN = {"detrend": "mean"}

#: Most FROLS-ranked terms a NARX candidate keeps (the free run on the selection part picks how many).
_NARX_TERMS = 30

#: The structures :func:`search` knows, in the order a table lists them.
SEARCH_STRUCTURES = ("arx", "oe", "ss", "arx-integrator", "oe-integrator", "hammerstein-integrator",
                     "friction-integrator", "narx")
#: Selection samples that initialise each free run in :func:`rank_structures` (not scored;
#: at most a tenth of the selection data).
RANK_INIT_SAMPLES = 20
#: Highest order any structure's search tries in :func:`rank_structures` by default.
RANK_MAX_ORDER = 4


def _arx_integrator_refined(d: IdData, na: int, nb: int, nk: int) -> Any:
    """The integrating ARX polynomials ``A_d(q) (1 - q^-1) y = B(q) u`` refined on the
    simulation error (MATLAB ``arxOptions('Focus', 'simulation')``).

    Why not the least-squares fit alone: it minimises the one-step error of the
    increments, which weights the high frequencies; on a finely sampled
    integrating record (EMPS, 1 kHz) its free run then drifts. The refinement is
    the output-error search of the same orders, started from that ARX estimate
    (its first start), so its free-run error on the training data is never
    above the ARX model's; the model is the output-error form of those
    polynomials (structure "oe"), with the integrator kept at z = 1.
    """
    return oe(d, nf=na, nb=nb, nk=nk, integrator=True, **_MEAN)


@dataclass(frozen=True)
class Candidate:
    """One structure and order to try: a label and the fit on (training) data.

    With ``on_select`` the fit also chooses on the selection part (it is called
    ``fit(train, select, n_init)``): a NARX picks its number of terms by the free
    run there, the same score :func:`search` keeps candidates by. ``refit(kept,
    data)``, when given, is its final estimate on other data with the structure
    it chose (the NARX's terms); without it the refit is ``fit(data)``.
    """

    label: str
    fit: Callable[..., Any]
    on_select: bool = False
    refit: Callable[[Any, IdData], Any] | None = None

    def fit_on(self, train: IdData, select: IdData, n_init: int) -> Any:
        """Its fit on `train` (choosing on `select` after `n_init` samples when :attr:`on_select`)."""
        return self.fit(train, select, n_init) if self.on_select else self.fit(train)

    def refit_on(self, model: Any, data: IdData) -> Any:
        """Its final estimate on `data` with the structure `model` (its fit on the training part) chose."""
        return self.fit(data) if self.refit is None else self.refit(model, data)


def candidates(structure: str, *, max_order: int = 10) -> list[Candidate]:
    """The grid of one structure (its orders, lags, degrees), no order above `max_order`.

    Raises
    ------
    ParameterError
        An unknown structure.
    """
    out = []
    if structure == "arx":
        for na in range(1, max_order + 1):
            for nb in range(1, max_order + 1):
                for nk in (0, 1):
                    out.append(Candidate(f"[{na} {nb} {nk}]", lambda d, o=(na, nb, nk): arx(d, na=o[0], nb=o[1],
                                                                                              nk=o[2], **_MEAN)))
    elif structure == "arx-integrator":
        for na in range(0, min(3, max_order) + 1):
            for nb in range(1, min(3, max_order) + 1):
                for nk in (0, 1):
                    out.append(Candidate(f"[{na} {nb} {nk}]", lambda d, o=(na, nb, nk): _arx_integrator_refined(
                        d, *o)))
    elif structure == "oe":
        for n in range(1, min(4, max_order) + 1):
            for nk in (0, 1):
                out.append(Candidate(f"[{n} {n} {nk}]", lambda d, o=(n, nk): oe(d, nf=o[0], nb=o[0], nk=o[1], **_MEAN)))
    elif structure == "oe-integrator":
        for n in range(0, min(3, max_order) + 1):
            out.append(Candidate(f"[{n} {n + 1} 1]", lambda d, n=n: oe(d, nf=n, nb=n + 1, nk=1, integrator=True, **_MEAN)))
    elif structure == "hammerstein-integrator":
        for n in range(1, min(3, max_order) + 1):
            out.append(Candidate(f"[{n} {n} 1]", lambda d, n=n: hammerstein(d, na=n, nb=n, nk=1, integrator=True, **_MEAN)))
    elif structure == "friction-integrator":
        # the rod's speed pole with Coulomb friction on the simulated speed; nb: the drive's own lag.
        # No detrending: the input offset and the Coulomb level are in the input's own units
        for nb in range(1, min(3, max_order) + 1):
            out.append(Candidate(f"[1 {nb} 1]", lambda d, nb=nb: friction_integrator(d, nb=nb)))
    elif structure == "ss":
        for n in range(1, min(6, max_order) + 1):
            out.append(Candidate(f"order {n}", lambda d, n=n: ss(d, order=n, **_MEAN)))
    elif structure == "narx":
        # FROLS ranks the terms by one-step error; how many of them to keep is chosen by the free run
        # on the selection part (an oversampled record's least one-step error simulates badly). nk 0
        # lets the input act within the sample (the Silverbox and cascaded-tanks records need u(k)).
        for lag in (2, 3, 4):
            for degree in (2, 3):
                for nk in (1, 0):
                    out.append(Candidate(f"lags {lag}/{lag}, degree {degree}, nk {nk}",
                                         lambda d, s, n, o=(lag, degree, nk): narx(
                                             d, ylag=o[0], xlag=o[0], degree=o[1], nk=o[2], validation=s,
                                             criterion="simulation", max_terms=_NARX_TERMS, n_init=n, **_MEAN),
                                         on_select=True,
                                         refit=lambda kept, d: narx(d, terms_from=kept, **_MEAN)))
    else:
        raise ParameterError(f"structure must be one of {', '.join(map(repr, SEARCH_STRUCTURES))}; got {structure!r}")
    return out


@dataclass(frozen=True, eq=False)
class SearchResult:
    """The kept candidate of one structure.

    Attributes
    ----------
    structure, label : str
        The structure and the kept candidate's orders.
    model : IdentifiedModel
        Fitted on the training part, or on the `refit` data when given.
    select_rmse : float
        The simulation RMSE on the selection part of its fit on the training
        part (the score it was kept by).
    fit_time_s : float
        Wall time of the kept model's own fit (the refit when there is one).
    search_time_s : float
        Wall time of the whole search (every candidate fitted and scored).
    scores : dict
        Selection RMSE by candidate label (inf for one that failed or diverged).
    refitted : bool
        Whether `model` is the refit on the whole estimation record.
    fit_times_s : dict
        Wall time of each candidate's fit on the training part, by label (the
        fit-time target holds for every one of them, as for the refit).
    """

    structure: str
    label: str
    model: Any
    select_rmse: float
    fit_time_s: float
    search_time_s: float
    scores: dict = field(default_factory=dict)
    refitted: bool = False
    fit_times_s: dict = field(default_factory=dict)

    @property
    def slowest_fit_s(self) -> float:
        """The longest single fit of the search (a candidate's, or the refit)."""
        return max([self.fit_time_s, *self.fit_times_s.values()])


def search(structure: str, train: IdData, select: IdData, *, n_init: int, max_order: int = 10,
           refit: IdData | None = None, progress: Callable[[str], None] | None = None) -> SearchResult:
    """Fit every candidate of `structure` on `train`; keep the least simulation RMSE on `select`.

    Parameters
    ----------
    structure : str
        One of :data:`SEARCH_STRUCTURES`.
    train, select : IdData
    n_init : int, keyword-only
        Samples of `select` that initialise the state (not scored).
    max_order : int, keyword-only
        No candidate order above it (default 10; see :func:`candidates`).
    refit : IdData, keyword-only, optional
        The data the kept candidate is fitted on again once chosen (the whole
        estimation record, training then selection part); None keeps the fit on `train`.
    progress : callable, keyword-only, optional
        Called with one line per candidate.

    Returns
    -------
    SearchResult

    Raises
    ------
    IdentificationError
        No candidate could be fitted.
    """
    start = time.perf_counter()
    best, scores, fit_times = None, {}, {}
    for cand in candidates(structure, max_order=max_order):
        t0 = time.perf_counter()
        try:
            model = cand.fit_on(train, select, n_init)
        except IdentificationError:
            scores[cand.label] = math.inf
            continue
        fit_time = fit_times[cand.label] = time.perf_counter() - t0
        score = simulation_rmse(model, select, n_init)
        scores[cand.label] = score
        if progress is not None:
            progress(f"{structure} {cand.label}: selection RMSE {score:.4g} ({fit_time:.2f} s)")
        if best is None or score < best[0]:
            best = (score, cand, model, fit_time)
    if best is None:
        raise IdentificationError(f"{structure}: no candidate could be fitted on the training data")
    score, kept, model, fit_time = best
    if refit is not None:
        t0 = time.perf_counter()
        model = kept.refit_on(model, refit)
        fit_time = time.perf_counter() - t0
    return SearchResult(structure=structure, label=kept.label, model=model, select_rmse=score, fit_time_s=fit_time,
                        search_time_s=time.perf_counter() - start, scores=scores, refitted=refit is not None,
                        fit_times_s=fit_times)


def rank(results: list[SearchResult]) -> list[SearchResult]:
    """The kept models of several structures, best selection RMSE first (the stated rule)."""
    return sorted(results, key=lambda r: r.select_rmse)


@dataclass(frozen=True, eq=False)
class StructureRanking:
    """Every structure's kept model on the same data, best first by :attr:`rule`.

    Attributes
    ----------
    results : tuple of SearchResult
        Best first (:func:`rank`).
    fit_percent : tuple of float
        Free-run fit of each on the selection data, % (MATLAB ``compare``, initial
        state estimated), in the order of `results`.
    rule : str
        The ranking rule, in words.
    n_init : int
        Selection samples that fit each free run's initial state (not scored).
    unit : str
        The output's unit (of the RMSE).
    """

    results: tuple
    fit_percent: tuple
    rule: str
    n_init: int
    unit: str

    @property
    def best(self) -> SearchResult:
        """The first of the ranking."""
        return self.results[0]

    def table(self) -> pd.DataFrame:
        """One row per structure, best first: rank, structure, orders, validation_rmse (in
        :attr:`unit`), validation_fit_percent, fit_time_s, search_time_s, verdict."""
        return pd.DataFrame([{
            "rank": i + 1, "structure": r.structure, "orders": r.label, "validation_rmse": r.select_rmse,
            "validation_fit_percent": fit, "fit_time_s": r.fit_time_s, "search_time_s": r.search_time_s,
            "verdict": r.model.verdict.status,
        } for i, (r, fit) in enumerate(zip(self.results, self.fit_percent))])


def _as_iddata(data: Any, name: str) -> IdData:
    if is_runlog(data):
        return from_log(data)
    if not isinstance(data, IdData):
        raise ParameterTypeError(f"{name} must be an IdData or a RunLog; got {type(data).__name__}")
    return data


def rank_structures(train: IdData, select: IdData, *, structures=SEARCH_STRUCTURES, max_order: int = RANK_MAX_ORDER,
                    n_init: int | None = None, progress: Callable[[str], None] | None = None) -> StructureRanking:
    """Search every structure's orders on the same data and rank the kept models.

    Each structure's candidates are fitted on `train` and the one of least
    free-run RMSE on `select` is kept (:func:`search`); the kept models are then
    ordered by that same RMSE (:func:`rank`).

    Parameters
    ----------
    train, select : IdData or RunLog
        Estimation and selection (validation) data (a rig log as :func:`from_log` reads it).
    structures : sequence of str, keyword-only
        Names of :data:`SEARCH_STRUCTURES` (default all of them).
    max_order : int, keyword-only
        No candidate order above it (:func:`candidates`).
    n_init : int, keyword-only, optional
        Selection samples that fit the initial state; default
        :data:`RANK_INIT_SAMPLES`, at most a tenth of `select`.
    progress : callable, keyword-only, optional
        Called with one line per candidate.

    Returns
    -------
    StructureRanking

    Raises
    ------
    ParameterTypeError
        `train` or `select` neither an IdData nor a RunLog.
    ParameterError
        An unknown structure, or none.
    IdentificationError
        A structure none of whose candidates could be fitted.
    """
    train, select = (_as_iddata(d, name) for d, name in ((train, "train"), (select, "select")))
    structures = tuple(structures)
    if not structures:
        raise ParameterError(f"structures must name at least one of {', '.join(map(repr, SEARCH_STRUCTURES))}")
    for name in structures:
        if name not in SEARCH_STRUCTURES:
            raise ParameterError(f"structures: {name!r} is not one of {', '.join(map(repr, SEARCH_STRUCTURES))}")
    if n_init is None:
        n_init = min(RANK_INIT_SAMPLES, len(select) // 10)
    ranked = tuple(rank([search(s, train, select, n_init=n_init, max_order=max_order, progress=progress)
                         for s in structures]))
    rule = (f"least free-run RMSE on the validation data after its first {n_init} samples (which fit the initial "
            "state); each structure's orders searched the same way")
    return StructureRanking(results=ranked, fit_percent=tuple(compare(r.model, select.u, select.y) for r in ranked),
                            rule=rule, n_init=n_init, unit=select.output_unit)
