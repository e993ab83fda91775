"""argparse types shared by every ``warpcam`` command: finite floats and bounded integers, refused with a message."""

from __future__ import annotations

import argparse
import math

#: Largest magnitude a float option takes: no physical parameter here comes near it, and the kernels work in
#: float32 (max 3.4e38), where sums and margins of larger values overflow.
FLOAT_OPTION_LIMIT = 1e30


def finite_float(text: str) -> float:
    """argparse type: a finite float (no nan, inf or overflow such as 1e400), |x| < 1e30."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    if abs(v) >= FLOAT_OPTION_LIMIT:
        raise argparse.ArgumentTypeError(f"{text!r} is out of range (|x| < {FLOAT_OPTION_LIMIT:g}; the kernels "
                                         "compute in float32)")
    return v


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0 (a σ, a gain, a saturation level, a time limit)."""
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return v


def integer(text: str, low: int | None = None) -> int:
    """argparse type: an integer (not ``2.0``), at least ``low`` when given."""
    try:
        v = int(text.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if low is not None and v < low:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least {low}")
    return v


def positive_int(text: str) -> int:
    """argparse type: an integer ≥ 1 (image sizes, grid sizes)."""
    return integer(text, 1)


def count(text: str) -> int:
    """argparse type: an integer ≥ 0."""
    return integer(text, 0)
