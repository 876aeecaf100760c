"""Tests of pneusid.codegen: the generated C header, compiled and run, against Python.

The reference is the Python runtime controller rebuilt from the same gains file,
``read_gains(path).controller()`` (a :class:`pneusid.controllers.PFCOController`),
stepped over the same (y, r) trajectory. The header is compiled and loaded by the
library's own machinery (:class:`pneusid.ccheck.CompiledController`, the one
``pneusid codegen --check`` uses), which calls ``<prefix>_step`` per sample and
reads back the command, the valve duties, the fault bookkeeping and x̂ exactly.

Both sides follow one definition of the law, :mod:`pneusid.law`: the runtime
controller computes it on Python floats, every sum left to right and nothing
fused (no BLAS, whose kernels may fuse and reorder), and the template writes
the same operations in the same order; the C side is compiled with
-ffp-contract=off so that GCC does not fuse either. So the comparison is bit
for bit, on the first-order design and on the 3-state eq. (1) alike; the
1e-12-of-full-scale bound is kept as the looser statement it was before.
"""

import json
import os
import re
import warnings

import control
import numpy as np
import pytest

from pneusid._files import sha256_of
from pneusid.cbuild import CompilerNotFoundError
from pneusid.ccheck import CompiledController
from pneusid.cli import main
from pneusid.codegen import FAULT_CODES, c_header, write_c_header
from pneusid.errors import (
    CodegenError,
    GainsFormatError,
    ParameterError,
    ParameterTypeError,
    PneusidError,
    SensorFaultWarning,
)
from pneusid.excitation import comparator_duties
from pneusid.gains import build_gains, read_gains, write_gains
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.observer import design_observer
from pneusid.pfc import design_pfc

# ------------------------------------------------------------------ helpers


