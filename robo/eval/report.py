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


def _pct(v: Any) -> str:
    if isinstance(v, str):
        return v
    return f"{v:.0%}" if isinstance(v, (int, float)) else "–"


# the report's metrics.json: per policy, the figures that compare runs
HEADLINE = ("success_rate", "instruction_following_rate")  # the 95% intervals are in report.md

# optional columns: (heading, the figure), shown when some policy has the figure
EXTRA = [
    ("follows instruction", lambda r: r.get("instruction_following_rate")),
    ("success, held-out phrasings", lambda r: r.get("success_rate_heldout")),
    ("wrong object", lambda r: r.get("wrong_object_rate")),
    ("reaches the named object", lambda r: r.get("reached_instructed_rate")),
    ("follows, instruction blanked", lambda r: r.get("ablation_blank", {}).get("instruction_following_rate")),
    ("follows a swapped instruction", lambda r: r.get("ablation_swap", {}).get("instruction_following_rate")),
]


def _modes(r: dict[str, Any]) -> str | None:
    modes = r.get("failure_modes")
    return ", ".join(f"{m} {v:.0%}" for m, v in modes.items()) if modes else None


ORACLE = "object poses (simulator oracle)"


def _inputs(r: dict[str, Any]) -> str | None:
    """What a policy read, in words; None for an evaluation from before eval recorded it."""
    seen = r.get("inputs")
    if not seen:
        return None
    keys = seen.get("observations", [])
    cams = [k.rsplit(".", 1)[-1] for k in keys if k.startswith("observation.images.")]
    words = (["state"] if "observation.state" in keys else []) + (
        [ORACLE] if "observation.environment_state" in keys else []) + (
        [f"camera{'s' if len(cams) > 1 else ''} {' + '.join(cams)}"] if cams else [])
    return ", ".join(words + ([seen["task"]] if seen.get("task") else []))


def _family_lines(rows: list[dict[str, Any]]) -> list[str]:
    """Success per held-out phrasing family beside the training phrasings' (wrong object in brackets)."""
    names = list(dict.fromkeys(name for r in rows for name in r.get("heldout_families", {})))
    if not names:
        return []

    def cell(m: dict[str, Any] | None) -> str:
        if not m:
            return " – |"
        wrong = m.get("wrong_object_rate")
        return f" {_pct(m['success_rate'])}" + (f" ({_pct(wrong)})" if wrong is not None else "") + " |"

    out = ["", "Success per held-out phrasing family, beside the training phrasings (wrong object in brackets):", "",
           "| policy | seen |" + "".join(f" {n} |" for n in names), "|---|---:|" + "---:|" * len(names)]
    for r in rows:
        seen = {"success_rate": r.get("success_rate_seen"), "wrong_object_rate": r.get("wrong_object_rate_seen")}
        out.append(f"| {r['policy']} |" + cell(seen if seen["success_rate"] is not None else None)
                   + "".join(cell(r.get("heldout_families", {}).get(n)) for n in names))
    return out


def markdown(rows: list[dict[str, Any]]) -> str:
    extra = [(h, f) for h, f in EXTRA if any(f(r) is not None for r in rows)]
    if any(_modes(r) for r in rows):
        extra.append(("failures", _modes))
    if any(_inputs(r) for r in rows):
        extra.append(("reads", _inputs))
    lines = [
        "| policy | success | 95% interval | collisions | mean length | latency / chunk (p50) |"
        + "".join(f" {h} |" for h, _ in extra),
        "|---|---:|---:|---:|---:|---:|" + "---:|" * len(extra),
    ]
    for r in rows:
        coll = f"{r['collision_rate']:.0%}" if r.get("collision_rate") is not None else "–"
        lines.append(
            f"| {r['policy']} | {r['success_rate']:.0%} | {r['success_ci_low']:.0%}–{r['success_ci_high']:.0%} "
            f"| {coll} | {r['mean_length']:.0f} | {r['latency_ms_p50']:.1f} ms |"
            + "".join(f" {_pct(f(r))} |" for _, f in extra)
        )
    if any(ORACLE in (_inputs(r) or "") for r in rows):
        lines += ["", f"{ORACLE}: observation.environment_state, each object's pose read from the simulator "
                  "(policy.environment_state=true); a real robot has no such sensor, so these rows are not what "
                  "the policy does from its cameras."]
    lines += _family_lines(rows)
    families = sorted({name for r in rows for name in r.get("per_instruction", {})})
    if families:  # success per instruction family (the instructed choices)
        lines += ["", "Success per instruction family (following rate in brackets):", "",
                  "| policy |" + "".join(f" {f} |" for f in families), "|---|" + "---:|" * len(families)]
        for r in rows:
            cells = []
            for f in families:
                m = r.get("per_instruction", {}).get(f)
                cells.append(f" {_pct(m['success_rate'])} ({_pct(m.get('instruction_following_rate'))}) |"
                             if m else " – |")
            lines.append(f"| {r['policy']} |" + "".join(cells))
    return "\n".join(lines) + "\n"


VIEW = "view"  # the report's folder of evaluation pages, beside report.md


def eval_pages(evaluations: Path, policies: list[str], folder: Path) -> list[str]:
    """`robo view`'s page of each policy's evaluation, as `folder/<policy>.html`. The pages link
    the rollouts in place (relative paths), so they are a few kB each. The folder is filled aside
    and swapped in: no page of a policy dropped from the list lingers."""
    import shutil

    from robo.view.evaluation import eval_page

    atomic.clean_siblings(folder, "tmp")
    tmp = atomic.sibling(folder, "tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        for policy in policies:
            atomic.write_text(tmp / f"{policy}.html", eval_page(evaluations / policy, folder))
        atomic.replace_dir(tmp, folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return list(policies)


def report(evaluations: str | Path, policies: list[str], out: str | Path, options: ReportConfig,
           run: dict[str, Any] | None = None) -> dict[str, Any]:
    """`robo report`: the eval metrics of `policies` (folders under `evaluations`) side by side in `out`;
    `run` (robo.provenance.record: commit, date, machine) goes to out/run.json."""
    root, out = Path(evaluations), Path(out)
    rows = []
    for policy in policies:
        path = root / str(policy) / "metrics.json"
        if not path.is_file():
            raise RoboError(f"{path} is missing: run `robo eval` for policy {policy} first")
        rows.append(_row(str(policy), json.loads(path.read_text())))
    out.mkdir(parents=True, exist_ok=True)
    episodes = rows[0]["episodes"] if rows else 0
    pages = eval_pages(root, [r["policy"] for r in rows], out / VIEW)
    links = " · ".join(f"[{p}]({VIEW}/{p}.html)" for p in pages)
    text = (f"# {options.title}\n\n{episodes} evaluation episodes per policy.\n\n" + markdown(rows)
            + f"\nEach policy's page (metrics, overlay, rollout videos; open it in a browser): {links}\n")
    atomic.write_text(out / "report.md", text)
    # the headline figures only (a few columns in `dvc metrics show`); every figure stays in
    # evaluations/<policy>/metrics.json
    atomic.write_json(out / "metrics.json", {r["policy"]: {k: r[k] for k in HEADLINE if k in r} for r in rows})
    # dvc plots: one record per policy, drawn as bars
    atomic.write_json(out / "success.json", [{"policy": r["policy"], "success_rate": r["success_rate"]} for r in rows])
    from robo.eval.plots import success_bars

    success_bars(out / "success.png", rows)
    if run is not None:
        atomic.write_json(out / "run.json", run)
    tracking.log_artifacts(out, "report")
    return {f"{r['policy']}.success_rate": r["success_rate"] for r in rows}
