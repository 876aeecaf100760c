"""The shipped simulated logs: bit-for-bit regeneration, and the rig's calibration
to the paper (Osman et al. 2015) asserted from simulated data.

Two generations of logs sit in ``data/experiments``: the four of simulator
``pneusid.rig/1`` (``LEGACY_RUNS``, the twin ``RigParameters()`` tuned to move like
eq. (1)), kept as they were shipped, and the four of ``pneusid.rig/2`` with the twin
calibrated to the paper's Tables 2–4 (``SHIPPED_RUNS``, ids ending ``_rig2``).
``pneusid rig regenerate`` rebuilds the latter bit for bit; the former are checked
to be untouched, labelled version 1, and still reproduced bit for bit in their data
by version 2 (whose physics is version 1's when the payload friction is 0).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from pneusid._files import sha256_of
from pneusid.cli import main
from pneusid.logs import entry_to_dict, read_log, read_manifest
from pneusid.rig import SIMULATOR_VERSION, Rig, RigParameters, paper_twin, parameters_hash
from pneusid.rig.__main__ import _main as rig_module_main
from pneusid.rig.experiments import (
    LEGACY_RUNS,
    SHIPPED_RUNS,
    SHIPPED_VALVE_MODE,
    measure_speeds,
    regenerate,
)

SHIPPED = Path(__file__).resolve().parents[1] / "data" / "experiments"
_IDS = [r.run_id for r in SHIPPED_RUNS]
_LEGACY_IDS = [r.run_id for r in LEGACY_RUNS]


def _log(run_id: str):
    return read_log(SHIPPED / f"{run_id}.csv")


def _ramp_speed_mm_s(a, b, *, ts_s=0.01, u=255.0, window_s=(0.5, 1.0)) -> float:
    """Mean slope of a model's response to a held command over `window_s`."""
    n = int(round(window_s[1] / ts_s)) + 1
    y = scipy.signal.lfilter(b, a, np.full(n, u))
    i0, i1 = (int(round(t / ts_s)) for t in window_s)
    return (y[i1] - y[i0]) / (window_s[1] - window_s[0])


def _rig_speed_mm_s(u: float, *, load_kg=0.0, orientation="horizontal", start_mm=0.0) -> float:
    """Rod speed through the middle of the stroke (75..125 mm) under a held command."""
    rig = Rig(valve_mode=SHIPPED_VALVE_MODE)
    rig.reset(position_mm=start_mm, load_kg=load_kg, orientation=orientation)
    t, x = [], []
    for k in range(1, 2001):
        m = rig.step(u)
        t.append(m.time_s)
        x.append(m.position_mm)
    t, x = np.array(t), np.array(x)
    mid = (x >= 75.0) & (x <= 125.0)
    assert mid.sum() > 10, "the rod never crossed mid-stroke"
    return float(np.polyfit(t[mid], x[mid], 1)[0])


# --------------------------------------------------------------- shipped files
class TestShippedLogs:
    def test_regenerate_bit_for_bit_without_touching_shipped(self, tmp_path, capsys):
        before = {p.name: sha256_of(p) for p in SHIPPED.iterdir() if p.is_file()}
        assert main(["rig", "regenerate", "--out", str(tmp_path)]) == 0
        printed = capsys.readouterr().out.split()
        assert [Path(p).name for p in printed] == [f"{i}.csv" for i in _IDS]
        for run_id in _IDS:
            assert (tmp_path / f"{run_id}.csv").read_bytes() == (SHIPPED / f"{run_id}.csv").read_bytes()
        mine = {e.id: entry_to_dict(e) for e in read_manifest(tmp_path)}
        shipped = {e.id: entry_to_dict(e) for e in read_manifest(SHIPPED) if e.id in mine}
        assert set(mine) == set(_IDS) and mine == shipped
        after = {p.name: sha256_of(p) for p in SHIPPED.iterdir() if p.is_file()}
        assert after == before

    def test_regenerate_refuses_to_overwrite(self, tmp_path, capsys):
        (tmp_path / f"{_IDS[0]}.csv").write_text("keep me")
        assert main(["rig", "regenerate", "--out", str(tmp_path)]) == 2
        assert "refusing to overwrite" in capsys.readouterr().err
        assert rig_module_main(["regenerate", "--out", str(tmp_path)]) == 2
        assert (tmp_path / f"{_IDS[0]}.csv").read_text() == "keep me"
        assert sorted(p.name for p in tmp_path.iterdir()) == [f"{_IDS[0]}.csv"]

    @pytest.mark.parametrize("run", SHIPPED_RUNS + LEGACY_RUNS, ids=_IDS + _LEGACY_IDS)
    def test_labelled_simulated_with_provenance(self, run):
        log = _log(run.run_id)
        e = log.entry
        assert log.is_simulated
        assert (e.kind, e.load_kg, e.orientation, e.controller) == (
            run.kind, run.load_kg, run.orientation, "open-loop")
        if run in LEGACY_RUNS:
            assert e.provenance.simulator_version == "pneusid.rig/1" != SIMULATOR_VERSION
            assert e.provenance.parameters_hash == parameters_hash(RigParameters())
        else:
            assert e.provenance.simulator_version == SIMULATOR_VERSION == "pneusid.rig/2"
            assert e.provenance.parameters_hash == parameters_hash(paper_twin())
        assert e.provenance.seed == run.seed
        assert len(log) == run.n_samples and log.ts_s == 0.01
        if run.kind == "identification":
            assert log.time_s[-1] >= 60.0
        assert set(np.unique(log.u_pwm)) <= {-255.0, 0.0, 255.0}

    def test_legacy_logs_reproduced_by_version_2(self, tmp_path):
        # Version 2 adds only the payload friction, which is 0 in RigParameters():
        # the version-1 logs' data come out bit for bit; only the label differs.
        written = regenerate(tmp_path, runs=LEGACY_RUNS)
        assert [p.name for p in written] == [f"{i}.csv" for i in _LEGACY_IDS]
        for path in written:
            assert path.read_bytes() == (SHIPPED / path.name).read_bytes()
        mine = {e.id: entry_to_dict(e) for e in read_manifest(tmp_path)}
        shipped = {e.id: entry_to_dict(e) for e in read_manifest(SHIPPED) if e.id in mine}
        for run_id in _LEGACY_IDS:
            assert mine[run_id]["provenance"].pop("simulator_version") == SIMULATOR_VERSION
            assert shipped[run_id]["provenance"].pop("simulator_version") == "pneusid.rig/1"
            assert mine[run_id] == shipped[run_id]

    @pytest.mark.parametrize("run_id", _IDS + _LEGACY_IDS)
    def test_rod_mostly_off_the_end_stops(self, run_id):
        y = _log(run_id).position_mm
        assert np.mean((y <= 0.5) | (y >= 199.5)) < 0.05
        # Each run sweeps at least 40 % of the stroke (the shortest, the 30 s
        # validation run of the calibrated twin at 0 kg, about 97 mm).
        assert np.ptp(y) > 80.0


