"""Rates over episodes with their uncertainty (docs/metrics.md, "Rates").

* :func:`wilson_interval`: the Wilson score interval of one rate (Wilson 1927), which
  keeps its coverage near 0 and 1 and at small n, where the Wald interval collapses to a
  point (Agresti & Coull 1998);
* :func:`paired_difference`: the difference of two variants' rates on the same seeds,
  with Newcombe's interval for paired proportions (Newcombe 1998, method 10), built from
  the two Wilson intervals and the pairs' correlation, so it is never wider than [-1, 1]
  and stays informative when both variants succeed on almost every seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval (low, high) of a rate of ``successes`` in ``n`` trials;
    ``z`` is the normal quantile (1.96: 95 %). Raises ValueError for n < 1 or successes
    outside [0, n]."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"expected 0 <= successes <= n and n >= 1, got {successes}/{n}")
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # At 0/n and n/n the bound is exactly 0 or 1; rounding must not move it past.
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def paired_difference(a: Sequence[bool], b: Sequence[bool],
                      z: float = 1.96) -> tuple[float, float, float]:
    """(difference, low, high): rate of ``a`` minus rate of ``b``, pair i being the same
    seed run with both variants, and Newcombe's interval (1998, method 10) at quantile
    ``z``. Raises ValueError for empty or unequal sequences."""
    if len(a) != len(b) or not a:
        raise ValueError(f"expected two equally long, non-empty sequences, got {len(a)} "
                         f"and {len(b)}")
    n = len(a)
    both = sum(1 for x, y in zip(a, b, strict=True) if x and y)
    only_a = sum(1 for x, y in zip(a, b, strict=True) if x and not y)
    only_b = sum(1 for x, y in zip(a, b, strict=True) if y and not x)
    neither = n - both - only_a - only_b
    pa, pb = (both + only_a) / n, (both + only_b) / n
    la, ua = wilson_interval(both + only_a, n, z)
    lb, ub = wilson_interval(both + only_b, n, z)
    # The phi coefficient of the 2x2 table, its numerator shrunk by n/2 towards 0 when
    # positive (Newcombe's correction); 0 when a margin is empty.
    margins = (both + only_a) * (only_b + neither) * (both + only_b) * (only_a + neither)
    cross = both * neither - only_a * only_b
    cross = max(cross - n / 2, 0.0) if cross > 0 else cross
    phi = cross / math.sqrt(margins) if margins else 0.0
    d = pa - pb
    low = d - math.sqrt(max((pa - la) ** 2 - 2 * phi * (pa - la) * (ub - pb)
                            + (ub - pb) ** 2, 0.0))
    high = d + math.sqrt(max((ua - pa) ** 2 - 2 * phi * (ua - pa) * (pb - lb)
                             + (pb - lb) ** 2, 0.0))
    return d, max(low, -1.0), min(high, 1.0)
