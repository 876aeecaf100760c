"""The bit-for-bit comparison the batch, runtime and C tests share."""

from __future__ import annotations

import numpy as np


def bits(a) -> np.ndarray:
    """The IEEE-754 bit patterns of `a` as int64: equal arrays of these are equal to the last bit
    (unlike ``==``, -0.0 differs from 0.0 and a NaN equals the same NaN)."""
    return np.asarray(a, dtype=np.float64).view(np.int64)
