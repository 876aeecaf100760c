"""Domain constants of the paper's rig, in one place (as python-control keeps its
defaults in ``control.config``).

Everything that is a fact of the rig or of its 8-bit PWM lives here and every
module imports it from here; a constant that is an *option* of one algorithm
(the λ grid, the observer poles) lives with that algorithm. The names of the raw-log
format (its columns, the manifest's file name and format) live here too, as the facts
both the log reader (:mod:`pneusid.logs`) and the file guard (:mod:`pneusid._files`,
which refuses to write over a raw log) know a raw log by.
"""

from __future__ import annotations

__all__ = [
    "PWM_LIMIT",
    "DUTY_MAX",
    "ORIENTATIONS",
    "STROKE_MM",
    "TS_S",
    "REQUIRED_COLUMNS",
    "CLOSED_LOOP_COLUMNS",
    "MEASURED_COLUMNS",
    "OPTIONAL_MEASURED_COLUMNS",
    "MANIFEST_NAME",
    "MANIFEST_FORMAT",
    "MANIFEST_VERSION",
]

#: The command range of the 8-bit PWM, ±255 counts (Osman et al. 2015, sec. 3
#: and the appendix comparator): +255 holds the inlet valve fully open, -255
#: the outlet valve.
PWM_LIMIT = 255.0

#: Largest valve duty of the 8-bit PWM (duties 0..255).
DUTY_MAX = 255

#: The two mountings of the paper's load tests (sec. 5.2, figs. 8a/8b).
ORIENTATIONS = ("horizontal", "vertical")

#: Stroke of the paper's cylinder, mm (sec. 2): end stops at 0 and 200 mm.
STROKE_MM = 200.0

#: The paper's sample time, s (sec. 3).
TS_S = 0.01

#: The columns every raw log holds, units in their names (the log format of
#: :mod:`pneusid.logs`).
REQUIRED_COLUMNS: tuple[str, ...] = (
    "time_s",
    "u_pwm",
    "valve_a_duty",
    "valve_b_duty",
    "position_mm",
    "p1_mpa",
)

#: A closed-loop run's columns: the raw-log columns and its set-point.
CLOSED_LOOP_COLUMNS: tuple[str, ...] = REQUIRED_COLUMNS + ("setpoint_mm",)

#: The columns a *measured* log (manifest provenance "measured") must hold: what
#: every rig records -- the time, the command it sent and the position it read
#: (closed-loop runs add ``setpoint_mm``). A rig without a pressure sensor has no
#: ``p1_mpa``, and one that logs the command only no valve duties (they follow from
#: ``u_pwm`` by the comparator); simulated logs keep the full :data:`REQUIRED_COLUMNS`.
MEASURED_COLUMNS: tuple[str, ...] = ("time_s", "u_pwm", "position_mm")

#: The raw-log columns a measured log may leave out (checked like the others when present).
OPTIONAL_MEASURED_COLUMNS: tuple[str, ...] = tuple(c for c in REQUIRED_COLUMNS if c not in MEASURED_COLUMNS)

#: The file beside raw logs that names each run; a folder holding one is a data folder.
MANIFEST_NAME = "manifest.json"

#: The ``format`` and ``version`` fields of that manifest.
MANIFEST_FORMAT = "pneusid-manifest"
MANIFEST_VERSION = 1
