"""Paired comparison of evals on the same episodes: episodes gained and lost, exact McNemar p.

    .venv/bin/python benchmarks/paired.py BEFORE AFTER [BEFORE AFTER ...]

Each argument is an eval folder (`paths.evaluation`, with its episodes.jsonl). The folders of a pair
must have run the same eval seeds (the same `eval.seed` and episode count), so each episode is
paired with itself; ablation episodes are left out. Prints one line per pair and, with several
pairs, the pooled counts (e.g. the three training seeds of one policy).
"""

from __future__ import annotations

import json
import sys
from math import comb
from pathlib import Path


def mcnemar_exact(gained: int, lost: int) -> float:
    """Two-sided exact McNemar p: the discordant pairs as a fair coin's binomial."""
    n = gained + lost
    if n == 0:
        return 1.0
    tail = sum(comb(n, i) for i in range(min(gained, lost) + 1))
    return min(1.0, 2 * tail / 2**n)


def outcomes(folder: Path) -> dict[int, bool]:
    path = Path(folder) / "episodes.jsonl"
    if not path.is_file():
        raise SystemExit(f"error: {path} not found: give eval folders (paths.evaluation of robo eval)")
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return {r["seed"]: bool(r["success"]) for r in rows if r.get("ablation") is None}


def compare(before: dict[int, bool], after: dict[int, bool], where: str) -> tuple[int, int]:
    if set(before) != set(after):
        raise SystemExit(f"error: {where}: the two evals ran different episode seeds; pair evals of the "
                         "same eval.seed and eval.episodes")
    gained = sum(after[s] and not before[s] for s in before)
    lost = sum(before[s] and not after[s] for s in before)
    return gained, lost


def main(argv: list[str]) -> None:
    if not argv or len(argv) % 2:
        raise SystemExit("usage: paired.py BEFORE AFTER [BEFORE AFTER ...] (eval folders, in pairs)")
    total = [0, 0]
    for a, b in zip(argv[0::2], argv[1::2], strict=True):
        before, after = outcomes(Path(a)), outcomes(Path(b))
        gained, lost = compare(before, after, f"{a} against {b}")
        total[0] += gained
        total[1] += lost
        print(f"{a} -> {b}: {sum(before.values())}/{len(before)} -> {sum(after.values())}/{len(after)}, "
              f"gained {gained}, lost {lost}, p = {mcnemar_exact(gained, lost):.2g}")
    if len(argv) > 2:
        print(f"pooled: gained {total[0]}, lost {total[1]}, p = {mcnemar_exact(*total):.2g}")


if __name__ == "__main__":
    main(sys.argv[1:])
