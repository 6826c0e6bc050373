"""The comparison report: one row per evaluated policy."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from robo import atomic, tracking
from robo.errors import RoboError
from robo.eval.config import ReportConfig


def _row(policy: str, m: dict[str, Any]) -> dict[str, Any]:
    return {"policy": policy, **{k: v for k, v in m.items() if k != "policy"}}


def markdown(rows: list[dict[str, Any]]) -> str:
    follows = any("instruction_following_rate" in r for r in rows)
    lines = [
        "| policy | success | 95% interval | collisions | mean length | latency / chunk (p50) |"
        + (" follows instruction |" if follows else ""),
        "|---|---:|---:|---:|---:|---:|" + ("---:|" if follows else ""),
    ]
    for r in rows:
        coll = f"{r['collision_rate']:.0%}" if r.get("collision_rate") is not None else "–"
        rate = r.get("instruction_following_rate")
        lines.append(
            f"| {r['policy']} | {r['success_rate']:.0%} | {r['success_ci_low']:.0%}–{r['success_ci_high']:.0%} "
            f"| {coll} | {r['mean_length']:.0f} | {r['latency_ms_p50']:.1f} ms |"
            + ((f" {rate:.0%} |" if rate is not None else " – |") if follows else "")
        )
    return "\n".join(lines) + "\n"


def report(evaluations: str | Path, policies: list[str], out: str | Path, options: ReportConfig) -> dict[str, Any]:
    """`robo report`: the eval metrics of `policies` (folders under `evaluations`) side by side in `out`."""
    root, out = Path(evaluations), Path(out)
    rows = []
    for policy in policies:
        path = root / str(policy) / "metrics.json"
        if not path.is_file():
            raise RoboError(f"{path} is missing: run `robo eval` for policy {policy} first")
        rows.append(_row(str(policy), json.loads(path.read_text())))
    out.mkdir(parents=True, exist_ok=True)
    episodes = rows[0]["episodes"] if rows else 0
    text = f"# {options.title}\n\n{episodes} evaluation episodes per policy.\n\n" + markdown(rows)
    atomic.write_text(out / "report.md", text)
    atomic.write_json(out / "metrics.json", {r["policy"]: {k: v for k, v in r.items() if k != "policy"} for r in rows})
    # dvc plots: one record per policy, drawn as bars
    atomic.write_json(out / "success.json", [{"policy": r["policy"], "success_rate": r["success_rate"]} for r in rows])
    from robo.eval.plots import success_bars

    success_bars(out / "success.png", rows)
    tracking.log_artifacts(out, "report")
    return {f"{r['policy']}.success_rate": r["success_rate"] for r in rows}
