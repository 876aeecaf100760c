"""The shipped raw logs of ``data/experiments/``, and how they are made.

Open-loop runs of the simulated rig, with fixed seeds, so that the whole
workbench (identification notebook, tuning, load cases) has data to start
from. :data:`SHIPPED_RUNS` are the logs of the current twin -- simulator
``pneusid.rig/2`` with the parameters calibrated to the paper's Tables 2–4
(:data:`pneusid.rig.PAPER_TWIN_FILE`) -- which the notebooks use:

==========================================  ==============  =====  ============
file                                        kind            load   orientation
==========================================  ==============  =====  ============
``identification_0kg_horizontal_rig2.csv``  identification  0 kg   horizontal
``validation_0kg_horizontal_rig2.csv``      validation      0 kg   horizontal
``identification_10kg_vertical_rig2.csv``   identification  10 kg  vertical
``validation_10kg_vertical_rig2.csv``       validation      10 kg  vertical
==========================================  ==============  =====  ============

:data:`LEGACY_RUNS` are the four logs of simulator ``pneusid.rig/1`` (the
twin tuned to move like eq. (1), ``RigParameters()``) under the same names
without ``_rig2``. They stay in ``data/experiments`` as they were written
(raw logs are append-only) and their manifest entries keep their version;
version 2 with ``payload_friction_n_per_n = 0`` is version 1, so
``regenerate(..., runs=LEGACY_RUNS)`` still reproduces their data bit for
bit (its manifest entries then say ``pneusid.rig/2``).

Each excitation is the paper's continuous-step signal
(:func:`pneusid.excitation.continuous_step`, fig. 3), planned the way an
operator would on a real rig: first two pilot strokes measure the rod's speed
at +255 and -255 (:func:`measure_speeds`), which set the predictor speeds and
the positive/negative run-length ratio; then the signal is planned in 10 s
blocks, each from the position the encoder reports at its start (and first
moving toward mid-stroke), so the rod stays off the end stops although the
open-loop plan is never exact.
:func:`regenerate` rebuilds the files bit for bit
(``python -m pneusid.rig regenerate --out DIR`` or ``pneusid rig regenerate``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pneusid.constants import PWM_LIMIT
from pneusid.errors import RigParameterError
from pneusid.excitation import continuous_step
from pneusid.logs import write_log
from pneusid.rig.parameters import RigParameters
from pneusid.rig.rigfile import paper_twin
from pneusid.rig.simulator import Rig

__all__ = [
    "ShippedRun",
    "SHIPPED_RUNS",
    "LEGACY_RUNS",
    "TWINS",
    "SHIPPED_VALVE_MODE",
    "measure_speeds",
    "planned_excitation",
    "simulate_shipped",
    "regenerate",
]

#: The shipped logs use the switching valves (closest to the real rig).
SHIPPED_VALVE_MODE = "switching"
_START_MM = 100.0
_BLOCK_SAMPLES = 1000


@dataclass(frozen=True)
class ShippedRun:
    """Recipe of one shipped log.

    Attributes
    ----------
    run_id : str
        Manifest id; the file is ``f"{run_id}.csv"``.
    kind : {"identification", "validation"}
    load_kg : float
    orientation : {"horizontal", "vertical"}
    n_samples : int
        Length at Ts = 0.01 s.
    seed : int
        Seeds both the excitation's run lengths and the sensor noise.
    twin : {"eq1", "paper-twin"}
        Which parameters (:data:`TWINS`): ``RigParameters()`` or the shipped
        twin calibrated to the paper's tables.
    """

    run_id: str
    kind: str
    load_kg: float
    orientation: str
    n_samples: int
    seed: int
    twin: str = "paper-twin"

    def parameters(self) -> RigParameters:
        """The rig parameters this run is simulated with."""
        return TWINS[self.twin]()


def _paper_twin() -> RigParameters:
    return paper_twin()


#: The parameter sets of the shipped runs, by name.
TWINS = {"eq1": RigParameters, "paper-twin": _paper_twin}

#: The logs of the current twin (simulator pneusid.rig/2, calibrated to Tables 2–4).
SHIPPED_RUNS: tuple[ShippedRun, ...] = (
    ShippedRun("identification_0kg_horizontal_rig2", "identification", 0.0, "horizontal", 7000, 111),
    ShippedRun("validation_0kg_horizontal_rig2", "validation", 0.0, "horizontal", 3000, 112),
    ShippedRun("identification_10kg_vertical_rig2", "identification", 10.0, "vertical", 7000, 121),
    ShippedRun("validation_10kg_vertical_rig2", "validation", 10.0, "vertical", 3000, 122),
)

#: The logs of simulator pneusid.rig/1 (``RigParameters()``), kept as shipped.
LEGACY_RUNS: tuple[ShippedRun, ...] = (
    ShippedRun("identification_0kg_horizontal", "identification", 0.0, "horizontal", 7000, 11, "eq1"),
    ShippedRun("validation_0kg_horizontal", "validation", 0.0, "horizontal", 3000, 12, "eq1"),
    ShippedRun("identification_10kg_vertical", "identification", 10.0, "vertical", 7000, 21, "eq1"),
    ShippedRun("validation_10kg_vertical", "validation", 10.0, "vertical", 3000, 22, "eq1"),
)


def measure_speeds(
    rig: Rig,
    *,
    load_kg: float = 0.0,
    orientation: str = "horizontal",
    run_samples: int = 40,
    hold_samples: int = 20,
) -> tuple[float, float]:
    """Pilot strokes: the rod's mean speed for a +255 and a -255 run.

    From rest at mid-stroke (100 mm), the valve is opened fully for `run_samples`, then
    shut for `hold_samples` (the rod coasts); speed = displacement / run time.
    This is what the continuous-step design needs (coasting included).

    Parameters
    ----------
    rig : Rig
        The rig (it is reset; its state afterwards is unspecified).
    load_kg, orientation : keyword-only
        Load case, as in :meth:`Rig.reset`.
    run_samples, hold_samples : int, keyword-only
        Length of the open and of the shut phase, samples.

    Returns
    -------
    (float, float)
        Extension and retraction speed, mm/s (both > 0).

    Examples
    --------
    >>> v_ext, v_ret = measure_speeds(Rig())
    >>> 120 < v_ext < v_ret < 1.5 * v_ext
    True
    """
    speeds = []
    for u in (PWM_LIMIT, -PWM_LIMIT):
        first = rig.reset(position_mm=_START_MM, load_kg=load_kg, orientation=orientation)
        for _ in range(run_samples):
            rig.step(u)
        for _ in range(hold_samples):
            last = rig.step(0.0)
        speeds.append(abs(last.position_mm - first.position_mm) / (run_samples * rig.ts_s))
    if min(speeds) <= 0.0:
        raise RigParameterError(
            f"the rig does not move under full valve opening (speeds {speeds} mm/s) with "
            f"load_kg={load_kg!r}, orientation={orientation!r}"
        )
    return speeds[0], speeds[1]


def planned_excitation(
    rig: Rig,
    n_samples: int,
    *,
    seed: int,
    load_kg: float = 0.0,
    orientation: str = "horizontal",
    block_samples: int = _BLOCK_SAMPLES,
) -> np.ndarray:
    """A continuous-step signal planned on the rig, block by block.

    Parameters
    ----------
    rig : Rig
        The rig to plan on (it is reset and driven).
    n_samples : int
        Length of the signal.
    seed : int, keyword-only
        Block i uses ``continuous_step(..., seed=1000 * seed + i)``.
    load_kg, orientation : keyword-only
        Load case.
    block_samples : int, keyword-only
        Re-planning interval (default 10 s).

    Returns
    -------
    numpy.ndarray, shape (n_samples,)
        Levels +255 / 0 / -255.
    """
    v_ext, v_ret = measure_speeds(rig, load_kg=load_kg, orientation=orientation)
    position = rig.reset(position_mm=_START_MM, load_kg=load_kg,
                         orientation=orientation).position_mm
    blocks = []
    done, i = 0, 0
    while done < n_samples:
        n = min(block_samples, n_samples - done)
        margin = 20.0
        start = min(max(position, margin), rig.params.stroke_mm - margin)
        design = continuous_step(
            n, ts_s=rig.ts_s, ratio=v_ret / v_ext, start_mm=start,
            stroke_mm=(0.0, rig.params.stroke_mm), margin_mm=margin,
            max_speed_mm_s=(v_ext, v_ret), seed=1000 * seed + i,
            first_level=1 if start <= rig.params.stroke_mm / 2 else -1,
        )
        for u in design.u_pwm:
            position = rig.step(float(u)).position_mm
        blocks.append(np.asarray(design.u_pwm, dtype=np.float64))
        done += n
        i += 1
    return np.concatenate(blocks)


def simulate_shipped(run: ShippedRun, *, params: RigParameters | None = None):
    """Simulate one shipped run; returns the :class:`pneusid.logs.RunLog` (not written).

    Parameters
    ----------
    run : ShippedRun
    params : RigParameters, keyword-only, optional
        Default: the run's own (:meth:`ShippedRun.parameters`).

    Returns
    -------
    pneusid.logs.RunLog
    """
    if params is None:
        params = run.parameters()
    planner = Rig(params, valve_mode=SHIPPED_VALVE_MODE, seed=run.seed)
    u = planned_excitation(planner, run.n_samples, seed=run.seed, load_kg=run.load_kg,
                           orientation=run.orientation)
    rig = Rig(params, valve_mode=SHIPPED_VALVE_MODE, seed=run.seed)
    return rig.run(
        u, kind=run.kind, run_id=run.run_id, position_mm=_START_MM, load_kg=run.load_kg,
        orientation=run.orientation,
        description=(
            f"continuous-step excitation planned on the rig in {_BLOCK_SAMPLES}-sample blocks "
            f"(pneusid.rig.experiments, seed {run.seed}); starts at rest at {_START_MM:g} mm"
            + ("; twin calibrated to the paper's Tables 2-4 (pneusid.rig.PAPER_TWIN_FILE)"
               if run.twin == "paper-twin" else "")
        ),
    )


def regenerate(out_dir: str | os.PathLike, *, runs: tuple[ShippedRun, ...] = SHIPPED_RUNS) -> list[Path]:
    """Write the shipped logs (and their manifest entries) into `out_dir`.

    Parameters
    ----------
    out_dir : path-like
        Target directory (created if missing). Existing logs are never
        overwritten: :func:`pneusid.logs.write_log` raises FileExistsError.
    runs : tuple of ShippedRun, keyword-only
        Which runs (default the four of :data:`SHIPPED_RUNS`; :data:`LEGACY_RUNS`
        rebuilds the version-1 logs' data, labelled with this simulator version).

    Returns
    -------
    list of pathlib.Path
        The written CSV files.

    Raises
    ------
    FileExistsError
        A log of that name exists in `out_dir`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    clash = [r.run_id for r in runs if (out / f"{r.run_id}.csv").exists()]
    if clash:
        raise FileExistsError(
            f"{out}: refusing to overwrite shipped raw logs {clash}; regenerate into an empty "
            f"directory and compare"
        )
    written = []
    for run in runs:
        log = simulate_shipped(run)
        written.append(write_log(out / log.entry.file, log.data, log.entry))
    return written
