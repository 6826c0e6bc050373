"""The dataset page: summary, tasks, validation findings, and per episode its videos and plots."""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path

import numpy as np

from robo.dataset import layout
from robo.dataset.reader import DatasetMeta, load_columns
from robo.errors import RoboError
from robo.view.html import STATUS, badge, esc, fmt, href, legend, line_plot, page, status_badge, table

INDEX_ROWS = 1000  # the episode index lists at most this many rows; the rest is summarised
MESSAGES = 100  # validation messages shown per level


def dim_names(ft: dict, dims: int, key: str) -> list[str]:
    """The names of a vector feature's dimensions (info.json `names`: a list, LeRobot v2's
    {"motors": [...]}, or null)."""
    names = ft.get("names")
    if isinstance(names, dict):
        names = next((v for v in names.values() if isinstance(v, list)), None)
    if isinstance(names, list) and len(names) == dims:
        return [str(n) for n in names]
    return [f"{key}[{i}]" for i in range(dims)]


def plot_keys(features: dict) -> list[str]:
    """The numeric per-frame features worth a plot: everything but the bookkeeping columns."""
    return [k for k in layout.numeric_keys(features) if k not in layout.DEFAULT_FEATURES]


# ----------------------------------------------------------------------------- validation
def _project_validations(dataset: Path) -> list[Path]:
    """Where the project's pipelines write their validation reports (`paths.validation` of the
    composed params.yaml, the default one's and each per-task pipeline's)."""
    import yaml

    from robo.project import find_root

    try:
        root = find_root(dataset)
    except RoboError:
        return []
    found = []
    for params in [root / "params.yaml", *sorted((root / "pipelines").glob("*/params.yaml"))]:
        try:
            found.append(root / yaml.safe_load(params.read_text())["paths"]["validation"])
        except (OSError, KeyError, TypeError, yaml.YAMLError):
            continue
    return found


def _about(report: dict, report_path: Path, dataset: Path) -> bool:
    """Whether a validation report is about `dataset` (its `dataset` is relative to the project
    root, where stages run, or absolute)."""
    from robo.project import find_root

    named = Path(str(report.get("dataset", "")))
    if not named.is_absolute():
        try:
            named = find_root(report_path.parent) / named
        except RoboError:
            return False
    return named.exists() and os.path.samefile(named, dataset)


def read_validation(path: Path) -> dict:
    try:
        report = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise RoboError(f"{path}: no such validation report (robo validate writes one)") from None
    except (OSError, json.JSONDecodeError) as e:
        raise RoboError(f"{path}: not a readable validation report ({e})") from None
    if not isinstance(report, dict) or "checks" not in report:
        raise RoboError(f"{path}: not a robo validate report (no `checks`)")
    return report


def find_validation(dataset: Path, given: Path | None) -> tuple[Path | None, dict | None]:
    """The validation report to show: the one given, else the project's that names this dataset."""
    if given is not None:
        return given, read_validation(given)
    for path in _project_validations(dataset):
        if path.is_file():
            try:
                report = read_validation(path)
            except RoboError:
                continue
            if _about(report, path, dataset):
                return path, report
    return None, None


