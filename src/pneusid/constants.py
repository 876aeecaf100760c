"""Domain constants of the paper's rig, in one place (as python-control keeps its
defaults in ``control.config``).

Everything that is a fact of the rig or of its 8-bit PWM lives here and every
module imports it from here; a constant that is an *option* of one algorithm
(the λ grid, the observer poles) lives with that algorithm.
"""

from __future__ import annotations

__all__ = ["PWM_LIMIT", "DUTY_MAX", "ORIENTATIONS", "STROKE_MM", "TS_S"]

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