@pytest.fixture(scope="module")
def paper():
    from pneusid.ident.modelfile import PAPER_EQ1

    return PAPER_EQ1


@pytest.fixture(scope="module")
def identified():
    """ARX(3,3,1) on the version-1 logs (the twin RigParameters(), tuned to eq. (1))."""
    from pneusid.ident import arx

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {
            case: arx(_log(f"identification_{case}"), na=3, nb=3, nk=1,
                      validation=_log(f"validation_{case}"))
            for case in ("0kg_horizontal", "10kg_vertical")
        }


# -------------------------------------------------------------- calibration
class TestCalibration:
    """``RigParameters()`` moves like eq. (1): every figure computed, none typed in.

    (The twin calibrated to the paper's tables is checked in tests/test_calibration.py.)
    """

    def test_arx331_validation_fit_in_band(self, identified):
        # Paper: 90.7 % (MATLAB compare, free run, estimated initial state).
        fit = identified["0kg_horizontal"].fit_percent
        assert 80.0 <= fit <= 95.0

    def test_near_integrating_pole_like_eq1(self, identified, paper):
        poles = identified["0kg_horizontal"].poles
        paper_poles = np.roots(paper.a)
        slow = poles[np.argmax(np.abs(poles))]
        paper_slow = paper_poles[np.argmax(np.abs(paper_poles))]
        assert abs(slow.imag) < 1e-12 and abs(slow.real - paper_slow.real) < 0.002
        # The other two are fast, well inside the unit circle (paper: 0.71, 0.22).
        others = np.sort(np.abs(poles))[:2]
        assert np.all(others < 0.8)

    def test_identified_speed_at_255_matches_eq1(self, identified, paper):
        r = identified["0kg_horizontal"]
        assert _ramp_speed_mm_s(r.a, r.b) == pytest.approx(_ramp_speed_mm_s(paper.a, paper.b), rel=0.15)

    def test_rig_speed_at_plus_255_matches_eq1_and_retraction_a_little_faster(self, paper):
        v_eq1 = _ramp_speed_mm_s(paper.a, paper.b, window_s=(0.1, 0.3))  # ~150 mm/s (SPEC §2)
        v_ext = _rig_speed_mm_s(255.0, start_mm=0.0)
        v_ret = -_rig_speed_mm_s(-255.0, start_mm=200.0)
        assert v_ext == pytest.approx(v_eq1, rel=0.1)
        assert 1.0 < v_ret / v_ext < 1.3
        # The design speeds (coasting included) say the same.
        d_ext, d_ret = measure_speeds(Rig())
        assert 1.0 < d_ret / d_ext < 1.3

    def test_10kg_vertical_near_capacity(self):
        p = RigParameters()
        weight = (p.piston_mass_kg + 10.0) * p.gravity_m_s2
        margin = p.usable_force_n - weight - p.coulomb_friction_n
        assert 0.0 < margin < 0.25 * p.usable_force_n  # lifts, with little to spare
        v_vertical = _rig_speed_mm_s(255.0, load_kg=10.0, orientation="vertical")
        v_horizontal = _rig_speed_mm_s(255.0, load_kg=10.0, orientation="horizontal")
        assert 0.0 < v_vertical < 0.4 * v_horizontal

    def test_10kg_vertical_fits_a_linear_model_worse(self, identified):
        # Gravity makes the rig strongly asymmetric (slow up, fast down), which
        # a linear ARX cannot follow: a lesson the load-case notebook shows.
        assert identified["10kg_vertical"].fit_percent < identified["0kg_horizontal"].fit_percent

    def test_initial_force_near_minus_600_n(self):
        # Figs. 16-17 start near -600 N with chamber 1 empty.
        rig = Rig(seed=7)
        first = rig.reset(position_mm=0.0)
        assert -700.0 < rig.force_n(first.p1_mpa) < -550.0
