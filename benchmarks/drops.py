"""Where pick_place's policies let the cube go: by how it was held and by the step in the chunk.

    .venv/bin/python benchmarks/drops.py runs/seeds/eval/diffusion_s0 [more eval folders ...]

Each folder is a `robo eval` output of pick_place (or pick_place_multi): episodes.jsonl carries
each episode's held_width (median finger opening while the lifted cube was held, m each side) and
released_at (the step the cube first left the fingers after the lift); metrics.json the
n_action_steps the rollouts ran. Prints success and drops by held width (an exact grasp holds the
cube at half its edge; across its diagonal, wider), and, for dropped episodes, how many steps
after the last chunk boundary the cube was let go: a new chunk that opens the gripper in mid-air
lets go within the first few steps.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

WIDTHS = [(0.0, 0.017, "< 17 mm"), (0.017, 0.019, "17–19 mm"), (0.019, 1.0, "≥ 19 mm")]
AFTER = [(0, 12, "0–11"), (12, 10_000, "12 or more")]  # the gripper takes some steps to open


def load(folder: Path) -> list[dict]:
    """The episodes of one eval folder (ablations left out), each with the chunk it ran."""
    inference = json.loads((folder / "metrics.json").read_text()).get("inference", {})
    chunk = inference.get("n_action_steps")
    rows = []
    for line in (folder / "episodes.jsonl").read_text().splitlines():
        episode = json.loads(line)
        if episode.get("ablation"):
            continue
        if "held_width" not in episode:
            raise SystemExit(f"{folder / 'episodes.jsonl'}: no held_width (an eval from before it was recorded, "
                             "or not pick_place): re-run robo eval")
        rows.append({**episode, "chunk": chunk})
    return rows


def tables(rows: list[dict]) -> str:
    out = ["| held width | episodes | success | dropped |", "|---|---:|---:|---:|"]
    for lo, hi, name in WIDTHS:
        mine = [r for r in rows if r["held_width"] is not None and lo <= r["held_width"] < hi]
        if mine:
            ok = sum(bool(r["success"]) for r in mine)
            dropped = sum(r["failure_mode"] == "dropped" for r in mine)
            out.append(f"| {name} | {len(mine)} | {100 * ok / len(mine):.0f}% | {100 * dropped / len(mine):.0f}% |")
    never = sum(r["held_width"] is None for r in rows)
    out.append(f"\n{never} of {len(rows)} episodes never lifted the cube.\n")
    dropped = [r for r in rows if r["failure_mode"] == "dropped" and r["released_at"] is not None and r["chunk"]]
    out += ["| steps after a chunk boundary | dropped episodes |", "|---|---:|"]
    for lo, hi, name in AFTER:
        n = sum(lo <= (r["released_at"] - 1) % r["chunk"] < hi for r in dropped)  # step k ran action k - 1
        even = sum(len(range(lo, min(hi, r["chunk"]))) / r["chunk"] for r in dropped)  # if drops ignored chunks
        out.append(f"| {name} | {n} (at random: {even:.1f}) |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("evals", nargs="+", type=Path, help="robo eval output folders of pick_place")
    args = ap.parse_args()
    print(tables([r for folder in args.evals for r in load(folder)]))


if __name__ == "__main__":
    main()
