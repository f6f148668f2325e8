"""Argument checks shared by the functions and the estimator: one message for each mistake."""
from __future__ import annotations

from numbers import Integral

import numpy as np


def count(name: str, value, minimum: int) -> int:
    """`value` as an int ≥ `minimum`; TypeError for a non-integer (bools included)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {value}")
    return int(value)
