"""Summary statistics of evaluation episodes."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion (sane at 0 and n successes)."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # rounding can put a bound a hair past p at 0 or n successes; the interval always holds p
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def summarize(episodes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Success rate with its interval, collision rate, return, length and chunk latency."""
    n = len(episodes)
    wins = sum(bool(e["success"]) for e in episodes)
    low, high = wilson_interval(wins, n)
    latencies = sorted(x for e in episodes for x in e["chunk_latency_ms"])

    def pct(q: float) -> float:
        return latencies[min(len(latencies) - 1, int(q * len(latencies)))] if latencies else float("nan")

    out: dict[str, Any] = {
        "episodes": n,
        "success_rate": wins / n if n else 0.0,
        "success_ci_low": low,
        "success_ci_high": high,
        "mean_return": sum(e["return"] for e in episodes) / n if n else 0.0,
        "mean_length": sum(e["length"] for e in episodes) / n if n else 0.0,
        "latency_ms_p50": pct(0.5),
        "latency_ms_p95": pct(0.95),
    }
    if any(e.get("collision") is not None for e in episodes):
        out["collision_rate"] = sum(bool(e.get("collision")) for e in episodes) / n
    judged = [e for e in episodes if e.get("followed") is not None]
    if judged:  # the share of episodes that did what the instruction said (e.g. its side)
        out["instruction_following_rate"] = sum(e["followed"] for e in judged) / len(judged)
    for phrasing in ("seen", "heldout"):
        mine = [e for e in episodes if e.get("phrasing") == phrasing]
        if mine and len(mine) < n:
            out[f"success_rate_{phrasing}"] = sum(bool(e["success"]) for e in mine) / len(mine)
            judged = [e for e in mine if e.get("followed") is not None]
            if judged:
                out[f"instruction_following_rate_{phrasing}"] = sum(e["followed"] for e in judged) / len(judged)
    return out
