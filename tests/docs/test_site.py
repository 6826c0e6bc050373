"""The docs site: generated pages fresh, quoted figures equal to their files, a strict build, no link
out of the repository, and the built pages in a browser with the network off."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from browser import OFFLINE, DevTools, chromium
from robo_testing import ROOT, clone_project, robo

from robo import site


def test_the_generated_pages_are_fresh_and_a_changed_conf_makes_them_stale(tmp_path):
    out = robo("docs", "--check", cwd=ROOT)
    assert out.returncode == 0, out.stderr
    repo = clone_project(tmp_path / "repo")
    conf = repo / "conf" / "train" / "default.yaml"
    conf.write_text(re.sub(r"(?m)^steps: \d+", "steps: 1234", conf.read_text()))
    out = robo("docs", "--check", cwd=repo)
    assert out.returncode == 1 and "docs/reference/train.md is stale" in out.stderr, out.stderr
    assert robo("docs", cwd=repo).returncode == 0
    assert "| `train.steps` | int | `1234` |" in (repo / "docs" / "reference" / "train.md").read_text()


def test_a_stage_page_lists_what_robo_stage_help_prints():
    """Every key and value of eval's page (included into docs/stages/eval.md) is in `robo eval --help`."""
    text = (ROOT / "docs" / "reference" / "eval.md").read_text()
    rows = re.findall(r"^\| `([\w.]+)` \| [^|]+(?:\\\|[^|]+)* \| `?([^`|]*)`? \|", text, re.M)
    helped = " ".join(subprocess.run([sys.executable, "-m", "robo.cli", "eval", "--help"], cwd=ROOT,
                                     capture_output=True, text=True).stdout.split())
    assert len(rows) > 20 and any(key == "eval.episodes" for key, _ in rows)
    for key, value in rows:
        assert f"{key} " in helped and f"= {value}" in helped, (key, value)
    assert '--8<-- "reference/eval.md"' in (ROOT / "docs" / "stages" / "eval.md").read_text()


def test_every_quoted_figure_is_its_files(tmp_path):
    assert site.quoted_figures(ROOT) == []
    repo = clone_project(tmp_path / "repo")
    readme = repo / "README.md"
    readme.write_text(readme.read_text().replace("bc succeeds in 26%", "bc succeeds in 36%"))
    problems = [p for p in site.quoted_figures(repo) if "README" in p]
    assert len(problems) == 2 and "'bc succeeds in 26% of 50 episodes' not found" in problems[0], problems
    assert "quotes 36%, which docs/quoted.yaml does not list" in problems[1], problems
    registry = repo / "docs" / "quoted.yaml"
    registry.write_text(registry.read_text().replace("bc succeeds in 26%", "bc succeeds in 36%"))
    assert site.quoted_figures(repo) == ["README.md: 'bc succeeds in 36% of 50 episodes' but "
                                         "reports/report/metrics.json bc.success_rate is 0.26"]
    page = repo / "docs" / "deploy.md"
    page.write_text(page.read_text() + "\nasync is 48% faster.\n")
    assert any("docs/deploy.md" in p and "48%" in p for p in site.quoted_figures(repo))


def test_the_site_builds_strict(tmp_path):
    mkdocs = str(Path(sys.executable).parent / "mkdocs")
    out = subprocess.run([mkdocs, "build", "--strict", "-d", str(tmp_path / "site")], cwd=ROOT, capture_output=True,
                         text=True, env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin"})
    assert out.returncode == 0, out.stderr[-3000:]
    assert (tmp_path / "site" / "results" / "default.html").is_file()


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def test_nothing_points_at_a_file_that_is_not_in_the_repository():
    tracked = set(subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True).stdout.split())
    folders = {str(Path(f).parent) for f in tracked} | {str(p) for f in tracked for p in Path(f).parents}
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    for page in pages:
        text = page.read_text()
        prose = re.sub(r"`[^`\n]*`", "", re.sub(r"(?ms)^( {4}|```).*?$", "", text))  # code is not a link
        assert not re.search(r"(?<![\w/.-])runs/", text), f"{page}: points at runs/, which is not in the repository"
        for target in LINK.findall(prose):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            path = (page.parent / target.split("#")[0]).resolve().relative_to(ROOT)
            assert str(path) in tracked or str(path) in folders, f"{page.relative_to(ROOT)} links {target}: not tracked"


def _open(browser: DevTools, page: Path, shot: Path) -> dict:
    browser.send("Page.navigate", url=page.as_uri())
    ready = ("document.readyState === 'complete' && Array.from(document.images).every(i => i.complete)")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if browser.send("Runtime.evaluate", expression=ready, returnByValue=True)["result"].get("value"):
            break
        time.sleep(0.1)
    time.sleep(0.5)  # the theme's scripts settle
    images = browser.send("Runtime.evaluate", returnByValue=True, expression=(
        "Array.from(document.images).map(i => [i.getAttribute('src'), i.naturalWidth])"))["result"]["value"]
    title = browser.send("Runtime.evaluate", expression="document.title", returnByValue=True)["result"]["value"]
    import base64

    shot.write_bytes(base64.b64decode(browser.send("Page.captureScreenshot", format="png")["data"]))
    return {"images": images, "title": title}


