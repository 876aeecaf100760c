"""Published real-data identification benchmarks, read with their published protocols.

Three measured records that the nonlinear system-identification community
scores its methods on (Champneys, Beintema, Toth, Schoukens, Rogers,
"Baseline Results for Selected Nonlinear System Identification Benchmarks",
arXiv:2405.10779, 2024; the splits of their ``nonlinear_benchmarks`` package):

- **cascaded tanks** (Schoukens, Mattsson, Wigren, Noel 2016): pump voltage ->
  lower-tank level [V], Ts = 4 s; train on ``uEst[:700]``, choose on
  ``uEst[700:]``, test on ``uVal``; 50 test samples initialise the state;
- **EMPS** (Janot, Gautier, Brunot 2019), an electro-mechanical positioning
  rig: controller output ``vir`` [V] -> load position ``qm`` (read in mm),
  Ts = 1 ms, a pure integrator with friction; train on the first half of
  ``DATA_EMPS``, choose on the second, test on ``DATA_EMPS_PULSES``; 20 test
  samples initialise the state;
- **Silverbox** (Wigren & Schoukens 2013), an electronic Duffing oscillator:
  ``V1`` -> ``V2`` (read in mV), fs = 610.35 Hz; the multisine part
  ``[40650:127400]``, its first 75 % to estimate (of which the last fifth
  chooses), its last 25 % to test; 50 samples initialise the state.

The files are not part of pneusid (third-party data, each with its own
citation): :func:`find_folder` looks for them beside the checkout. The test
score is :func:`simulation_rmse`: the free-run simulation RMSE over the test record
after its first ``n_init`` samples, the initial state fitted on those
``n_init`` samples only (never on the samples scored).
"""

from __future__ import annotations

import gzip
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pneusid.errors import LogFormatError
from pneusid.ident.iddata import IdData, sample_time_of_stamps
from pneusid.ident.simulation import impulse_response
from pneusid.ident.validation import rmse_or_inf
from pneusid._lfilter import lfilter

__all__ = ["BenchmarkSet", "BENCHMARKS", "PUBLISHED", "EMPS_REFERENCE", "emps_reference_friction", "find_folder", "load", "cascaded_tanks", "emps", "silverbox",
           "window_free_run", "simulation_rmse"]

#: The environment variable that names the benchmark folder, when it is not beside the checkout.
FOLDER_VARIABLE = "PNEUSID_BENCHMARK_DATA"


@dataclass(frozen=True, eq=False)
class BenchmarkSet:
    """One benchmark record split by its published protocol.

    Attributes
    ----------
    name : str
    train, select, test : IdData
        Estimation part, the part of the estimation record structures and
        orders are chosen on, and the test record (scored, never chosen on).
    n_init : int
        Test samples that initialise the state; the RMSE is over the rest.
    unit : str
        The output's unit, that of the RMSE.
    """

    name: str
    train: IdData
    select: IdData
    test: IdData
    n_init: int
    unit: str

    @property
    def estimation(self) -> IdData:
        """The whole estimation record (train then select), for the final refit."""
        return IdData(u=np.concatenate([self.train.u, self.select.u]), y=np.concatenate([self.train.y, self.select.y]),
                      ts_s=self.train.ts_s, path=self.train.path, input_name=self.train.input_name,
                      output_name=self.train.output_name, input_unit=self.train.input_unit,
                      output_unit=self.train.output_unit)


def find_folder() -> Path | None:
    """The benchmark folder: ``$PNEUSID_BENCHMARK_DATA``, else ``shared/data/benchmarks``
    beside the checkout (or beside the main checkout of a git worktree); None if absent."""
    env = os.environ.get(FOLDER_VARIABLE)
    if env:
        return Path(env) if Path(env).is_dir() else None
    root = Path(__file__).resolve().parents[3]  # src/pneusid/ident/ -> the checkout
    candidates = [root.parent / "shared" / "data" / "benchmarks"]
    git = root / ".git"
    if git.is_file():  # a worktree: .git names the main checkout's git folder
        text = git.read_text(encoding="utf-8").strip()
        if text.startswith("gitdir:"):
            main_git = Path(text.split(":", 1)[1].strip()).resolve().parents[1]
            candidates.append(main_git.parent.parent / "shared" / "data" / "benchmarks")
    for c in candidates:
        if c.is_dir():
            return c
    return None


def _data(u, y, ts_s, path, names, units) -> IdData:
    return IdData(u=u, y=y, ts_s=ts_s, path=path, input_name=names[0], output_name=names[1], input_unit=units[0],
                  output_unit=units[1])


def _need(path: Path) -> Path:
    if not path.is_file():
        raise LogFormatError(f"{path}: file not found (the benchmark record is read from the benchmark folder)")
    return path