def _build(tmp_path, header: str, prefix: str) -> "Driver":
    """The header compiled by the library's own machinery (pneusid.cbuild, CFLAGS there)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    real = "float" if f"typedef float {prefix}_real;" in header else "double"
    try:
        return Driver(CompiledController(header, prefix=prefix, real=real, folder=tmp_path))
    except CompilerNotFoundError as exc:
        pytest.skip(str(exc))


class Driver:
    """Runs a compiled controller over a (y, r) trajectory and records what the C state holds."""

    def __init__(self, ctl):
        self.ctl = ctl

    def step(self, y_mm, r_mm, *, position_mm=None, x0=None):
        ctl = self.ctl
        rc = ctl.reset(x0=x0, position_mm=position_mm)
        out = {k: [] for k in ("u", "valves", "n_faults", "last_fault_k", "last_fault", "xhat")}
        for y, r in zip(map(float, y_mm), map(float, r_mm)):
            u = ctl.step(y, r)
            out["u"].append(u)
            out["valves"].append(ctl.valves(u))
            out["n_faults"].append(ctl.n_faults)
            out["last_fault_k"].append(ctl.last_fault_k)
            out["last_fault"].append(ctl.last_fault)
            out["xhat"].append(ctl.state)
        return {"reset_rc": rc, **{k: np.array(v) for k, v in out.items()}}

    def valves(self, u_pwm):
        return [self.ctl.valves(float(u)) for u in u_pwm]


def _reason_code(reason: str) -> int:
    if "outside the stroke" in reason:
        return FAULT_CODES["OUT_OF_STROKE"]
    for start, name in (
        ("measurement frozen", "FROZEN"),
        ("measurement y_mm=", "Y_NOT_FINITE"),
        ("setpoint r_mm=", "R_NOT_FINITE"),
        ("measurement jumped", "JUMP"),
        ("observer state", "STATE_NOT_FINITE"),
        ("command", "U_NOT_FINITE"),
    ):
        if reason.startswith(start):
            return FAULT_CODES[name]
    raise AssertionError(f"unknown fault reason {reason!r}")


def _python_run(gains, y_mm, r_mm, *, position_mm=None, x0=None):
    """The reference: the controller rebuilt from the gains file, sample by sample."""
    ctl = gains.controller()
    ctl.reset(x0=x0, position_mm=position_mm)
    u, xhat, n_faults, last_k, last_code = [], [], [], [], []
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", SensorFaultWarning)
        for y, r in zip(y_mm, r_mm):
            u.append(ctl.step(y, r))
            xhat.append(ctl.state)
            faults = ctl.faults
            n_faults.append(len(faults))
            last_k.append(faults[-1][0] if faults else 0)
            last_code.append(_reason_code(faults[-1][1]) if faults else FAULT_CODES["NONE"])
    return {
        "u": np.array(u), "xhat": np.array(xhat), "n_faults": np.array(n_faults),
        "last_fault_k": np.array(last_k), "last_fault": np.array(last_code), "faults": ctl.faults,
    }


def _assert_same_bookkeeping(c, py):
    np.testing.assert_array_equal(c["n_faults"], py["n_faults"])
    np.testing.assert_array_equal(c["last_fault_k"], py["last_fault_k"])
    np.testing.assert_array_equal(c["last_fault"], py["last_fault"])


# ----------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def eq1_gains_path(tmp_path_factory):
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    o = design_observer(d.A, d.C, (0.05, 0.04, 0.001))
    return write_gains(tmp_path_factory.mktemp("gains") / "gains.json", build_gains(d, o, model=PAPER_EQ1))


@pytest.fixture(scope="module")
def eq1_gains(eq1_gains_path):
    return read_gains(eq1_gains_path)


@pytest.fixture(scope="module")
def double_driver(eq1_gains, tmp_path_factory):
    return _build(tmp_path_factory.mktemp("c_double"), c_header(eq1_gains), "pfco")


@pytest.fixture(scope="module")
def float_driver(eq1_gains, tmp_path_factory):
    header = c_header(eq1_gains, prefix="axis_f", real="float")
    return _build(tmp_path_factory.mktemp("c_float"), header, "axis_f")


NAN_AT, JUMP_AT, INF_AT, R_NAN_AT = 120, 200, 202, 260


@pytest.fixture(scope="module")
def trajectory(eq1_gains):
    """A closed loop on eq. (1): setpoint steps that saturate both ways, sensor faults."""
    a, b = PAPER_EQ1.a, PAPER_EQ1.b
    n = 400
    r = np.where(np.arange(n) < 150, 150.0, 20.0)
    r[:10] = 0.0
    r[R_NAN_AT] = np.nan
    rng = np.random.default_rng(7)
    ctl = eq1_gains.controller()
    y0 = 5.0
    ctl.reset(position_mm=y0)
    y_true, u = np.full(n + 3, y0), np.zeros(n + 3)
    y_meas = np.empty(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SensorFaultWarning)
        for k in range(n):
            j = k + 3  # ARX eq. (1) in deviation from y0: y(k) = -sum a_i y(k-i) + sum b_i u(k-i)
            y_true[j] = y0 + (-a[1:] @ (y_true[j - 3:j][::-1] - y0) + b[1:] @ u[j - 3:j][::-1])
            y_meas[k] = y_true[j] + 0.05 * rng.standard_normal()
            if k == NAN_AT:
                y_meas[k] = np.nan
            elif k == JUMP_AT:
                y_meas[k] += 40.0  # 4 samples' worth of the fastest possible motion
            elif k == INF_AT:
                y_meas[k] = -np.inf
            u[j] = ctl.step(y_meas[k], r[k])
    return {"y": y_meas, "r": r, "u": u[3:], "position_mm": y0, "faults": ctl.faults}


# -------------------------------------------------------------------- tests


def test_trajectory_exercises_saturation_and_every_measurement_fault(trajectory):
    # the test data are what they claim: otherwise the comparisons below prove less
    u = trajectory["u"]
    assert np.any(u == 255.0) and np.any(u == -255.0)
    assert np.any((np.abs(u) > 1) & (np.abs(u) < 254))
    assert [k for k, _ in trajectory["faults"]] == [NAN_AT, JUMP_AT, INF_AT, R_NAN_AT]
    assert [_reason_code(w) for _, w in trajectory["faults"]] == [
        FAULT_CODES[c] for c in ("Y_NOT_FINITE", "JUMP", "Y_NOT_FINITE", "R_NOT_FINITE")
    ]


def test_double_header_matches_python_controller(double_driver, eq1_gains, trajectory):
    y, r, y0 = trajectory["y"], trajectory["r"], trajectory["position_mm"]
    c = double_driver.step(y, r, position_mm=y0)
    py = _python_run(eq1_gains, y, r, position_mm=y0)
    assert c["reset_rc"] == 0
    # the replayed reference is the closed loop that made the data
    np.testing.assert_array_equal(py["u"], trajectory["u"])
    _assert_same_bookkeeping(c, py)
    faulted = np.isin(np.arange(len(y)), [k for k, _ in py["faults"]])
    assert np.all(c["u"][faulted] == 0.0)
    # saturated samples are exactly the limit on both sides
    sat = np.abs(py["u"]) == 255.0
    np.testing.assert_array_equal(c["u"][sat], py["u"][sat])
    # relative to the command, and to full scale where u crosses zero (cancellation)
    np.testing.assert_allclose(c["u"], py["u"], rtol=1e-12, atol=1e-12 * eq1_gains.u_limit)
    scale = np.max(np.abs(py["xhat"]))
    np.testing.assert_allclose(c["xhat"], py["xhat"], rtol=1e-12, atol=1e-12 * scale)
    # one law, one order of operations: bit for bit on 3 states too
    np.testing.assert_array_equal(c["u"], py["u"])
    np.testing.assert_array_equal(c["xhat"], py["xhat"])


def test_double_header_valves_are_the_comparator_of_u(double_driver, trajectory):
    y, r = trajectory["y"], trajectory["r"]
    c = double_driver.step(y, r, position_mm=trajectory["position_mm"])
    assert [tuple(v) for v in c["valves"]] == [comparator_duties(u) for u in c["u"]]


def test_first_order_header_is_bitwise_python(tmp_path):
    # n = 1: every product is one multiplication, so the BLAS has no freedom
    # an integrating plant: u = 0.4 (r - x̂), negative above the setpoint
    d = design_pfc(control.tf([0, 0.5], [1, -1.0], 0.01), lam=0.8, n1=1)
    path = write_gains(tmp_path / "g.json", build_gains(d, design_observer(d.A, d.C, [0.1]), u_limit=20.0))
    g = read_gains(path)
    drv = _build(tmp_path / "c", c_header(g, prefix="fo"), "fo")
    rng = np.random.default_rng(3)
    n = 300
    # mid-stroke; setpoints beyond both ends are clamped into the stroke and still saturate at +-20
    y = 100.0 + np.cumsum(0.5 * rng.standard_normal(n))
    r = 100.0 + np.repeat(rng.uniform(-400, 400, n // 30), 30)
    y[42:] += y[39] + 29.0 - y[42]  # 3 samples after the last good one: 29 mm of 30 allowed
    y[[40, 41]] = [np.nan, np.inf]
    y[100] = y[99] + 10.5  # one sample: at most 10 mm
    r[150] = -np.inf
    x0 = [3.0]
    c = drv.step(y, r, x0=x0)
    py = _python_run(g, y, r, x0=x0)
    assert np.any(py["u"] == 20.0) and np.any(py["u"] == -20.0)
    assert [k for k, _ in py["faults"]] == [40, 41, 100, 150]
    _assert_same_bookkeeping(c, py)
    np.testing.assert_array_equal(c["u"], py["u"])
    np.testing.assert_array_equal(c["xhat"], py["xhat"])


def test_state_and_command_overflow_faults_as_python(double_driver, eq1_gains):
    # a reading within the stroke and a clamped setpoint cannot overflow the law; an estimate
    # of 1e308 can: -K x̂ overflows (the command is not finite: safe state) and the prediction
    # A x̂ overflows the estimate, so from then on every sample is a fault, as in Python
    y, r, x0 = [50.0] * 4, [50.0] * 4, [1e308] * 3
    c = double_driver.step(y, r, x0=x0)
    py = _python_run(eq1_gains, y, r, x0=x0)
    assert py["last_fault"][0] == FAULT_CODES["U_NOT_FINITE"]
    assert not np.all(np.isfinite(py["xhat"][0])) and py["last_fault"][-1] == FAULT_CODES["STATE_NOT_FINITE"]
    _assert_same_bookkeeping(c, py)
    np.testing.assert_array_equal(c["u"], py["u"])
    # a reading of 1e308 mm is outside the stroke (a fault), a setpoint of 1e308 mm clamped
    c = double_driver.step([1e308, 50.0], [50.0, 1e308], position_mm=50.0)
    py = _python_run(eq1_gains, [1e308, 50.0], [50.0, 1e308], position_mm=50.0)
    assert py["last_fault"][0] == FAULT_CODES["OUT_OF_STROKE"] and py["n_faults"][-1] == 1
    assert np.isfinite(py["u"]).all() and py["u"][1] > 0 and double_driver.ctl.n_setpoint_clamps == 1
    _assert_same_bookkeeping(c, py)
    np.testing.assert_array_equal(c["u"], py["u"])


def test_reset_with_a_non_finite_position_is_refused(double_driver):
    c = double_driver.step([0.0], [0.0], position_mm=float("nan"))
    assert c["reset_rc"] == -1
    assert c["n_faults"][0] == 0  # treated as no previous measurement


def test_comparator_matches_comparator_duties(double_driver):
    edges = [0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 254.5, -254.5, 255.0, -255.0,
             0.49999999999999994, -0.49999999999999994,  # |u| + 0.5 rounds to 1 in double
             np.nextafter(0.5, 0), 12.499999999999998, 5e-324]
    u = np.concatenate([edges, np.random.default_rng(5).uniform(-255, 255, 500)])
    assert double_driver.valves(u) == [comparator_duties(v) for v in u]
    # outside the range pneusid's comparator refuses: the C one clamps or shuts
    assert double_driver.valves([300.0, -1e9, np.nan, np.inf]) == [(255, 0), (0, 255), (0, 0), (0, 0)]


def test_float_header_tracks_python(float_driver, eq1_gains, trajectory):
    y, r, y0 = trajectory["y"], trajectory["r"], trajectory["position_mm"]
    c = float_driver.step(y, r, position_mm=y0)
    py = _python_run(eq1_gains, y, r, position_mm=y0)
    _assert_same_bookkeeping(c, py)
    assert np.array_equal(c["u"], c["u"].astype(np.float32))  # really single precision
    assert not np.array_equal(c["u"], py["u"])
    np.testing.assert_allclose(c["u"], py["u"], rtol=1e-3, atol=1e-3 * eq1_gains.u_limit)
    f = [v for v in np.random.default_rng(6).uniform(-255, 255, 200).astype(np.float32)]
    assert float_driver.valves(f) == [comparator_duties(float(v)) for v in f]


def test_header_names_file_hash_design_and_version(eq1_gains_path, eq1_gains, monkeypatch):
    from pneusid import __version__

    # Printed to standard output, the header names the gains file relative to the current
    # folder (issue 10: no absolute machine path), here one folder up from the file.
    monkeypatch.chdir(eq1_gains_path.parent.parent)
    h = c_header(eq1_gains_path)
    rel = f"{eq1_gains_path.parent.name}/{eq1_gains_path.name}"
    assert f" * gains file: {rel}\n" in h and sha256_of(eq1_gains_path) in h
    assert str(eq1_gains_path.parent) not in h
    assert f"lambda = {eq1_gains.design.lam!r}, n1 = {eq1_gains.design.n1}" in h
    assert "observer poles eig(A - Kob C)  = 0.05, 0.04, 0.001" in h
    assert f"header generated by pneusid {__version__}" in h
    # 17 significant digits: every constant reads back as the exact double
    assert f"PFCO_BETA = {eq1_gains.design.beta:.17g};" in h
    for name, vec in (("K", eq1_gains.design.K), ("KOB", eq1_gains.observer.Kob), ("B", eq1_gains.design.B)):
        line = next(ln for ln in h.splitlines() if ln.startswith(f"static const pfco_real PFCO_{name}["))
        values = [float(v) for v in line.split("{")[1].rstrip("};").split(",")]
        assert values == [float(v) for v in vec]
    assert "malloc" not in h.split("*/", 1)[1]


def test_comment_delimiters_in_the_provenance_cannot_break_the_header(tmp_path):
    # "/*" inside a C comment is -Wcomment, an error under -Werror; "*/" would end the comment
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    o = design_observer(d.A, d.C, (0.05, 0.04, 0.001))
    hostile = "lab /* rig 2 */ run; x = 1; /* /*/ */*"
    path = write_gains(tmp_path / "g.json", build_gains(d, o, model=PAPER_EQ1, provenance={"source": hostile, "notes": hostile}))
    h = c_header(read_gains(path), relative_to=tmp_path)
    comment = h.split("*/", 1)[0]
    assert comment.count("/*") == 1 and "source: lab / * rig 2 * / run" in comment
    _build(tmp_path / "c", h, "pfco")  # compiles under -Wall -Wextra -Werror


def test_write_c_header_is_atomic_and_refuses_overwrite(eq1_gains_path, tmp_path):
    out = write_c_header(eq1_gains_path, tmp_path / "pfco_gains.h")
    # the header names the gains file relative to its own folder (no absolute path)
    assert out.read_text() == c_header(read_gains(eq1_gains_path), relative_to=tmp_path)
    relative = os.path.relpath(eq1_gains_path, tmp_path).replace(os.sep, "/")
    assert relative.startswith("../") and relative in out.read_text() and str(tmp_path) not in out.read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["pfco_gains.h"]  # no temp file left
    with pytest.raises(FileExistsError, match=r"pfco_gains\.h: refusing to overwrite"):
        write_c_header(eq1_gains_path, out, overwrite=False)


def test_gains_failing_schema_is_refused(eq1_gains_path, tmp_path):
    doc = json.loads(eq1_gains_path.read_text())
    doc["pfc"]["beta"] = "23.4"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(GainsFormatError, match=r"bad\.json.*beta"):
        write_c_header(bad, tmp_path / "x.h")
    with pytest.raises(GainsFormatError, match="bad.json"):
        c_header(bad)
    assert not (tmp_path / "x.h").exists()


@pytest.mark.parametrize("prefix", ["1pfco", "pf-co", "", "pf co", "_pfco", "pfcö", "pf\nco"])
def test_invalid_prefix_is_refused(eq1_gains, prefix):
    with pytest.raises(CodegenError, match=f"prefix must be a C identifier.*got {re.escape(repr(prefix))}"):
        c_header(eq1_gains, prefix=prefix)
    assert issubclass(CodegenError, PneusidError)


def test_bad_real_and_types_are_refused(eq1_gains):
    with pytest.raises(ParameterError, match="real must be one of 'double', 'float'; got 'long double'"):
        c_header(eq1_gains, real="long double")
    with pytest.raises(ParameterTypeError, match="prefix must be a string; got 3"):
        c_header(eq1_gains, prefix=3)
    with pytest.raises(ParameterTypeError, match=r"gains must be a pneusid.gains.Gains.*\(dict\)"):
        c_header({"K": [1.0]})


def test_cli_codegen_writes_header(eq1_gains_path, tmp_path, capsys):
    out = tmp_path / "axis1.h"
    rc = main(["codegen", "--gains", str(eq1_gains_path), "-o", str(out), "--prefix", "axis1",
               "--real", "float"])
    assert rc == 0
    assert f"written to {out}" in capsys.readouterr().out
    assert out.read_text() == c_header(read_gains(eq1_gains_path), prefix="axis1", real="float",
                                       relative_to=tmp_path)
    rc = main(["codegen", "--gains", str(eq1_gains_path)])
    assert rc == 0
    assert capsys.readouterr().out == c_header(read_gains(eq1_gains_path))


def test_cli_codegen_bad_input_exits_2(eq1_gains_path, tmp_path, capsys):
    rc = main(["codegen", "--gains", str(eq1_gains_path), "-o", str(tmp_path / "x.h"), "--prefix", "9x"])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("pneusid codegen: error: prefix must be a C identifier") and "'9x'" in err
    assert not (tmp_path / "x.h").exists()
    rc = main(["codegen", "--gains", str(tmp_path / "missing.json")])
    assert rc == 2 and "missing.json" in capsys.readouterr().err



# ------------------------------------------------- offset-free PFC-O (issue 12)


def _offset_free_trajectory(gains, *, d_pwm=-30.0, n=500, seed=11):
    """A closed loop of `gains` on eq. (1) with a constant input disturbance d (the
    load the disturbance observer removes), steps that saturate both ways, and
    sensor faults."""
    a, b = PAPER_EQ1.a, PAPER_EQ1.b
    r = np.where(np.arange(n) < 250, 120.0, 30.0)
    r[:10] = 0.0
    r[400] = np.nan
    rng = np.random.default_rng(seed)
    ctl = gains.controller()
    y_true, u = np.zeros(n + 3), np.zeros(n + 3)
    y_meas = np.empty(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SensorFaultWarning)
        for k in range(n):
            j = k + 3
            y_true[j] = -a[1:] @ y_true[j - 3:j][::-1] + b[1:] @ (u[j - 3:j][::-1] + d_pwm)
            y_meas[k] = y_true[j] + 0.05 * rng.standard_normal()
            if k == 150:
                y_meas[k] = np.nan
            elif k == 300:
                y_meas[k] += 40.0
            u[j] = ctl.step(y_meas[k], r[k])
    return {"y": y_meas, "r": r, "u": u[3:], "faults": ctl.faults}


@pytest.mark.parametrize("options", [
    {},
    {"hold_band_mm": 0.3},
    {"hold_band_mm": 0.3, "compensation": "hammerstein"},
], ids=["offset-free", "hold-band", "hold-band+compensation"])
def test_offset_free_header_is_bitwise_python(tmp_path, options):
    from pneusid.controllers import InputCompensation
    from pneusid.model import InputNonlinearity
    from pneusid.observer import design_disturbance_observer

    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    o = design_disturbance_observer(d.A, d.B, d.C, (0.05, 0.04, 0.001), 0.9)
    opts = dict(options)
    if opts.get("compensation") == "hammerstein":
        # u0 beyond the deadband: the safe command 0 drives the linear block (V_SAFE)
        opts["compensation"] = InputCompensation(u0_pwm=4.0, nonlinearity=InputNonlinearity(
            deadband_positive=3.0, deadband_negative=2.0, gain_positive=1.0, gain_negative=1.3))
    g = read_gains(write_gains(tmp_path / "g.json", build_gains(d, o, model=PAPER_EQ1, **opts)))
    assert g.offset_free and g.format_version == 3
    assert g.hold_band_mm == opts.get("hold_band_mm", 0.0) and g.compensation == opts.get("compensation")
    traj = _offset_free_trajectory(g)
    header = c_header(g, prefix="off")
    assert "#define OFF_N 4" in header and "#define OFF_DISTURBANCE_OBSERVER 1" in header
    assert ("OFF_HOLD_BAND_MM" in header) == ("hold_band_mm" in opts)
    assert ("OFF_V_SAFE" in header) == ("compensation" in opts)
    drv = _build(tmp_path / "c", header, "off")
    c = drv.step(traj["y"], traj["r"])
    py = _python_run(g, traj["y"], traj["r"])
    np.testing.assert_array_equal(py["u"], traj["u"])  # the replayed reference made the data
    assert np.any(py["u"] == 255.0) and np.any(py["u"] == -255.0)
    assert [k for k, _ in py["faults"]] == [150, 300, 400]
    _assert_same_bookkeeping(c, py)
    np.testing.assert_array_equal(c["u"], py["u"])
    np.testing.assert_array_equal(c["xhat"], py["xhat"])
    if "compensation" not in opts:  # (compensated, d̂ is in the units of the map's output)
        # the disturbance estimate converged to the load before the second step
        assert py["xhat"][240, -1] == pytest.approx(-30.0, abs=1.0)
    if "hold_band_mm" in opts:
        assert np.any((py["u"] == 0.0) & ~np.isin(np.arange(len(py["u"])), [150, 300, 400]))


# ------------------------------------------------- start-up at the measured position

STUDY_GAINS = "data/studies/robust_tuning_full_gains.json"  # an integrating model's design


def _hold_at(ctl, rig, *, load_kg, orientation, start, n=50):
    """Rod at rest at 100 mm, setpoint 100 mm: the commands of the first n samples."""
    from pneusid.simulate import closed_loop

    log = closed_loop(ctl, rig, np.full(n, 100.0), initial_position_mm=100.0, load_kg=load_kg,
                      orientation=orientation, reset_at_reading=start)
    return log.data["u_pwm"].to_numpy()


@pytest.mark.parametrize("load_kg, orientation", [(0.0, "horizontal"), (10.0, "vertical")])
def test_start_up_at_the_measured_position_does_not_burst(tmp_path, load_kg, orientation):
    from pneusid.rig import Rig, paper_twin

    g = read_gains(STUDY_GAINS)
    c_ctl = _build(tmp_path, c_header(g), "pfco").ctl
    c_ctl.design = g.design
    twin = paper_twin()
    # today's start (estimate at zeros) bursts: what the test below must not see
    zeros = _hold_at(g.controller(), Rig(twin), load_kg=load_kg, orientation=orientation, start=False)
    assert np.abs(zeros[:3]).tolist() == [255.0, 255.0, 255.0]
    for ctl in (g.controller(), c_ctl):
        u = _hold_at(ctl, Rig(twin), load_kg=load_kg, orientation=orientation, start=True)
        assert np.max(np.abs(u)) <= 5.0, u[:10]
    np.testing.assert_array_equal(
        _hold_at(c_ctl, Rig(twin), load_kg=load_kg, orientation=orientation, start=True),
        _hold_at(g.controller(), Rig(twin), load_kg=load_kg, orientation=orientation, start=True))


def test_offset_free_start_up_takes_over_the_held_command(tmp_path):
    # with a disturbance observer d̂ starts at the load that holds the rod, so the first
    # command is the one the valves held: a bumpless take-over (C and Python alike)
    from pneusid.observer import design_disturbance_observer

    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)  # a stable model: the law alone would want 21 PWM
    o = design_disturbance_observer(d.A, d.B, d.C, (0.05, 0.04, 0.001), 0.99)
    g = read_gains(write_gains(tmp_path / "g.json", build_gains(d, o, model=PAPER_EQ1)))
    drv = _build(tmp_path, c_header(g), "pfco")
    py = g.controller()
    py.reset(position_mm=100.0, u_pwm=30.0)
    assert drv.ctl.reset(position_mm=100.0, u_pwm=30.0) == 0
    np.testing.assert_array_equal(drv.ctl.state, py.state)
    # d̂ is what the model needs beside the held 30 PWM to rest at 100 mm: y / G(1) - u
    held = 100.0 / float(control.dcgain(control.ss(d.A, d.B.reshape(-1, 1), d.C.reshape(1, -1), 0, d.ts_s)))
    assert py.state[-1] == pytest.approx(held - 30.0, rel=1e-9)
    u_py, u_c = py.step(100.0, 100.0), drv.ctl.step(100.0, 100.0)
    assert u_c == u_py and u_py == pytest.approx(30.0, abs=1e-6)


def test_start_up_reset_refuses_bad_readings(double_driver):
    ctl = double_driver.ctl
    for position, u in ((float("nan"), 0.0), (100.0, float("inf")), (100.0, 300.0)):
        assert ctl.reset(position_mm=position, u_pwm=u) == -1
        np.testing.assert_array_equal(ctl.state, np.zeros(ctl.n_states))
    assert ctl.reset(position_mm=100.0, u_pwm=-255.0) == 0
    with pytest.raises(ParameterError, match="needs position_mm and no x0"):
        ctl.reset(u_pwm=1.0)


def test_cli_codegen_check_passes_and_prints_the_differences(tmp_path, capsys):
    out = tmp_path / "pfco_gains.h"
    rc = main(["codegen", "--gains", STUDY_GAINS, "--check", "-o", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    for phrase in ("step ", "multi-step", "start-up", "largest |du| 0 PWM", "largest |dposition| 0 mm",
                   "time per pfco_step:", "PASS"):
        assert phrase in text
    assert out.read_text() == c_header(read_gains(STUDY_GAINS), relative_to=tmp_path)


def test_cli_codegen_check_json(capsys, tmp_path):
    rc = main(["codegen", "--gains", STUDY_GAINS, "--check", "--json", "-o", str(tmp_path / "h.h")])
    doc = json.loads(capsys.readouterr().out)
    assert (tmp_path / "h.h").exists()
    assert rc == 0 and doc["status"] == "pass" and doc["max_du_pwm"] == 0.0
    assert [s["name"] for s in doc["scenarios"]] == ["step", "multi-step", "start-up"]
    assert doc["scenarios"][2]["max_abs_u_start_pwm"] <= 5.0 and doc["step_time_s"] > 0


def test_cli_codegen_check_fails_beyond_the_tolerance(tmp_path, capsys):
    # single precision differs from Python: with no tolerance the check must fail
    out = tmp_path / "pfco_gains.h"
    rc = main(["codegen", "--gains", STUDY_GAINS, "--check", "--real", "float", "--tolerance-u", "0",
               "--tolerance-mm", "0", "-o", str(out)])
    text = capsys.readouterr().out
    assert rc == 1 and "FAIL" in text and "not written" in text
    assert not out.exists()


def test_cli_codegen_check_skips_without_a_compiler(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))  # no cc, no gcc
    rc = main(["codegen", "--gains", STUDY_GAINS, "--check"])
    captured = capsys.readouterr()
    # 77, the conventional "skipped": neither a pass a script could trust nor a failure
    assert rc == 77 and "SKIPPED, nothing checked: no C compiler" in captured.err and "exit status 77" in captured.err
    assert "PASS" not in captured.out
    out = tmp_path / "pfco_gains.h"
    assert main(["codegen", "--gains", STUDY_GAINS, "--check", "--json", "-o", str(out)]) == 77
    captured = capsys.readouterr()
    assert json.loads(captured.out)["status"] == "skipped" and f"{out} not written" in captured.err
    assert not out.exists()


def test_cli_codegen_help_documents_the_skipped_exit_status(capsys):
    with pytest.raises(SystemExit):
        main(["codegen", "--help"])
    assert re.search(r"exits\s+77\s+\(skipped", capsys.readouterr().out)


def test_cli_codegen_check_options_need_check(capsys):
    rc = main(["codegen", "--gains", STUDY_GAINS, "--load-kg", "10"])
    assert rc == 2 and "need --check" in capsys.readouterr().err


def test_readme_integration_example_compiles(tmp_path):
    # the README's 100 Hz loop, compiled with the check's flags against a generated header
    from pathlib import Path

    from pneusid.cbuild import compile_object

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```c\n(.*?)```", readme, re.S)
    example = [b for b in blocks if '#include "pfco_gains.h"' in b and "int main(void)" in b]
    assert len(example) == 1, "the README's integration example is gone"
    for call in ("pfco_reset(&s, read_position_mm(), 0.0)", "pfco_step(&s,", "pfco_valves(u, &a, &b)"):
        assert call in example[0]
    try:
        obj = compile_object({"pfco_gains.h": c_header(read_gains(STUDY_GAINS)), "main.c": example[0]},
                             "main.c", folder=tmp_path)
    except CompilerNotFoundError as exc:
        pytest.skip(str(exc))
    assert obj.stat().st_size > 0
    # and a broken call is caught: the test can fail
    with pytest.raises(CodegenError, match="main.c does not compile"):
        compile_object({"pfco_gains.h": c_header(read_gains(STUDY_GAINS)),
                        "main.c": example[0].replace("pfco_reset(&s, read_position_mm(), 0.0)",
                                                     "pfco_reset(&s, NULL, NULL)")},
                       "main.c", folder=tmp_path / "broken")