def test_the_landing_page_and_a_results_page_in_a_browser_with_the_network_off(tmp_path):
    built = tmp_path / "site"
    subprocess.run([str(Path(sys.executable).parent / "mkdocs"), "build", "-q", "-d", str(built)], cwd=ROOT, check=True,
                   env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin"}, capture_output=True)
    shots = Path(__import__("os").environ.get("ROBO_SCREENSHOTS", tmp_path))
    shots.mkdir(parents=True, exist_ok=True)
    browser = DevTools(chromium(), [*OFFLINE, f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,1600"])
    try:
        target = browser.send("Target.createTarget", url="about:blank")["targetId"]
        browser.session = browser.send("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Runtime", "Log", "Page"):
            browser.send(f"{domain}.enable")
        pages = {"index": built / "index.html", "results": built / "results" / "default.html"}
        got = {name: _open(browser, page, shots / f"docs-{name}.png") for name, page in pages.items()}
    finally:
        browser.close()
    errors = [e for e in browser.events if e["method"] == "Runtime.exceptionThrown"
              or (e["method"] == "Runtime.consoleAPICalled" and e["params"]["type"] == "error")
              or (e["method"] == "Log.entryAdded" and e["params"]["entry"]["level"] == "error")]
    assert errors == [], json.dumps(errors)[:3000]
    assert got["index"]["title"].startswith("robo") and got["results"]["title"].startswith("default (obstacle)")
    for name, page in got.items():
        assert page["images"] and all(width > 0 for _, width in page["images"]), (name, page["images"])
    assert any("overlay_diffusion.png" in src for src, _ in got["index"]["images"])
    assert any("default-success.png" in src for src, _ in got["results"]["images"])
    assert (shots / "docs-results.png").stat().st_size > 20_000


@pytest.mark.parametrize("page", ["README.md", "docs/concepts/stages.md"])
def test_the_stage_tables_match_the_stages(page):
    """The stage table names each stage's nodes and outputs as the stage modules declare them."""
    from stages import stages

    text = (ROOT / page).read_text()
    table = text[text.index("| stage | command |"):].split("\n\n", 1)[0]
    rows = {}
    for line in table.splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells
    assert set(rows) == set(stages()), sorted(rows)
    for name, stage in stages().items():
        _, command, reads, writes = rows[name][:4]
        assert command == f"`robo {name}`"
        assert [r.strip("` ") for r in reads.split(",")] == stage.params, name
        assert [w.split(":")[0].strip("` ").removeprefix("paths.") for w in writes.split(";")] == stage.outputs, name


def test_the_results_index_names_every_pipeline_without_committed_results():
    from robo.site import pipelines, results_pages

    index = results_pages(ROOT)["docs/results/index.md"]
    found = pipelines(ROOT)
    for folder in sorted((ROOT / "pipelines").glob("*/")):
        if folder.name in found:
            assert f"[{folder.name}]({folder.name}.md)" in index
        else:
            assert f"`pipelines/{folder.name}`" in index.split("Not committed yet:")[1], folder.name


def test_the_spread_page_shows_every_runs_figures_and_the_newest_bounds(tmp_path):
    from robo.site import SPREAD, spread_page

    folder = tmp_path / SPREAD
    folder.mkdir(parents=True)
    old = {"threads": 1, "kernels": "AVX2", "seeds": [0, 1], "figures": {"a": {"x": [0.5, 0.7]}},
           "bounds": {"a": "x > 0.1 (old)"}}
    new = {"threads": 2, "kernels": "DEFAULT", "seeds": [0, 1], "figures": {"a": {"x": [0.6, 0.8], "y": [1.0, 3.0]},
                                                                             "b": {"z": [0.0, 0.2]}},
           "bounds": {"a": "mean x > 0.2", "b": "z < 0.5"}}
    (folder / "t1-avx2.json").write_text(json.dumps(old))
    (folder / "t2-default.json").write_text(json.dumps(new))
    page = spread_page(tmp_path)["docs/reference/learning-spread.md"]
    assert "| `a` | x | 0.50–0.70 (0.60) | 0.60–0.80 (0.70) | mean x > 0.2 |" in page
    assert "| `a` | y | – | 1.00–3.00 (2.00) | mean x > 0.2 |" in page
    assert "| `b` | z | – | 0.00–0.20 (0.10) | z < 0.5 |" in page and "2 threads, DEFAULT" in page


def test_the_results_page_lists_every_committed_seed_study(tmp_path):
    run = {"commit": "a" * 40, "date": "2026-12-25", "machine": {"cpu": "CPU", "cores": 2}}

    def study(name, policy, rates):
        folder = tmp_path / "reports" / "seeds" / name
        folder.mkdir(parents=True)
        summary = [{"policy": policy, "per_seed": rates, "mean": sum(rates) / len(rates), "ci95": [0.5, 0.9],
                    "pooled": [9, 10], "failure_modes": {"collision": 0.1}}]
        (folder / "seeds.json").write_text(json.dumps({"command": f"benchmarks/seeds.py --policies {policy}",
                                                       "run": run, "summary": summary}))

    study("act", "act", [0.8, 0.9])
    study("act-dim64", "act", [0.6, 0.7])
    text = "\n".join(site._seeds(tmp_path / "reports"))
    assert text.count("## Training seeds") == 1
    assert "`reports/seeds/act/`" in text and "`reports/seeds/act-dim64/`" in text
    assert "| act | 80% / 90% | 85% |" in text and "| act | 60% / 70% | 65% |" in text