def validation_section(path: Path | None, report: dict | None, meta: DatasetMeta, page_dir: Path) -> str:
    """The report's verdict, each check as a badge (status and counts), then its messages."""
    if report is None:
        return ('<div><h2 id="validation">Validation</h2><p class="muted">No validation report names this dataset.<br>'
                '<code>robo validate</code> writes one (<code>paths.validation</code>);<br>'
                '<code>robo view --validation FILE</code> shows another.</p></div>')
    assert path is not None
    verdict = status_badge("ok" if report.get("ok") else "error")
    out = [f'<div><h2 id="validation">Validation {verdict}</h2>',
           f'<p><a href="{href(path, page_dir)}">{esc(path.name)}</a>: {report.get("num_errors", 0)} error(s), '
           f'{report.get("num_warnings", 0)} warning(s), about <code>{esc(report.get("dataset", "?"))}</code>.</p>']
    if (report.get("episodes"), report.get("frames")) != (meta.total_episodes, meta.total_frames):
        out.append(f'<p class="alert">The report counted {report.get("episodes")} episodes and '
                   f'{report.get("frames")} frames; the dataset has {meta.total_episodes} and {meta.total_frames}: '
                   'it was validated before its last change (run robo validate again).</p>')
    checks = []
    for name, c in report.get("checks", {}).items():
        status, counts = str(c.get("status")), []
        counts += [f"{c['errors']} error(s)"] if c.get("errors") else []
        counts += [f"{c['warnings']} warning(s)"] if c.get("warnings") else []
        label = f"{name}: {status}" + (f" ({', '.join(counts)})" if counts else "")
        checks.append(f'<span class="check" data-check="{esc(name)}" data-status="{esc(status)}" '
                      f'title="{esc(c.get("detail", ""))}">{badge(label, STATUS.get(status, "skip"))}</span>')
    out.append('<p class="checks">' + " ".join(checks) + "</p>")
    for level in ("errors", "warnings"):
        items = report.get(level) or []
        if items:
            lis = "".join(f"<li><b>{esc(m.get('check'))}</b>: {esc(m.get('message'))}</li>" for m in items[:MESSAGES])
            more = f"<li>… {len(items) - MESSAGES} more in the report</li>" if len(items) > MESSAGES else ""
            out.append(f"<h3>{level}</h3><ul>{lis}{more}</ul>")
    return "\n".join(out) + "</div>"


# ----------------------------------------------------------------------------- episodes
def video_tag(src: str, start: float, end: float, fps: int, width: int, height: int, codec: str) -> str:
    """One episode's span of a shared MP4. The span is pulled in by a quarter frame at each end, so
    a seek that rounds lands on the episode's own first and last frames, not its neighbours'."""
    eps = 0.25 / fps
    a, b = start + eps, max(end - eps, start + eps)
    scale = 2 if width <= 160 else 1  # tiny sim cameras: show them at twice their size
    return (f'<video src="{src}#t={a:.4f},{b:.4f}" data-start="{a:.4f}" data-end="{b:.4f}" data-fps="{fps}" '
            f'data-codec="{esc(codec)}" '
            f'width="{width * scale}" height="{height * scale}" controls muted preload="none"></video>')


def _episode_card(meta: DatasetMeta, ep: dict, columns: dict[str, np.ndarray], ranges: dict[str, tuple[float, float]],
                  page_dir: Path) -> str:
    i, n = int(ep["episode_index"]), int(ep["length"])
    tasks = ", ".join(f"“{t}”" for t in ep.get("tasks") or []) or "–"
    extra = meta.episode_metadata(i)
    parts = []
    for key in meta.video_keys:
        ft = meta.features[key]
        info = ft.get("info", {})
        h, w = int(ft["shape"][0]), int(ft["shape"][1])
        path = meta.video_file(i, key)
        if path.is_file():
            tag = video_tag(href(path, page_dir), float(ep[f"videos/{key}/from_timestamp"]),
                            float(ep[f"videos/{key}/to_timestamp"]), meta.fps, w, h, str(info.get("video.codec", "?")))
        else:
            tag = f'<p class="alert">{esc(path.relative_to(meta.root))} is missing (dvc pull?)</p>'
        parts.append(f"<figure>{tag}<figcaption>{esc(key)}</figcaption></figure>")
    a, b = int(ep["dataset_from_index"]), int(ep["dataset_to_index"])
    for key, values in columns.items():
        lo, hi = ranges[key]
        names = dim_names(meta.features[key], values[0].size if len(values) else 0, key)
        parts.append(f"<figure>{line_plot(values[a:b], names, lo, hi, key, key)}"
                     f"<figcaption>{legend(names)}</figcaption></figure>")
    about = " · ".join(f"{esc(k)}: {esc(fmt(v))}" for k, v in extra.items())
    return (f'<div class="card" id="episode-{i}"><h3>Episode {i} <span class="muted">{n} frames, '
            f'{n / meta.fps:.2f} s</span> · {esc(tasks)}</h3>'
            + (f'<p class="muted meta">{about}</p>' if about else "")
            + f'<div class="row">{"".join(parts)}</div></div>')


