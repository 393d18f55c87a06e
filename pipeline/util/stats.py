"""Small statistics helpers."""

from __future__ import annotations

import math


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95 % by default)."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def within(successes: int, n: int, half_width: float) -> bool:
    """Whether the 95 % Wilson interval of ``successes`` in ``n`` is at most ± ``half_width``."""
    low, high = wilson_interval(successes, n)
    return (high - low) / 2 <= half_width
