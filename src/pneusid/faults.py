"""Sensor faults injected between a plant and a controller, for testing what the controller survives.

:class:`SensorFault` wraps any plant of the ``Plant`` shape (``reset``,
``step(u_pwm) -> Measurement``, ``ts_s``: the twin :class:`pneusid.rig.Rig`, the
linear model :class:`pneusid.simulate.LinearPlant`) and corrupts the position
reading during a window, as a failing encoder or its wiring would:

- ``"nan"``: the reading is NaN (an outage: no sample from the encoder);
- ``"stuck"``: the reading stays at the last value before the window (a frozen
  encoder, a stalled DAQ buffer);
- ``"offset"``: the reading is shifted by ``offset_mm`` (a slipped scale, a
  lost home reference).

The plant itself is untouched: the rod moves as the command drives it, and
the readings it would have given are kept (:attr:`SensorFault.true_position_mm`)
so a test can check where the rod really went.
"""

from __future__ import annotations

import dataclasses
import math

from pneusid import _validate as v

__all__ = ["FAULT_KINDS", "SensorFault"]

#: What :class:`SensorFault` can do to the position reading.
FAULT_KINDS = ("nan", "stuck", "offset")


class SensorFault:
    """A plant whose position reading is corrupted from `start_s` for `duration_s`.

    Parameters
    ----------
    plant : Plant
        ``reset(*, position_mm, load_kg, orientation) -> Measurement``,
        ``step(u_pwm) -> Measurement``, ``ts_s``.
    kind : {"nan", "stuck", "offset"}
        See the module docstring.
    start_s, duration_s : float
        The window of the fault, s after ``reset`` (readings with
        ``start_s <= time_s < start_s + duration_s`` are corrupted).
    offset_mm : float, keyword-only
        The shift of an ``"offset"`` fault (default 500 mm: far outside the stroke).

    Attributes
    ----------
    true_position_mm : list of float
        Every reading the plant gave since the last reset, uncorrupted.

    Examples
    --------
    >>> from pneusid.rig import Rig
    >>> plant = SensorFault(Rig(seed=0), "nan", start_s=0.05, duration_s=0.02)
    >>> plant.reset(position_mm=50.0).position_mm
    50.0
    >>> [plant.step(0.0).position_mm for _ in range(8)][3:7]
    [50.0, nan, nan, 50.0]
    """

    def __init__(self, plant, kind: str, *, start_s: float, duration_s: float, offset_mm: float = 500.0):
        self.plant = plant
        self.kind = v.choice(kind, "kind", FAULT_KINDS)
        self.start_s = v.real(start_s, "start_s", minimum=0.0)
        self.duration_s = v.positive(duration_s, "duration_s")
        self.offset_mm = v.real(offset_mm, "offset_mm")
        self.true_position_mm: list[float] = []
        self._held = math.nan

    @property
    def ts_s(self) -> float:
        """The plant's sample time, s."""
        return self.plant.ts_s

    @property
    def end_s(self) -> float:
        """When the fault clears, s after reset."""
        return self.start_s + self.duration_s

    def active(self, time_s: float) -> bool:
        """Whether the reading at `time_s` is corrupted (half a sample of rounding allowed)."""
        half = 0.5 * self.ts_s
        return self.start_s - half <= time_s < self.end_s - half

    def _read(self, m):
        self.true_position_mm.append(m.position_mm)
        if not self.active(m.time_s):
            self._held = m.position_mm
            return m
        if self.kind == "nan":
            y = math.nan
        elif self.kind == "stuck":
            y = self._held
        else:
            y = m.position_mm + self.offset_mm
        return dataclasses.replace(m, position_mm=y)

    def reset(self, **kwargs):
        """Reset the plant (its own keywords) and return the first reading, corrupted if due."""
        self.true_position_mm = []
        self._held = math.nan
        return self._read(self.plant.reset(**kwargs))

    def step(self, u_pwm: float):
        """Apply `u_pwm` for one sample and return the reading at its end, corrupted if due."""
        return self._read(self.plant.step(u_pwm))

    def __getattr__(self, name):
        # the rest of the plant's interface (force_n, state, ...) is the plant's own
        if name == "plant":
            raise AttributeError(name)
        return getattr(self.plant, name)