def _ranges(columns: dict[str, np.ndarray], rows: np.ndarray) -> dict[str, tuple[float, float]]:
    """Each feature's y range over the shown frames, one per page so the episodes compare."""
    out = {}
    for key, values in columns.items():
        v = np.asarray(values[rows], dtype=np.float64)
        v = v[np.isfinite(v)]
        out[key] = (float(v.min()), float(v.max())) if v.size else (0.0, 1.0)
    return out


def _summary(meta: DatasetMeta) -> str:
    info = meta.info
    line = " · ".join([f"LeRobotDataset {esc(info.get('codebase_version'))}", esc(info.get("robot_type") or "–"),
                       f"{meta.fps} fps", f"{meta.total_episodes} episodes",
                       f"{meta.total_frames} frames ({meta.total_frames / meta.fps:.1f} s)",
                       f"{len(meta.tasks)} task(s)"])
    feats = []
    for key, ft in meta.features.items():
        if key in layout.DEFAULT_FEATURES:
            continue
        detail = ft.get("info", {})
        note = (f"{detail.get('video.codec', '?')}, {detail.get('video.pix_fmt', '?')}" if ft["dtype"] == "video"
                else ", ".join(dim_names(ft, int(np.prod(ft["shape"])), key)))
        feats.append((key, ft["dtype"], "×".join(str(s) for s in ft["shape"]), note))
    return f"<p>{line}</p>", table(["feature", "dtype", "shape", "names / codec"], feats)


def _index(meta: DatasetMeta, shown: int) -> str:
    """Every episode (up to INDEX_ROWS) with its length; the shown ones link to their card."""
    links = []
    for ep in meta.episodes[:INDEX_ROWS]:
        i = int(ep["episode_index"])
        text = f"{i} <span class='muted'>({ep['length']})</span>"
        links.append(f"<a href='#episode-{i}'>{text}</a>" if i < shown else text)
    more = f" … and {meta.total_episodes - INDEX_ROWS} more" if meta.total_episodes > INDEX_ROWS else ""
    return "<p class='index'>episode (frames): " + " · ".join(links) + more + "</p>"


def dataset_page(root: Path, page_dir: Path, episodes: int = 50, validation: Path | None = None) -> str:
    """The HTML of the page for the dataset at `root`, its links relative to `page_dir`; the first
    `episodes` episodes get their videos and plots."""
    meta = DatasetMeta(root)
    shown = meta.episodes[: max(int(episodes), 0)]
    keys = plot_keys(meta.features)
    columns = load_columns(meta, keys) if keys and shown else {}
    rows = np.arange(int(shown[-1]["dataset_to_index"])) if shown else np.zeros(0, int)
    ranges = _ranges(columns, rows)
    counts = Counter(t for ep in meta.episodes for t in ep.get("tasks") or [])
    tasks = "".join(f"<li>“{esc(t)}” <span class='muted'>({counts.get(t, 0)} episodes)</span></li>" for t in meta.tasks)
    vpath, vreport = find_validation(Path(root), validation)
    cards = "\n".join(_episode_card(meta, ep, columns, ranges, page_dir) for ep in shown)
    name = Path(os.path.abspath(root)).name
    line, feats = _summary(meta)
    body = (f"<h1>Dataset {esc(name)}</h1><p class='muted'><code>{esc(root)}</code> · "
            f"<a href='#validation'>validation</a> · <a href='#episodes'>episodes</a></p>\n{line}"
            f"<div class='row top'><div><h2>Features</h2>{feats}<h2>Tasks</h2><ul>{tasks}</ul></div>"
            + validation_section(vpath, vreport, meta, page_dir) + "</div>"
            + f"\n<h2 id='episodes'>Episodes</h2><p>Showing {len(shown)} of {meta.total_episodes} "
            f"(<code>robo view --episodes N</code> shows more).</p>" + _index(meta, len(shown))
            + cards)
    return page(f"robo view: dataset {name}", body)
