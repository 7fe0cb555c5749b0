"""Figures over launches: summaries, ratios, and whether a figure moved
between two reports by more than its own launch-to-launch spread."""

import math


def median(values):
    v = sorted(values)
    if not v:
        raise ValueError("median of no values")
    n = len(v)
    return v[n // 2] if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2


def summary(values):
    """min / median / max of one side's launches; None when it has none."""
    v = [x for x in values if x is not None and not math.isnan(x)]
    if not v:
        return None
    return {"min": min(v), "median": median(v), "max": max(v), "launches": len(v)}


def spread(values):
    s = summary(values)
    return 0.0 if s is None else s["max"] - s["min"]


def ratio(ours, peer):
    """ours / peer of the medians, or None when either side has no figure."""
    a, b = summary(ours), summary(peer)
    if a is None or b is None or b["median"] == 0:
        return None
    return a["median"] / b["median"]


def moved(old_values, new_values):
    """How a figure changed between two reports: None when either has no
    figure, else (new median / old median, moved?) where moved means the
    medians differ by more than the larger of the two launch-to-launch
    spreads (a figure measured once has no spread: any change moves it)."""
    a, b = summary(old_values), summary(new_values)
    if a is None or b is None:
        return None
    change = b["median"] / a["median"] if a["median"] != 0 else math.inf
    tolerance = max(spread(old_values), spread(new_values))
    return change, abs(b["median"] - a["median"]) > tolerance
