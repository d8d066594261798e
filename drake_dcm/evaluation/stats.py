"""Summary statistics of a sample (solve times, distances): one function for every
command and summary that reports them.
"""
from __future__ import annotations

import numpy as np

UNITS = {"s": 1.0, "ms": 1e3, "us": 1e6, "m": 1.0, "mm": 1e3, "cm": 1e2}


def summary_stats(sample, unit: str = "", *, empty: float = 0.0) -> dict[str, float]:
    """``{"median", "p95", "p99", "max"}`` of ``sample`` (SI: seconds or metres) in
    ``unit`` (a key of :data:`UNITS`; "" keeps the sample's own unit).

    The median is ``np.median`` (the mean of the two middle values), the percentiles
    ``np.percentile``'s linear interpolation. An empty sample reports ``empty`` for
    every statistic (0.0, or NaN where "no sample" must not read as a value)."""
    if unit and unit not in UNITS:
        raise ValueError(f"unit: one of {', '.join(UNITS)}, got {unit!r}")
    x = np.asarray(sample, dtype=float).ravel()
    if unit:
        x = UNITS[unit] * x
    if not len(x):
        return dict(median=float(empty), p95=float(empty), p99=float(empty), max=float(empty))
    return dict(median=float(np.median(x)), p95=float(np.percentile(x, 95)),
                p99=float(np.percentile(x, 99)), max=float(np.max(x)))
