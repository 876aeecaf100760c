"""Every bad input of issue 8 (section 2), one table row each, through ``pneusid.cli.main``.

Each row runs the command line in-process and checks: exit status 2, exactly
one line on stderr that starts ``pneusid <command>: error:`` and names the
culprit (the regex), nothing on stdout, and nothing written: the whole test
folder -- including the copy of the shipped data folder -- hashes the same
before and after. Only the broken pipe runs in a subprocess (it needs a real
pipe).
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from pneusid.cli import main
from pneusid.gains import build_gains, write_gains
from pneusid.ident.modelfile import PAPER_EQ1, write_model
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import design_pfc

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "data" / "experiments"
ID_LOG = "identification_0kg_horizontal.csv"


def _tree_digest(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()} | {
        p.relative_to(root).as_posix() + "/": "dir" for p in root.rglob("*") if p.is_dir()}


def _with_column(text: str, column: str, cell) -> str:
    """The CSV `text` with `column` replaced by cell(k) for each data row k."""
    lines = text.splitlines()
    header = lines[0].split(",")
    i = header.index(column)
    out = [lines[0]]
    for k, line in enumerate(lines[1:]):
        cells = line.split(",")
        cells[i] = cell(k, cells[i])
        out.append(",".join(cells))
    return "\n".join(out) + "\n"


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    """A folder with a copy of the shipped data folder, good model and gains files, and bad inputs."""
    root = tmp_path_factory.mktemp("world")
    data = root / "data"
    shutil.copytree(SHIPPED, data)
    log_text = (data / ID_LOG).read_text()
    design = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    observer = design_observer(design.A, design.C, PAPER_OBSERVER_POLES)
    write_model(root / "model.json", PAPER_EQ1)
    write_gains(root / "gains.json", build_gains(design, observer, model=PAPER_EQ1))
    (root / "outdir").mkdir()
    (root / "loose.csv").write_text(log_text)  # a raw log outside any manifest
    dryer = np.loadtxt(REPO / "tests" / "data" / "dryer.dat")
    (root / "dryer.csv").write_text("u,y\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in dryer))  # a foreign CSV

    rng = np.random.default_rng(8)
    (root / "random.bin").write_bytes(rng.integers(0, 256, 3000, dtype=np.uint8).tobytes())
    (root / "latin1.csv").write_bytes(log_text.replace("p1_mpa", "p1_mpa_é", 1).encode("latin-1"))
    (root / "utf16.csv").write_bytes(log_text.encode("utf-16"))
    (root / "utf16be.csv").write_bytes(log_text.encode("utf-16-be"))  # no BOM
    (root / "huge1.csv").write_text(_with_column(log_text, "position_mm", lambda k, c: "1e308" if k == 5 else c))
    (root / "hugeall.csv").write_text(_with_column(log_text, "position_mm", lambda k, c: f"{(1 + k % 7) * 1e300!r}"))
    (root / "hugep1.csv").write_text(_with_column(log_text, "p1_mpa", lambda k, c: "-1e200" if k == 41 else c))

    gains = json.loads((root / "gains.json").read_text())
    gains["pfc"]["K"][0] = "INF"
    (root / "inf_gains.json").write_text(json.dumps(gains).replace('"INF"', "1e999"))
    model = json.loads((root / "model.json").read_text())
    (root / "inf_model.json").write_text(json.dumps(model).replace(str(model["a"][1]), "1e999", 1))
    (root / "zero_b.json").write_text(json.dumps({**model, "b": [0.0] * len(model["b"])}))
    (root / "unstable.json").write_text(json.dumps({**model, "a": [1.0, -2.5, 2.0, -0.4]}))

    # the orders, the columns, the command limits and the sample times no design can run with
    rng = np.random.default_rng(19)
    (root / "order3000.json").write_text(json.dumps({**model, "a": [1.0] + [0.0] * 2999 + [0.01],
                                                     "b": [0.0] + (1e-3 * rng.standard_normal(3000)).tolist(),
                                                     "orders": {"na": 3000, "nb": 3000, "nk": 1}}))
    foreign = "".join(f"{float(a)!r},{float(b)!r},{float(b) + 1!r}\n" for a, b in dryer)
    (root / "two_y.csv").write_text("u,y,y\n" + foreign)
    (root / "two_u.csv").write_text("u,u,y\n" + foreign)
    hammerstein = {**model, "structure": "hammerstein", "nonlinearity": {
        "deadband_positive": 1e6, "deadband_negative": 0.0, "gain_positive": 1.0, "gain_negative": 1.0}}
    (root / "deadband.json").write_text(json.dumps(hammerstein))
    for name, change in (("sat1000", {"saturation": {"u_min_pwm": -1000.0, "u_max_pwm": 1000.0}}),
                         ("ts002", {"ts_s": 0.02}),
                         ("u0", {"command": {"hold_band_mm": 0.0,
                                             "input_compensation": {"u0_pwm": 1e6, "nonlinearity": None}}}),
                         ("hold1e9", {"command": {"hold_band_mm": 1e9, "input_compensation": None}})):
        (root / f"{name}_gains.json").write_text(json.dumps({**gains, **change, "pfc": json.loads(
            (root / "gains.json").read_text())["pfc"]}))
    from pneusid.rig import PAPER_TWIN_FILE

    rig = json.loads(PAPER_TWIN_FILE.read_text())
    rig.pop("parameters_hash", None)
    rig["parameters"]["ts_s"] = 0.02
    (root / "slow.rig.json").write_text(json.dumps(rig))

    manifest = json.loads((data / "manifest.json").read_text())
    (root / "inf_data").mkdir()
    (root / "inf_data" / ID_LOG).write_text(log_text)
    (root / "inf_data" / "manifest.json").write_text(
        json.dumps({**manifest, "runs": manifest["runs"][:1]}).replace('"ts_s": 0.01', '"ts_s": 1e999', 1))
    (root / "traversal").mkdir()
    (root / "traversal" / ID_LOG).write_text(log_text)
    run = dict(manifest["runs"][0], file="../loose.csv")
    (root / "traversal" / "manifest.json").write_text(json.dumps({**manifest, "runs": [run]}))
    return root


IDENTIFY = ["identify", "--na", "3", "--nb", "3", "--nk", "1"]
NOTEBOOKS = ["--notebooks", str(REPO / "notebooks"), "--data", "{root}/data", "--out", "{root}/report"]

# (id, argv with {root}, regex the single stderr line must match after "pneusid <cmd>: error: ")
CASES = [
    # logs that are not UTF-8 text; say what was expected
    ("binary-log", [*IDENTIFY, "{root}/random.bin", "-o", "{root}/m.json"],
     r"random\.bin: NUL byte at offset \d+ \(line \d+\): binary data or UTF-16/32 text; expected a UTF-8 CSV"),
    ("latin1-log", [*IDENTIFY, "{root}/latin1.csv", "-o", "{root}/m.json"],
     r"latin1\.csv: not UTF-8 text \(byte 0xe9 at offset \d+, line 1\); expected a UTF-8 CSV -- if it was "
     r"saved as Latin-1"),
    ("utf16-log", [*IDENTIFY, "{root}/utf16.csv", "-o", "{root}/m.json"],
     r"utf16\.csv: UTF-16 text \(byte-order mark ff fe\); expected UTF-8"),
    ("utf16-no-bom-log", [*IDENTIFY, "{root}/utf16be.csv", "-o", "{root}/m.json"],
     r"utf16be\.csv: NUL byte at offset 0 \(line 1\): binary data or UTF-16/32 text"),
    # absurd values: the column and row, never "SVD did not converge"
    ("1e308-log", [*IDENTIFY, "{root}/huge1.csv", "-o", "{root}/m.json"],
     r"huge1\.csv, column 'position_mm', row 6: expected -10000\.\.10000 mm \(50 times the paper's 200 mm "
     r"stroke\), found 1e\+308$"),
    ("all-huge-log", [*IDENTIFY, "{root}/hugeall.csv", "-o", "{root}/m.json"],
     r"hugeall\.csv, column 'position_mm', row 1: expected .* found 1e\+300 \(6999 more such rows\)"),
    ("huge-pressure", [*IDENTIFY, "{root}/hugep1.csv", "-o", "{root}/m.json"],
     r"hugep1\.csv, column 'p1_mpa', row 42: expected -100\.\.100 MPa .*found -1e\+200"),
    ("validation-log-too", [*IDENTIFY, "{root}/data/" + ID_LOG, "--validate", "{root}/utf16.csv",
                            "-o", "{root}/m.json"], r"utf16\.csv: UTF-16 text"),
    # -o naming an existing directory
    ("identify-o-dir", [*IDENTIFY, "{root}/data/" + ID_LOG, "-o", "{root}/outdir"],
     r"-o .*outdir: is a directory; expected the path of a file to write"),
    ("design-o-dir", ["design", "--model", "{root}/model.json", "--lam", "0.95", "--n1", "2", "-o", "{root}/outdir"],
     r"-o .*outdir: is a directory"),
    ("codegen-o-dir", ["codegen", "--gains", "{root}/gains.json", "-o", "{root}/outdir"],
     r"-o .*outdir: is a directory"),
    # never over a raw log, never into the data folder (every command that writes)
    ("identify-over-raw-log", [*IDENTIFY, "{root}/data/" + ID_LOG, "-o", "{root}/data/" + ID_LOG],
     r"-o .*data/identification_0kg_horizontal\.csv: is a raw log \(its header holds the columns time_s, "
     r"u_pwm, .*\); pneusid never writes over a raw log"),
    ("identify-over-loose-raw-log", [*IDENTIFY, "{root}/data/" + ID_LOG, "-o", "{root}/loose.csv"],
     r"-o .*loose\.csv: is a raw log"),
    ("identify-over-manifest", [*IDENTIFY, "{root}/data/" + ID_LOG, "-o", "{root}/data/manifest.json"],
     r"-o .*data/manifest\.json: inside the data folder .*data \(it holds manifest\.json\); pneusid writes "
     r"nothing there but new raw logs"),
    ("identify-into-data", [*IDENTIFY, "{root}/data/" + ID_LOG, "-o", "{root}/data/models/m.json"],
     r"-o .*data/models/m\.json: inside the data folder"),
    ("design-into-data", ["design", "--model", "{root}/model.json", "--lam", "0.95", "--n1", "2",
                          "-o", "{root}/data/gains.json"], r"-o .*data/gains\.json: inside the data folder"),
    ("codegen-into-data", ["codegen", "--gains", "{root}/gains.json", "-o", "{root}/data/pfco.h"],
     r"-o .*data/pfco\.h: inside the data folder"),
    ("simulate-log-over-raw-log", ["simulate", "--gains", "{root}/gains.json", "--log-dir", "{root}/data",
                                   "--run-id", "identification_0kg_horizontal"],
     r"--log-dir .*data/identification_0kg_horizontal\.csv: refusing to overwrite an existing raw log"),
    ("simulate-bad-run-id", ["simulate", "--gains", "{root}/gains.json", "--log-dir", "{root}/outdir",
                             "--run-id", "../escape"],
     r"--run-id must be a run id of letters, digits and \._- starting with a letter or digit; got '\.\./escape'"),
    ("run-out-inside-data", ["run", *NOTEBOOKS[:4], "--out", "{root}/data/report"],
     r"--out .*data/report: inside the data folder .*data \(it holds manifest\.json\)"),
    ("run-out-is-data", ["run", *NOTEBOOKS[:4], "--out", "{root}/data"], r"--out .*data: inside the data folder"),
    ("run-data-inside-out", ["run", "--notebooks", str(REPO / "notebooks"), "--data", "{root}/data",
                             "--out", "{root}"], r"the report folder .* and the data folder .*data overlap"),
    ("rig-regenerate-over-shipped", ["rig", "regenerate", "--out", "{root}/data"],
     r"refusing to overwrite shipped raw logs"),
    # 1e999 (inf) in a JSON document: named by its JSON path
    ("simulate-inf-gains", ["simulate", "--gains", "{root}/inf_gains.json"],
     r"inf_gains\.json: \$\.pfc\.K\[0\]: non-finite number 1e999 is not allowed in a gains format file$"),
    ("codegen-inf-gains", ["codegen", "--gains", "{root}/inf_gains.json"],
     r"inf_gains\.json: \$\.pfc\.K\[0\]: non-finite number 1e999"),
    ("design-inf-model", ["design", "--model", "{root}/inf_model.json", "--lam", "0.9", "--n1", "2"],
     r"inf_model\.json: \$\.a\[1\]: non-finite number 1e999 is not allowed in a model format file"),
    ("tune-inf-model", ["tune", "--model", "{root}/inf_model.json"], r"inf_model\.json: \$\.a\[1\]: non-finite"),
    ("inf-manifest", [*IDENTIFY, "{root}/inf_data/" + ID_LOG, "-o", "{root}/m.json"],
     r"inf_data/manifest\.json: \$\.runs\[0\]\.ts_s: non-finite number 1e999 is not allowed in a manifest"),
    # numbers out of range: the largest allowed value, the option as typed
    ("simulate-duration-1e9", ["simulate", "--gains", "{root}/gains.json", "--duration", "1e9"],
     r"--duration must be a finite number > 0 and <= 600; got 1000000000\.0 \(the largest allowed is 600 s = "
     r"60000 samples at Ts = 0\.01 s\)"),
    ("tune-duration-1e9", ["tune", "--model", "{root}/model.json", "--duration", "1e9"],
     r"--duration must be a finite number > 0 and <= 60; .*largest allowed is 60 s"),
    ("simulate-duration-one-sample", ["simulate", "--gains", "{root}/gains.json", "--duration", "0.005"],
     r"--duration must cover at least 2 samples \(>= 0\.02 s at Ts = 0\.01 s\); got 0\.005"),
    ("simulate-seed-negative", ["simulate", "--gains", "{root}/gains.json", "--plant", "rig", "--seed", "-1"],
     r"--seed must be an integer >= 0; got -1$"),
    ("identify-horizon-too-long", [*IDENTIFY, "{root}/data/" + ID_LOG, "--horizon", "100000", "-o", "{root}/m.json"],
     r"--horizon 100000 is not shorter than the estimation data \(.*: 7000 samples\); expected 1 <= --horizon "
     r"< 7000"),
    ("identify-horizon-zero", [*IDENTIFY, "{root}/data/" + ID_LOG, "--horizon", "0", "-o", "{root}/m.json"],
     r"--horizon must be an integer >= 1; got 0"),
    ("identify-na-negative", ["identify", "{root}/data/" + ID_LOG, "--na", "-1", "--nb", "3", "--nk", "1",
                              "-o", "{root}/m.json"], r"--na must be an integer >= 1; got -1"),
    ("identify-nk-negative", ["identify", "{root}/data/" + ID_LOG, "--na", "2", "--nb", "3", "--nk", "-1",
                              "-o", "{root}/m.json"], r"--nk must be an integer >= 0; got -1$"),
    ("identify-na-zero-arx", ["identify", "{root}/data/" + ID_LOG, "--na", "0", "--nb", "3", "--nk", "1",
                              "-o", "{root}/m.json"], r"--na must be an integer >= 1; got 0$"),
    # identification options (issue 9): a foreign CSV, the structure, the orders, overwriting a model
    ("identify-foreign-one-column", ["identify", "{root}/dryer.csv", "--input-col", "u", "--na", "2", "--nb", "2",
                                     "--nk", "3", "-o", "{root}/m.json"],
     r"--input-col needs --output-col too: a foreign CSV is read by its input and output columns$"),
    ("identify-foreign-no-column", ["identify", "{root}/dryer.csv", "--input-col", "volt", "--output-col", "y",
                                    "--ts", "0.08", "--na", "2", "--nb", "2", "--nk", "3", "-o", "{root}/m.json"],
     r"dryer\.csv: no column 'volt' \(--input-col\); the header has 'u', 'y'$"),
    ("identify-foreign-no-ts", ["identify", "{root}/dryer.csv", "--input-col", "u", "--output-col", "y",
                                "--na", "2", "--nb", "2", "--nk", "3", "-o", "{root}/m.json"],
     r"dryer\.csv: no sample time: give --ts \(seconds\) or a time column \(--time-col\) \(the header has 'u', 'y'\)$"),
    ("identify-ts-negative", ["identify", "{root}/dryer.csv", "--input-col", "u", "--output-col", "y",
                              "--ts", "-0.1", "--na", "2", "--nb", "2", "--nk", "3", "-o", "{root}/m.json"],
     r"--ts must be a finite number > 0; got -0\.1$"),
    ("identify-ts-disagrees", [*IDENTIFY, "{root}/data/" + ID_LOG, "--ts", "0.02", "-o", "{root}/m.json"],
     r"--ts 0\.02 disagrees with the log's sample time 0\.01 s \(.*identification_0kg_horizontal\.csv\)$"),
    ("identify-structure-unknown", [*IDENTIFY, "{root}/data/" + ID_LOG, "--structure", "armax"],
     r"argument --structure: invalid choice: 'armax'"),
    ("identify-orders-and-na", ["identify", "{root}/data/" + ID_LOG, "--orders", "auto", "--na", "3",
                                "-o", "{root}/m.json"], r"give --orders auto or --na/--nb/--nk, not both \(got --na too\)$"),
    ("identify-integrator-on-arx", [*IDENTIFY, "{root}/data/" + ID_LOG, "--integrator", "-o", "{root}/m.json"],
     r"--integrator applies to oe and hammerstein \(use --structure arx-integrator"),
    ("identify-intercept-on-oe", [*IDENTIFY, "{root}/data/" + ID_LOG, "--structure", "oe", "--intercept",
                                  "-o", "{root}/m.json"], r"--intercept applies to arx and arx-integrator; got --structure oe$"),
    ("identify-narx-degree-zero", ["identify", "{root}/data/" + ID_LOG, "--structure", "narx", "--degree", "0",
                                   "-o", "{root}/m.json"], r"--degree must be an integer >= 1; got 0$"),
    ("identify-over-existing-model", [*IDENTIFY, "{root}/data/" + ID_LOG, "-o", "{root}/model.json"],
     r"-o .*model\.json: a model file exists there already; give --force to replace it"),
    ("identify-default-output-exists", [*IDENTIFY, "{root}/data/" + ID_LOG],
     r"-o model\.json: a model file exists there already; give --force"),
    ("identify-plot-into-data", [*IDENTIFY, "{root}/data/" + ID_LOG, "--plot", "{root}/data/figures",
                                 "-o", "{root}/m.json"], r"--plot .*data/figures: inside the data folder"),
    ("simulate-step-1000", ["simulate", "--gains", "{root}/gains.json", "--step", "1000"],
     r"--step 1000 mm leaves the stroke: a step from rest at 0 mm must end inside the cylinder's 0\.\.200 mm"),
    ("simulate-step-negative", ["simulate", "--gains", "{root}/gains.json", "--step", "-50"],
     r"--step must be > 0 mm: a step up from rest at 0 mm, inside the 0\.\.200 mm stroke; got -50"),
    ("simulate-step-nan", ["simulate", "--gains", "{root}/gains.json", "--step", "nan"],
     r"--step must be a finite number; got nan"),
    ("tune-step-1000", ["tune", "--model", "{root}/model.json", "--step", "1000"], r"--step 1000 mm leaves the stroke"),
    ("simulate-load-on-model", ["simulate", "--gains", "{root}/gains.json", "--load-kg", "5"],
     r"--load-kg must be 0 with --plant model"),
    ("simulate-load-huge", ["simulate", "--gains", "{root}/gains.json", "--plant", "rig", "--load-kg", "1e9"],
     r"--load-kg must be a finite number >= 0 and <= 100; got 1000000000\.0"),
    ("design-u-limit-inf", ["design", "--model", "{root}/model.json", "--lam", "0.9", "--n1", "2",
                            "--u-limit", "1e999"], r"--u-limit must be a finite number > 0 and <= 255; got inf"),
    ("design-u-limit-over-pwm", ["design", "--model", "{root}/model.json", "--lam", "0.9", "--n1", "2",
                                 "--u-limit", "1000"], r"--u-limit must be a finite number > 0 and <= 255"),
    ("tune-top-zero", ["tune", "--model", "{root}/model.json", "--top", "0"], r"--top must be an integer >= 1; got 0"),
    ("tune-n1-max-huge", ["tune", "--model", "{root}/model.json", "--n1-max", "100000"],
     r"--n1-max must be an integer >= 1 and <= 500; got 100000"),
    # pneusid tune --robust: every option by the name typed, before any work
    ("tune-robust-quantile-1", ["tune", "--model", "{root}/model.json", "--robust", "--quantile", "1"],
     r"--quantile must be a finite number > 0 and < 1; got 1\.0"),
    ("tune-robust-scenarios-0", ["tune", "--model", "{root}/model.json", "--robust", "--scenarios", "0"],
     r"--scenarios must be an integer >= 1 and <= 10000; got 0"),
    ("tune-robust-seed-negative", ["tune", "--model", "{root}/model.json", "--robust", "--seed", "-1"],
     r"--seed must be an integer >= 0; got -1"),
    ("tune-robust-popsize-0", ["tune", "--model", "{root}/model.json", "--robust", "--popsize", "0"],
     r"--popsize must be an integer >= 1; got 0"),
    ("tune-robust-maxiter-0", ["tune", "--model", "{root}/model.json", "--robust", "--maxiter", "0"],
     r"--maxiter must be an integer >= 1; got 0"),
    ("tune-robust-chunk-0", ["tune", "--model", "{root}/model.json", "--robust", "--chunk-size", "0"],
     r"--chunk-size must be an integer >= 1; got 0"),
    ("tune-robust-max-ms", ["tune", "--model", "{root}/model.json", "--robust", "--max-ms", "0.5"],
     r"--max-ms must be a finite number >= 1; got 0\.5"),
    ("tune-robust-scheduler", ["tune", "--model", "{root}/model.json", "--robust", "--scheduler", "localhost:8786"],
     r"--scheduler must be a Dask scheduler address such as tcp://HOST:PORT; got 'localhost:8786'"),
    ("tune-robust-rig-missing", ["tune", "--model", "{root}/model.json", "--robust", "--rig", "{root}/nope.rig.json"],
     r"--rig .*nope\.rig\.json: no such file"),
    ("tune-robust-study-in-data", ["tune", "--model", "{root}/model.json", "--robust", "--study",
                                   "{root}/data/study.json"], r"--study .*data/study\.json: inside the data folder"),
    ("tune-robust-disturbance-pole-alone", ["tune", "--model", "{root}/model.json", "--robust", "--disturbance-pole",
                                            "0.9"], r"--disturbance-pole needs --disturbance-observer"),
    ("tune-robust-disturbance-pole-1", ["tune", "--model", "{root}/model.json", "--robust", "--disturbance-observer",
                                        "--disturbance-pole", "1"],
     r"--disturbance-pole must be a finite number >= 0 and < 1; got 1\.0"),
    ("tune-hold-band-without-robust", ["tune", "--model", "{root}/model.json", "--hold-band", "0.2"],
     r"--hold-band needs --robust$"),
    ("tune-robust-search-hold-band-0", ["tune", "--model", "{root}/model.json", "--robust", "--search-hold-band", "0"],
     r"--search-hold-band must be a finite number > 0 and <= 2; got 0\.0"),
    ("tune-robust-both-hold-bands", ["tune", "--model", "{root}/model.json", "--robust", "--hold-band", "0.1",
                                     "--search-hold-band", "0.5"], r"give --hold-band or --search-hold-band, not both"),
    ("tune-robust-max-sign-changes", ["tune", "--model", "{root}/model.json", "--robust", "--max-sign-changes", "-1"],
     r"--max-sign-changes must be an integer >= 0; got -1"),
    ("tune-robust-max-sign-changes-word", ["tune", "--model", "{root}/model.json", "--robust", "--max-sign-changes",
                                           "lots"],
     r"--max-sign-changes must be an integer >= 0, 'paper' or 'none'; got 'lots'$"),
    ("design-min-delay-margin-negative", ["design", "--model", "{root}/model.json", "--lam", "0.95", "--n1", "2",
                                          "--min-delay-margin", "-1"],
     r"--min-delay-margin must be a finite number >= 0; got -1\.0$"),
    ("design-settling-band-zero", ["design", "--model", "{root}/model.json", "--lam", "0.95", "--n1", "2",
                                   "--settling-band", "0"],
     r"--settling-band must be a finite number > 0 and <= 50; got 0\.0$"),
    ("tune-robust-gate-threshold", ["tune", "--model", "{root}/model.json", "--robust", "--min-delay-margin", "0.2"],
     r"--min-delay-margin applies to the grid rules \(pneusid tune without --robust\) and pneusid design; the robust "
     r"search holds the gate at its defaults \(min_delay_margin_samples = 0\.5\)$"),
    ("tune-scenarios-without-robust", ["tune", "--model", "{root}/model.json", "--scenarios", "5"],
     r"--scenarios needs --robust$"),
    ("tune-scheduler-without-robust", ["tune", "--model", "{root}/model.json", "--scheduler", "tcp://h:1"],
     r"--scheduler needs --robust$"),
    # the Dask scheduler: its address checked, and refused at once when nothing listens there
    ("tune-robust-scheduler-no-host", ["tune", "--model", "{root}/model.json", "--robust", "--scheduler", "tcp://"],
     r"--scheduler tcp://: expected tcp://HOST:PORT \(a host and a port\); got 'tcp://'$"),
    ("tune-robust-scheduler-not-a-port", ["tune", "--model", "{root}/model.json", "--robust", "--scheduler",
                                          "tcp://127.0.0.1:notaport"],
     r"--scheduler tcp://127\.0\.0\.1:notaport: the port must be an integer 1\.\.65535; got 'notaport'$"),
    ("tune-robust-scheduler-refused", ["tune", "--model", "{root}/model.json", "--robust", "--scheduler",
                                       "tcp://127.0.0.1:1"],
     r"--scheduler tcp://127\.0\.0\.1:1: no Dask scheduler reachable there \(connection refused\)$"),
    ("tune-robust-scenarios-1e9", ["tune", "--model", "{root}/model.json", "--robust", "--scenarios", "1000000000"],
     r"--scenarios must be an integer >= 1 and <= 10000; got 1000000000$"),
    ("tune-robust-hold-band-1e9", ["tune", "--model", "{root}/model.json", "--robust", "--hold-band", "1e9"],
     r"--hold-band must be a finite number >= 0 and <= 2; got 1000000000\.0$"),
    ("tune-robust-search-hold-band-1e9", ["tune", "--model", "{root}/model.json", "--robust",
                                          "--search-hold-band", "1e9"],
     r"--search-hold-band must be a finite number > 0 and <= 2; got 1000000000\.0$"),
    ("tune-robust-rig-other-ts", ["tune", "--model", "{root}/model.json", "--robust", "--rig", "{root}/slow.rig.json"],
     r"--rig .*slow\.rig\.json: the twin samples at Ts = 0\.02 s but --model .*model\.json was identified at "
     r"Ts = 0\.01 s"),
    # orders, columns, command limits and sample times no design runs with
    ("design-order-3000", ["design", "--model", "{root}/order3000.json", "--lam", "0.95", "--n1", "2"],
     r"--model .*order3000\.json has 3000 states \(a of degree 3000, b of 3001 coefficients\); a PFC-O design "
     r"supports at most 20"),
    ("tune-order-3000", ["tune", "--model", "{root}/order3000.json"], r"--model .*order3000\.json has 3000 states"),
    ("identify-two-y-columns", ["identify", "{root}/two_y.csv", "--input-col", "u", "--output-col", "y", "--ts",
                                "0.08", "--na", "2", "--nb", "2", "--nk", "3", "-o", "{root}/m.json"],
     r"two_y\.csv: 2 columns are named 'y' \(--output-col; columns 2, 3 of the header\); expected one"),
    ("identify-two-u-columns", ["identify", "{root}/two_u.csv", "--input-col", "u", "--output-col", "y", "--ts",
                                "0.08", "--na", "2", "--nb", "2", "--nk", "3", "-o", "{root}/m.json"],
     r"two_u\.csv: 2 columns are named 'u' \(--input-col; columns 1, 2 of the header\)"),
    ("design-hold-band-1e9", ["design", "--model", "{root}/model.json", "--lam", "0.95", "--n1", "2",
                              "--disturbance-observer", "--hold-band", "1e9"],
     r"--hold-band must be a finite number >= 0 and <= 2; got 1000000000\.0$"),
    ("design-deadband-1e6-compensated", ["design", "--model", "{root}/deadband.json", "--lam", "0.95", "--n1", "2",
                                         "--input-compensation"],
     r"--input-compensation: --model .*deadband\.json: compensation deadband_positive must be a finite number "
     r"< 255; got 1000000\.0$"),
    ("simulate-u0-1e6", ["simulate", "--gains", "{root}/u0_gains.json"],
     r"u0_gains\.json: \$\.command\.input_compensation\.u0_pwm: 1000000\.0 is greater than or equal to the "
     r"maximum of 255"),
    ("simulate-hold-band-1e9-file", ["simulate", "--gains", "{root}/hold1e9_gains.json"],
     r"hold1e9_gains\.json: \$\.command\.hold_band_mm: 1000000000\.0 is greater than the maximum of 2"),
    ("codegen-saturation-1000", ["codegen", "--gains", "{root}/sat1000_gains.json"],
     r"sat1000_gains\.json: \$\.saturation\.u_(min|max)_pwm: -?1000\.0 is (less|greater) than the (minimum|maximum) "
     r"of -?255"),
    ("simulate-ts-disagrees-with-model", ["simulate", "--gains", "{root}/ts002_gains.json"],
     r"ts002_gains\.json: \$\.ts_s: the law's sample time 0\.02 s disagrees with its model's \$\.model\.ts_s = "
     r"0\.01 s"),
    ("simulate-rig-other-ts", ["simulate", "--gains", "{root}/gains.json", "--plant", "rig", "--rig",
                               "{root}/slow.rig.json"],
     r"--gains .*gains\.json cannot run on --rig .*slow\.rig\.json: the design samples at Ts = 0\.01 s and the "
     r"twin slow\.rig\.json at 0\.02 s"),
    ("rig-calibrate-payload-on-0kg", ["rig", "calibrate", "{root}/data/" + ID_LOG, "--params",
                                      "payload_friction_n_per_n", "-o", "{root}/r.json"],
     r"payload_friction_n_per_n cannot be determined from these logs: it acts only on a horizontal log with a "
     r"payload \(load_kg > 0\), and none is one \(identification_0kg_horizontal\.csv \(0 kg horizontal\)\)"),
    # a model that cannot be tuned: the file and what is wrong with it
    ("tune-zero-b", ["tune", "--model", "{root}/zero_b.json"],
     r"--model .*zero_b\.json: the model's b is all zero, so u has no effect on y"),
    ("design-zero-b", ["design", "--model", "{root}/zero_b.json", "--lam", "0.9", "--n1", "2"],
     r"--model .*zero_b\.json: the model's b is all zero"),
    ("tune-unstable", ["tune", "--model", "{root}/unstable.json"],
     r"--model .*unstable\.json: the model is unstable: pole 1\.10129\+0\.363417j lies outside the unit circle "
     r"\(\|p\| = 1\.16 > 1\)"),
    # the pipeline: unknown parameters and notebooks, a negative timeout
    ("run-set-unknown-name", ["run", *NOTEBOOKS, "--set", "01_excitation.UNKNOWN=1"],
     r"notebook 01_excitation has no parameter 'UNKNOWN'; its parameters are: N_SAMPLES, TS_S, .*RUN_ID, GUARD_LOAD_KG, GUARD_ORIENTATION$"),
    ("run-set-unknown-notebook", ["run", *NOTEBOOKS, "--set", "09_nothing.X=1"],
     r"parameters given for unknown notebooks \['09_nothing'\]; the notebooks are \['01_excitation'"),
    ("run-set-environment-name", ["run", *NOTEBOOKS, "--set", "04_load_cases.REPORT_DIR='/tmp'"],
     r"notebook 04_load_cases: REPORT_DIR comes from the environment and is set by the pipeline"),
    ("run-timeout-negative", ["run", *NOTEBOOKS, "--timeout", "-1"],
     r"--timeout must be a finite number > 0 and <= 86400; got -1\.0"),
    # argparse's own errors: one line, no usage block
    ("argparse-bad-int", ["identify", "{root}/data/" + ID_LOG, "--na", "x", "--nb", "3", "--nk", "1"],
     r"argument --na: invalid int value: 'x'$"),
    ("identify-orders-missing", ["identify", "{root}/data/" + ID_LOG],
     r"arx needs --na, --nb and --nk \(missing --na, --nb, --nk\), or --orders auto$"),
    ("argparse-choice", ["simulate", "--gains", "{root}/gains.json", "--orientation", "upside-down"],
     r"argument --orientation: invalid choice: 'upside-down'"),
    ("argparse-no-command", [], r"the following arguments are required: COMMAND$"),
    ("argparse-unknown-command", ["bogus"], r"argument COMMAND: invalid choice: 'bogus'"),
    ("argparse-rig-action", ["rig", "regenerate"], r"the following arguments are required: --out$"),
    # what already worked stays refused
    ("manifest-path-traversal", [*IDENTIFY, "{root}/traversal/" + ID_LOG, "-o", "{root}/m.json"],
     r"traversal/manifest\.json: runs\[0\]\.file: '\.\./loose\.csv' does not match"),
    ("set-code", ["run", *NOTEBOOKS, "--set", "01_excitation.SEED=__import__('os').system('true')"],
     r"VALUE \"__import__\('os'\)\.system\('true'\)\" is not a Python literal"),
    ("codegen-c-injection", ["codegen", "--gains", "{root}/gains.json", "--prefix", 'x; system("rm -rf /");'],
     r"prefix .*C identifier"),
    ("missing-gains", ["simulate", "--gains", "{root}/nope.json"], r"--gains .*nope\.json: no such file$"),
    ("missing-model", ["design", "--model", "{root}/nope.json", "--lam", "0.9", "--n1", "2"],
     r"nope\.json: model file not found"),
]


@pytest.mark.parametrize("argv, pattern", [pytest.param(a, p, id=i) for i, a, p in CASES])
def test_bad_input_exits_2_with_one_named_line_and_writes_nothing(world, capsys, monkeypatch, argv, pattern):
    monkeypatch.chdir(world)  # a default output (model.json) would land in the hashed folder
    before = _tree_digest(world)
    capsys.readouterr()
    code = main([a.format(root=world) for a in argv])
    out, err = capsys.readouterr()
    command = argv[0] if argv and argv[0] != "bogus" else None
    prefix = "pneusid rig regenerate" if argv[:2] == ["rig", "regenerate"] and len(argv) == 2 else (
        f"pneusid {command}" if command else "pneusid")
    assert code == 2, (out, err)
    assert out == ""
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith(f"{prefix}: error: "), err
    assert re.search(pattern, err[len(prefix) + 9:].rstrip("\n")), err
    assert "Traceback" not in err
    assert _tree_digest(world) == before  # nothing written, nothing changed
    assert not (world / "report").exists()


def test_a_foreign_csv_in_huge_units_identifies_the_same_model_without_warnings(world, tmp_path, capsys):
    # every figure of the residual tests is a ratio of correlations: data in 1e90 units
    # (whose fourth powers overflow float64) give the model of the same data in 1 units
    dryer = np.loadtxt(REPO / "tests" / "data" / "dryer.dat")
    paths = {}
    for scale in (1.0, 1e90):
        paths[scale] = tmp_path / f"dryer_{scale:g}.csv"
        paths[scale].write_text("u,y\n" + "".join(f"{float(a) * scale!r},{float(b) * scale!r}\n" for a, b in dryer))
    docs = {}
    for scale, path in paths.items():
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert main(["identify", str(path), "--input-col", "u", "--output-col", "y", "--ts", "0.08", "--na", "2",
                         "--nb", "2", "--nk", "3", "-o", str(tmp_path / f"m{scale:g}.json"), "--json"]) == 0
        docs[scale] = json.loads(capsys.readouterr().out)
    for key in ("a", "b"):
        np.testing.assert_allclose(docs[1e90][key], docs[1.0][key], rtol=1e-9)
    big, unit = docs[1e90]["verdict"], docs[1.0]["verdict"]
    assert big["status"] == unit["status"]
    assert {k: c["pass"] for k, c in big["checks"].items()} == {k: c["pass"] for k, c in unit["checks"].items()}
    for name in ("whiteness", "independence"):
        assert big["checks"][name]["value"] == pytest.approx(unit["checks"][name]["value"], rel=1e-9)


def test_a_utf8_log_with_a_bom_still_reads(world, tmp_path, capsys):
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + (world / "data" / ID_LOG).read_bytes())
    out = tmp_path / "m.json"
    assert main([*IDENTIFY, str(bom), "-o", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["model_file"] == str(out)


def test_new_raw_logs_may_still_go_into_a_data_folder(world, tmp_path, capsys):
    # the one write allowed inside a data folder: a new raw log and its manifest entry
    data = tmp_path / "data"
    shutil.copytree(SHIPPED, data)
    assert main(["simulate", "--gains", str(world / "gains.json"), "--duration", "2",
                 "--log-dir", str(data), "--run-id", "new-run"]) == 0
    from pneusid.logs import read_manifest

    assert [e.id for e in read_manifest(data)][-1] == "new-run"
    for name in (p.name for p in SHIPPED.iterdir()):
        if name != "manifest.json":
            assert (data / name).read_bytes() == (SHIPPED / name).read_bytes()


def _strict_json(text: str):
    def refuse(constant):
        raise AssertionError(f"bare {constant} in --json output")
    return json.loads(text, parse_constant=refuse)


def test_json_output_is_valid_json_with_null_for_nan(world, capsys):
    # settling is not reached within 0.3 s: NaN in the metrics, null in the JSON, and
    # the run says the rod did not reach the setpoint (exit 1, not a bad input)
    assert main(["simulate", "--gains", str(world / "gains.json"), "--duration", "0.3", "--json"]) == 1
    doc = _strict_json(capsys.readouterr().out)
    assert doc["metrics"]["settling_time_s"] is None
    assert doc["reached_setpoint"] is False and doc["metrics"]["u_sign_changes_settled"] is None
    assert doc["metric_options"]["integration"] == "rectangle"
    assert main(["tune", "--model", str(world / "model.json"), "--n1-max", "3", "--duration", "0.5",
                 "--json"]) == 0
    doc = _strict_json(capsys.readouterr().out)
    assert any(row["settling_time_s"] is None for row in doc["top"])
    assert isinstance(doc["selected"]["pole_1"], list)  # complex as [re, im]


def test_broken_pipe_ends_quietly(world):
    # The reader is gone before the first write: BrokenPipeError on every write.
    proc = subprocess.Popen(
        [sys.executable, "-m", "pneusid", "tune", "--model", str(world / "model.json"), "--n1-max", "3",
         "--duration", "1", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 1
    assert err == "", err


def test_the_cli_the_load_cases_and_the_report_print_the_same_iae(world, tmp_path, capsys):
    """One run, one figure: simulate on the rig, the load-case table and the report's summary."""
    from pneusid.gains import read_gains
    from pneusid.loadcases import METRIC_OPTIONS, run_load_cases
    from pneusid.metrics import format_metric
    from pneusid.report import LOAD_CASES_STEM, save_table, summarise

    result = run_load_cases(read_gains(world / "gains.json"), loads_kg=[10.0], orientations=["vertical"],
                            single_duration_s=5.0, multi_duration_s=0.6)
    iae = float(result.table["iae_mm_s"].iloc[0])
    printed = format_metric("iae_mm_s", iae, options=METRIC_OPTIONS)
    assert printed.endswith(" mm·s (Ts·Σ|e|, rectangle rule)")

    argv = ["simulate", "--gains", str(world / "gains.json"), "--plant", "rig", "--load-kg", "10",
            "--orientation", "vertical", "--step", "100", "--duration", "5", "--seed", "0"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert re.search(rf"^  IAE +{re.escape(printed)}$", text, re.M), text
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["metrics"]["iae_mm_s"] == iae  # the very same number

    save_table(result.table, tmp_path, LOAD_CASES_STEM)
    assert f"IAE {printed}." in summarise(tmp_path).sentence()
