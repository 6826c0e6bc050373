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


def _rate(episodes: Sequence[dict[str, Any]], key: str) -> float | None:
    judged = [e for e in episodes if e.get(key) is not None]
    return sum(bool(e[key]) for e in judged) / len(judged) if judged else None


def _instruction_figures(episodes: Sequence[dict[str, Any]], suffix: str = "") -> dict[str, float]:
    out = {}
    for name, key in (("instruction_following_rate", "followed"), ("wrong_object_rate", "wrong_object"),
                      ("reached_instructed_rate", "reached_instructed")):
        rate = _rate(episodes, key)
        if rate is not None:
            out[name + suffix] = rate
    return out


def summarize(episodes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Success rate with its interval, collision rate, return, length and chunk latency; with
    instructions: following and wrong-object rates, overall, per phrasing set, per instruction
    family (the instructed choices, e.g. expert_side=left) and per ablation."""
    ablated = [e for e in episodes if e.get("ablation")]
    episodes = [e for e in episodes if not e.get("ablation")]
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
    modes = [e["failure_mode"] for e in episodes if not e["success"] and e.get("failure_mode")]
    if modes:  # why the failures failed, as shares of all episodes (with success_rate: sum 1)
        out["failure_modes"] = {m: modes.count(m) / n for m in sorted(set(modes), key=lambda m: -modes.count(m))}
    out.update(_instruction_figures(episodes))  # did what the instruction said (e.g. its side)
    for phrasing in ("seen", "heldout"):
        mine = [e for e in episodes if e.get("phrasing") == phrasing]
        if mine and len(mine) < n:
            out[f"success_rate_{phrasing}"] = _rate(mine, "success")
            out.update(_instruction_figures(mine, f"_{phrasing}"))
    held: dict[str, list[dict[str, Any]]] = {}
    for e in episodes:
        if e.get("family"):
            held.setdefault(e["family"], []).append(e)
    if held:  # each held-out phrasing family (env.heldout_families) on its own, in the order eval ran them
        out["heldout_families"] = {name: {"episodes": len(mine), "success_rate": _rate(mine, "success"),
                                          **_instruction_figures(mine)} for name, mine in held.items()}
    families: dict[str, list[dict[str, Any]]] = {}
    for e in episodes:
        if e.get("instructed"):
            families.setdefault(",".join(f"{k}={v}" for k, v in sorted(e["instructed"].items())), []).append(e)
    if families:
        out["per_instruction"] = {
            name: {"episodes": len(mine), "success_rate": _rate(mine, "success"), **_instruction_figures(mine),
                   **({"success_rate_heldout": _rate(held, "success")}
                      if (held := [e for e in mine if e.get("phrasing") == "heldout"]) else {})}
            for name, mine in sorted(families.items())}
    for kind in sorted({e["ablation"] for e in ablated}):
        mine = [e for e in ablated if e["ablation"] == kind]
        out[f"ablation_{kind}"] = {"episodes": len(mine), "success_rate": _rate(mine, "success"),
                                   **_instruction_figures(mine)}
    return out