def cascaded_tanks(folder: str | os.PathLike) -> BenchmarkSet:
    """The cascaded-tanks benchmark (``cascaded_tanks_dataBenchmark.csv``).

    Raises
    ------
    LogFormatError
        The file or one of its columns ``uEst, uVal, yEst, yVal`` missing.
    """
    import pandas as pd  # heavy; only the readers need it

    path = _need(Path(folder) / "cascaded_tanks_dataBenchmark.csv")
    frame = pd.read_csv(path)
    for col in ("uEst", "uVal", "yEst", "yVal"):
        if col not in frame.columns:
            raise LogFormatError(f"{path}: no column {col!r}; the header has {', '.join(map(repr, frame.columns))}")
    ts = 4.0
    names, units = ("pump", "level"), ("V", "V")
    ue, ye = frame["uEst"].to_numpy(float), frame["yEst"].to_numpy(float)
    return BenchmarkSet(
        name="cascaded tanks",
        train=_data(ue[:700], ye[:700], ts, path, names, units),
        select=_data(ue[700:], ye[700:], ts, path, names, units),
        test=_data(frame["uVal"].to_numpy(float), frame["yVal"].to_numpy(float), ts, path, names, units),
        n_init=50, unit="V")


def _mat_signal(path: Path, contents: dict, name: str) -> np.ndarray:
    if name not in contents:
        have = ", ".join(repr(k) for k in contents if not k.startswith("__"))
        raise LogFormatError(f"{path}: no variable {name!r}; the file has {have}")
    return np.asarray(contents[name], dtype=float).ravel()


def emps(folder: str | os.PathLike) -> BenchmarkSet:
    """The EMPS benchmark (``emps/DATA_EMPS.mat``, ``emps/DATA_EMPS_PULSES.mat``); the
    position in mm.

    Raises
    ------
    LogFormatError
        A file or one of its variables ``vir``, ``qm``, ``t`` missing.
    """
    import scipy.io  # heavy; only this reader needs it

    est_path, test_path = _need(Path(folder) / "emps" / "DATA_EMPS.mat"), _need(Path(folder) / "emps" /
                                                                               "DATA_EMPS_PULSES.mat")
    est, test = scipy.io.loadmat(est_path), scipy.io.loadmat(test_path)
    t = _mat_signal(est_path, est, "t")
    ts = sample_time_of_stamps(str(est_path), "t", t)
    names, units = ("vir", "qm"), ("V", "mm")
    u, y = _mat_signal(est_path, est, "vir"), 1000.0 * _mat_signal(est_path, est, "qm")
    half = u.size // 2
    return BenchmarkSet(
        name="EMPS",
        train=_data(u[:half], y[:half], ts, est_path, names, units),
        select=_data(u[half:], y[half:], ts, est_path, names, units),
        test=_data(_mat_signal(test_path, test, "vir"), 1000.0 * _mat_signal(test_path, test, "qm"), ts, test_path,
                   names, units),
        n_init=20, unit="mm")


def silverbox(folder: str | os.PathLike) -> BenchmarkSet:
    """The Silverbox multisine benchmark (``silverbox_SNLS80mV.csv.gz``); the output in mV.

    Raises
    ------
    LogFormatError
        The file or its columns ``V1``, ``V2`` missing.
    """
    import pandas as pd  # heavy; only the readers need it

    path = _need(Path(folder) / "silverbox_SNLS80mV.csv.gz")
    with gzip.open(path, "rt", encoding="utf-8") as fh:
        frame = pd.read_csv(fh)
    for col in ("V1", "V2"):
        if col not in frame.columns:
            raise LogFormatError(f"{path}: no column {col!r}; the header has {', '.join(map(repr, frame.columns))}")
    u = frame["V1"].to_numpy(float)[40650:127400]
    y = 1000.0 * frame["V2"].to_numpy(float)[40650:127400]
    ts = 1.0 / 610.35
    n_est = int(0.75 * u.size)
    n_train = int(0.8 * n_est)
    names, units = ("V1", "V2"), ("V", "mV")
    return BenchmarkSet(
        name="Silverbox",
        train=_data(u[:n_train], y[:n_train], ts, path, names, units),
        select=_data(u[n_train:n_est], y[n_train:n_est], ts, path, names, units),
        test=_data(u[n_est:], y[n_est:], ts, path, names, units),
        n_init=50, unit="mV")


#: Published test RMSE of each record (Champneys, Beintema, Toth, Schoukens, Rogers,
#: arXiv:2405.10779, 2024, its results table), in the records' units; "SOTA" the table's best.
PUBLISHED = {
    "cascaded tanks": {"LTI ARX": 0.685, "LTI SS": 0.588, "pNARX": 0.413},
    "EMPS": {"LTI ARX": 12.6, "LTI SS": 5.53, "pNARX": 5.17, "SOTA": 2.64},
    "Silverbox": {"LTI ARX": 6.95, "LTI SS": 6.96, "pNARX": 0.640},
}

