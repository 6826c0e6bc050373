"""The evaluation page: the metrics, the overlay picture, and each rollout video with its episode."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from robo.errors import RoboError
from robo.view.html import Markup, badge, esc, fmt, href, page, pct, table

ROLLOUT = re.compile(r"episode_(\d+)_seed(-?\d+)\.mp4$")  # robo eval's names: rollouts/episode_000_seed1000.mp4
EPISODE_FIELDS = ("seed", "ablation", "phrasing", "instruction", "success", "failure_mode", "length", "followed")


def read_episodes(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    out = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise RoboError(f"{path}:{n}: not a JSON line ({e})") from None
    return out


def _is_rate(key: str) -> bool:
    return "rate" in key or key.startswith("success_ci")


def _outcome(record: dict[str, Any] | None) -> str:
    if record is None:
        return badge("no episode record", "skip")
    return badge("success", "ok") if record.get("success") else badge(f"failure: {record.get('failure_mode') or '?'}",
                                                                      "bad")


def headline(m: dict[str, Any]) -> str:
    if "success_rate" not in m:
        return ""
    ci = (f" (95% interval {pct(m.get('success_ci_low'))}–{pct(m.get('success_ci_high'))})"
          if "success_ci_low" in m else "")
    return (f"<p style='font-size:1.2em'>success <b>{pct(m['success_rate'])}</b>{ci} over "
            f"{m.get('episodes', '?')} episodes</p>")


def figures(m: dict[str, Any]) -> str:
    """Every scalar figure of metrics.json."""
    scalars = [(k, pct(v) if _is_rate(k) else fmt(v)) for k, v in m.items()
               if k != "policy" and not isinstance(v, (dict, list))]
    return table(["figure", "value"], scalars, numeric=(1,))


def breakdowns(m: dict[str, Any]) -> str:
    """Failure modes, instruction families and ablations."""
    out = []
    modes = m.get("failure_modes") or {}
    if modes:
        out.append("<h2>Failure modes</h2>" + table(["mode", "share of episodes"],
                                                     [(k, pct(v)) for k, v in modes.items()], numeric=(1,)))
    families = m.get("per_instruction") or {}
    if families:
        cols = sorted({k for f in families.values() for k in f})
        rows = [(name, *[pct(f.get(c)) if _is_rate(c) else fmt(f.get(c)) for c in cols])
                for name, f in families.items()]
        header = ["family", *(c.replace("_", " ") for c in cols)]  # spaces: long headings wrap
        out.append("<h2>Per instruction family</h2>" + table(header, rows, numeric=tuple(range(1, len(cols) + 1))))
    held = m.get("heldout_families") or {}
    if held:
        cols = sorted({k for f in held.values() for k in f})
        rows = [(name, *[pct(f.get(c)) if _is_rate(c) else fmt(f.get(c)) for c in cols]) for name, f in held.items()]
        out.append("<h2>Per held-out phrasing family</h2>" + table(
            ["family", *(c.replace("_", " ") for c in cols)], rows, numeric=tuple(range(1, len(cols) + 1))))
    for key in sorted(k for k in m if k.startswith("ablation_") and isinstance(m[k], dict)):
        out.append(f"<h2>{esc(key)}</h2>" + table(["figure", "value"], [(k, pct(v) if _is_rate(k) else fmt(v))
                                                                       for k, v in m[key].items()], numeric=(1,)))
    return "\n".join(out)


def rollouts(folder: Path, records: list[dict[str, Any]]) -> list[tuple[Path, dict[str, Any] | None]]:
    """Each rollout video with its episode record (the main episodes' seed; ablations replay the same
    seeds but record no video)."""
    by_seed = {int(r["seed"]): r for r in records if not r.get("ablation") and "seed" in r}
    out = []
    for path in sorted((folder / "rollouts").glob("*.mp4")) if (folder / "rollouts").is_dir() else []:
        found = ROLLOUT.search(path.name)
        out.append((path, by_seed.get(int(found.group(2))) if found else None))
    return out


def _caption(path: Path, r: dict[str, Any] | None) -> str:
    bits = [f"<b>{esc(path.name)}</b>"]
    if r is not None:
        bits.append(f"seed {esc(r.get('seed'))} · {esc(r.get('length'))} steps")
        if r.get("instruction"):
            bits.append(f"“{esc(r['instruction'])}” ({esc(r.get('phrasing') or '–')})")
        if r.get("followed") is not None:
            bits.append("followed the instruction" if r["followed"] else "did not follow the instruction")
    return "<br>".join(bits)


def eval_page(folder: Path, page_dir: Path) -> str:
    """The HTML of the page for the evaluation in `folder` (robo eval's output), its links relative
    to `page_dir`. Missing parts (no overlay, no rollouts) are said, not fatal."""
    folder = Path(folder)
    try:
        m = json.loads((folder / "metrics.json").read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise RoboError(f"{folder / 'metrics.json'}: unreadable ({e})") from None
    records = read_episodes(folder / "episodes.jsonl")
    # the folder names the run (language's flow_task_id); metrics.json the policy it trained
    name = Path(os.path.abspath(folder)).name
    if m.get("policy") and m["policy"] != name:
        name += f" (policy {m['policy']})"
    videos = rollouts(folder, records)
    anchors = {id(r): i for i, (_, r) in enumerate(videos) if r is not None}
    overlay = folder / "overlay.png"
    picture = (f"<div><h2>Overlay</h2><img src='{href(overlay, page_dir)}' alt='overlay' width='320'><p class='muted'>"
               "Expert demonstrations (grey) and the policy's<br>hand paths: blue succeeded, orange failed.</p></div>"
               if overlay.is_file() else "")
    parts = [f"<h1>Evaluation {esc(name)}</h1><p class='muted'><code>{esc(folder)}</code> · "
             "<a href='#rollouts'>rollouts</a> · <a href='#episodes'>episodes</a></p>" + headline(m),
             f"<div class='row'>{picture}<div><h2>Metrics</h2>{figures(m)}</div>"
             f"<div class='narrow'>{breakdowns(m)}</div></div>"]
    cards = []
    for i, (path, r) in enumerate(videos):
        cards.append(f'<figure class="card" id="rollout-{i}"><p class="meta">{_outcome(r)}</p>'
                     f'<video src="{href(path, page_dir)}" data-codec="h264" width="224" height="224" controls muted '
                     f'loop preload="none"></video><figcaption>{_caption(path, r)}</figcaption></figure>')
    parts.append(f"<h2 id='rollouts'>Rollouts</h2><p>{len(videos)} videos (<code>eval.videos</code> sets how many)."
                 f"</p><div class='row'>{''.join(cards)}</div>")
    rows = []
    for n, r in enumerate(records):
        cells = [Markup(_outcome(r)) if k == "success" else fmt(r.get(k))
                 for k in EPISODE_FIELDS if k != "failure_mode"]
        link = Markup(f"<a href='#rollout-{anchors[id(r)]}'>video</a>") if id(r) in anchors else ""
        rows.append((n, *cells, link))
    header = ["#", *(k for k in EPISODE_FIELDS if k != "failure_mode"), ""]
    parts.append(f"<h2 id='episodes'>Episodes</h2><p>{len(records)} records in episodes.jsonl "
                 "(ablation episodes replay the first seeds with the instruction changed).</p>"
                 + table(header, rows, numeric=(0, 1, 6)))
    return page(f"robo view: evaluation {name}", "\n".join(parts))
