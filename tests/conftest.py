"""Fixtures shared by several test modules."""

import os
from pathlib import Path

import pytest
from hypothesis import settings

# Property tests draw their examples from a fixed seed, so a test run on CI is the run a
# developer reproduces; HYPOTHESIS_PROFILE=explore draws fresh examples every run.
settings.register_profile("pneusid", derandomize=True, deadline=None, database=None)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "pneusid"))

from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import design_pfc


@pytest.fixture(scope="session")
def benchmark_folder():
    """The folder of the real benchmark records (EMPS, cascaded tanks, Silverbox), read in place
    from shared/ beside the checkout (or $PNEUSID_BENCHMARK_DATA), never copied into the project;
    the test is skipped, saying why, where they are absent."""
    from pneusid.ident import benchmarksets

    folder = benchmarksets.find_folder()
    if folder is None:
        pytest.skip(f"the benchmark records are absent (no shared/data/benchmarks beside the checkout, "
                    f"nor ${benchmarksets.FOLDER_VARIABLE})")
    return folder


@pytest.fixture(scope="module")
def design():
    """The paper's PFC design on eq. (1): λ = 0.95, n1 = 2."""
    return design_pfc(PAPER_EQ1, lam=0.95, n1=2)  # the paper's eq. (1), as pneusid.ident.modelfile ships it


@pytest.fixture(scope="module")
def observer(design):
    """The paper's observer (poles 0.05, 0.04, 0.001) for `design`."""
    return design_observer(design.A, design.C, PAPER_OBSERVER_POLES)


@pytest.fixture(scope="session")
def report(tmp_path_factory):
    """One `pneusid run` on the shipped logs into a temporary report folder, shared by the
    end-to-end and the browser tests (a run takes most of a minute); the shipped logs
    are checked to be untouched by it."""
    from pneusid._files import sha256_of
    from pneusid.cli import main

    root = Path(__file__).parents[1]
    data = root / "data" / "experiments"
    out = tmp_path_factory.mktemp("report")
    before = {p.name: sha256_of(p) for p in data.iterdir() if p.is_file()}
    code = main(["run", "--data", str(data), "--out", str(out), "--notebooks", str(root / "notebooks")])
    assert code == 0
    after = {p.name: sha256_of(p) for p in data.iterdir() if p.is_file()}
    assert after == before, "the pipeline modified or added files among the shipped raw logs"
    return out


@pytest.fixture
def local_cluster():
    """A Dask LocalCluster as tests/test_montecarlo.py starts one: one worker in this process,
    reached over TCP on loopback (tasks and results still cross the wire pickled); skips when
    the cluster extra is not installed or no cluster can start on this machine."""
    distributed = pytest.importorskip("distributed", reason="the cluster extra (dask[distributed]) is not installed")
    try:
        cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                                           host="127.0.0.1", dashboard_address=None)
    except Exception as exc:  # pragma: no cover - depends on the machine
        pytest.skip(f"a Dask LocalCluster could not start on loopback: {exc}")
    with cluster:
        yield cluster