#: The EMPS reference grey box (Janot, Gautier, Brunot 2019, IDIM-LS): mass, viscous and Coulomb
#: friction, force offset, and the drive's force per volt of ``vir``.
EMPS_REFERENCE = {"mass_kg": 95.1089, "viscous_n_s_per_m": 203.5034, "coulomb_n": 20.3935, "offset_n": -3.1648,
                  "force_per_v": 35.15}


def emps_reference_friction(ts_s: float) -> tuple[float, float, float, float]:
    """The EMPS reference grey box in the friction integrator's discrete form at `ts_s`
    (:mod:`pneusid.ident.friction`): ``(a, B(1), uc, u0)`` with ``a = exp(-Ts Fv / M)``,
    ``B(1) = Ts^2 K / M`` in mm (the record's position unit), ``uc = Fc / K`` and
    ``u0 = offset / K`` in V."""
    r = EMPS_REFERENCE
    a = math.exp(-ts_s * r["viscous_n_s_per_m"] / r["mass_kg"])
    b = ts_s ** 2 * r["force_per_v"] / r["mass_kg"] * 1000.0
    return a, b, r["coulomb_n"] / r["force_per_v"], r["offset_n"] / r["force_per_v"]


#: The loaders by name.
BENCHMARKS = {"cascaded tanks": cascaded_tanks, "EMPS": emps, "Silverbox": silverbox}


def load(name: str, folder: str | os.PathLike | None = None) -> BenchmarkSet:
    """One benchmark by name (a key of :data:`BENCHMARKS`) from `folder` (default :func:`find_folder`).

    Raises
    ------
    LogFormatError
        No such benchmark, no folder, or its files missing.
    """
    if name not in BENCHMARKS:
        raise LogFormatError(f"no benchmark {name!r}; expected one of {', '.join(map(repr, BENCHMARKS))}")
    folder = find_folder() if folder is None else Path(folder)
    if folder is None:
        raise LogFormatError(f"no benchmark folder: set {FOLDER_VARIABLE} or put shared/data/benchmarks beside "
                             "the checkout")
    return BENCHMARKS[name](folder)


def window_free_run(a: Any, b: Any, v: np.ndarray, y: np.ndarray, n_init: int) -> np.ndarray:
    """Free run of B/A from the initial filter state fitted to the first `n_init` outputs only.

    As :func:`pneusid.ident.regression.simulate` with ``initial="estimate"``, but the
    least-squares state sees ``y[:n_init]`` alone, so the samples after them
    are a pure simulation (the benchmarks' state-initialisation window).

    Parameters
    ----------
    a, b : array_like
        MATLAB-layout polynomials in ``q^-1``.
    v, y : ndarray, shape (N,)
        The input the polynomials see and the measured output (deviations).
    n_init : int

    Returns
    -------
    ndarray, shape (N,)
        NaN throughout when the model's impulse response diverges within the record.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = v.shape[0]
    forced = lfilter(b, a, v)
    n_state = max(a.size, b.size) - 1
    if n_state == 0 or n_init == 0:
        return forced
    a_full = np.concatenate([a, np.zeros(n_state + 1 - a.size)])
    with np.errstate(over="ignore", invalid="ignore"):
        h = impulse_response(a_full, n)
    if not np.all(np.isfinite(h)):  # diverged (NaN): no initial state fits it, and LAPACK must not see it
        return np.full(n, np.nan)
    h = np.concatenate([h, np.zeros(n - h.size)])
    cols = np.column_stack([np.concatenate([np.zeros(i), h[:n - i]]) for i in range(n_state)])
    z0, *_ = np.linalg.lstsq(cols[:n_init], (y - forced)[:n_init], rcond=None)
    return forced + cols @ z0


def simulation_rmse(result: Any, data: IdData, n_init: int) -> float:
    """Free-run simulation RMSE of an identified model on `data` after its first `n_init` samples.

    Polynomial structures (ARX, OE, state space, Hammerstein) start from the
    state fitted on the first `n_init` samples (:func:`window_free_run`); a
    NARX from its first ``max_lag`` measured outputs (``max_lag <= n_init``);
    the friction integrator from the position and speed fitted on the first
    `n_init` samples (its ``free_run_from``: the friction makes the state
    enter nonlinearly).
    A free run that diverges scores ``inf``.

    Parameters
    ----------
    result : IdentifiedModel
    data : IdData
    n_init : int

    Returns
    -------
    float
        In the output's unit.
    """
    ud, yd = result.deviations(data.u, data.y)
    # a candidate whose free run diverges overflows on the way: that is judged here (inf), silently
    with np.errstate(over="ignore", invalid="ignore"):
        if result.structure == "narx":
            sim = result.simulate_deviations(ud, yd)
        elif hasattr(result, "free_run_from"):  # a structure that fits its own state on the window
            sim = result.free_run_from(ud, yd, n_init)
        else:
            v = result.nonlinearity(ud) if result.nonlinearity is not None else ud
            sim = window_free_run(result.a, result.b, v, yd, n_init)
    return rmse_or_inf((yd - sim)[n_init:])
