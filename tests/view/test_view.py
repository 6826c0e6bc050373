"""robo view: dataset and evaluation pages, opened from file:// in headless Chromium with the network shut off."""

from __future__ import annotations

import json
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import pytest
from browser import OFFLINE, DevTools, chromium
from robo_testing import copy_project, preset, robo

FRAMES = [20, 26, 32]  # per episode: each episode's span in the shared MP4 differs
SIZE = 32
STATE_DIM, ACTION_DIM = 4, 3
ROLLOUT_RED = [30, 110, 190]  # each rollout video is one flat colour, so a page showing the wrong file shows


class Tags(HTMLParser):
    """Every element's tag and attributes, and the page's text."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str]]] = []
        self.text: list[str] = []
        self.value = None  # what browse's `then` script gave

    def handle_starttag(self, tag, attrs) -> None:
        self.tags.append((tag, {k: v or "" for k, v in attrs}))

    def handle_data(self, data) -> None:
        self.text.append(data)

    def all(self, tag: str, cls: str | None = None) -> list[dict[str, str]]:
        return [a for t, a in self.tags if t == tag and (cls is None or cls in a.get("class", "").split())]


def parse(text: str) -> Tags:
    tags = Tags()
    tags.feed(text)
    return tags


# For each episode's video, one more that starts where the episode's span ends, and the colour of
# the frame it shows: the span must end on the episode's own last frame, not on the next episode's
# first.
PROBE = """<script>
// in sight, side by side: a hidden, covered or scrolled-away video may present no frame
var shelf = document.createElement('div');
shelf.style.cssText = 'position:fixed;top:0;left:0;display:flex;flex-wrap:wrap';
document.body.appendChild(shelf);
document.querySelectorAll('video[data-end]').forEach(function (v) {
  var end = document.createElement('video');
  end.muted = true; end.preload = 'metadata'; end.dataset.fps = v.dataset.fps;
  end.src = v.getAttribute('src').split('#')[0] + '#t=' + v.dataset.end;
  roboView.shown(end, +v.dataset.end, function (time) {
    if (time !== null) v.dataset.mediaTimeEnd = time.toFixed(4);
    v.dataset.rgbEnd = roboView.rgb(end);
  });
  shelf.appendChild(end);
});
</script>"""


# True once every page video decoded (or failed) and was read, every plot laid out and every
# picture loaded: the DOM is then dumped. Probe pages also wait for their end frames.
DONE = """(() => {
  const all = (sel, ok) => Array.from(document.querySelectorAll(sel)).every(ok);
  return document.readyState === 'complete'
    && all('video[data-codec]', v => v.dataset.error || (v.dataset.ready && v.dataset.rgb !== undefined
                                     && (!PROBE || !v.dataset.end || v.dataset.rgbEnd !== undefined)))
    && all('svg.plot', s => s.dataset.drawn) && all('img', i => i.dataset.naturalWidth);
})()"""


def browse(page: Path, profile: Path, probe: bool = False, timeout: float = 60, then: str | None = None) -> Tags:
    """The DOM of `page` once headless Chromium has decoded its videos and drawn its plots (real
    time, not virtual time: media decode runs beside it); every network request goes to a closed
    port (only file:// loads). File pages may read their own pixels here (for the checks). `then`:
    a script run after that, its (awaited) value in the result's `value`."""
    import time

    if probe:
        copy = page.with_name(f"probe-{page.name}")  # beside it: the page's relative links still hold
        copy.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
        page = copy
    browser = DevTools(chromium(), [*OFFLINE, f"--user-data-dir={profile}",
                                    "--window-size=1280,4000"])  # every video in sight: none waits for a scroll
    try:
        target = browser.send("Target.createTarget", url="about:blank")["targetId"]
        browser.session = browser.send("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        browser.send("Page.navigate", url=page.as_uri())
        done = DONE.replace("PROBE", "true" if probe else "false")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if browser.send("Runtime.evaluate", expression=done, returnByValue=True)["result"].get("value"):
                break
            time.sleep(0.1)
        value = None
        if then:
            value = browser.send("Runtime.evaluate", expression=then, returnByValue=True,
                                 awaitPromise=True)["result"].get("value")
        dom = browser.send("Runtime.evaluate", expression="document.documentElement.outerHTML",
                           returnByValue=True)["result"]["value"]
    finally:
        browser.close()
    tags = parse(dom)
    tags.value = value
    return tags


def rgb(value: str) -> list[float]:
    return [float(x) for x in value.split(",")]


def evaluation(folder: Path) -> Path:
    """What robo eval writes (metrics.json, episodes.jsonl, rollouts/, overlay.png), made up: four
    episodes, three videos, one ablation episode."""
    import numpy as np
    from PIL import Image

    from robo.dataset.video import EpisodeEncoder
    from robo.eval.metrics import summarize

    records = []
    for i, seed in enumerate(range(1000, 1004)):
        ok = i % 2 == 0
        records.append({"seed": seed, "instruction": f"reach goal {i}", "instructed": {}, "realised": None,
                        "followed": None, "wrong_object": None, "success": ok,
                        "failure_mode": None if ok else "collision",
                        "collision": not ok, "return": float(ok), "length": 10 + i, "chunk_latency_ms": [1.0],
                        "phrasing": "seen", "ablation": None})
    records.append({**records[1], "ablation": "blank", "instruction": ""})
    (folder / "rollouts").mkdir(parents=True)
    (folder / "metrics.json").write_text(json.dumps({**summarize(records), "policy": "flow"}))
    (folder / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    for i, red in enumerate(ROLLOUT_RED):  # as robo eval encodes them
        enc = EpisodeEncoder(folder / "rollouts" / f"episode_{i:03d}_seed{1000 + i}.mp4", 48, 48, 30, codec="h264",
                             crf=23, gop=30)
        for _ in range(15):
            enc.encode(np.full((48, 48, 3), (red, 100, 200), np.uint8))
        enc.close()
    Image.new("RGB", (40, 30), (90, 90, 90)).save(folder / "overlay.png")
    return folder


@pytest.fixture(scope="module")
def proj(tmp_path_factory) -> Path:
    """A project with an H.264 dataset at paths.raw_dataset (validated, its report at
    paths.validation), an AV1 one beside it, and an evaluation."""
    from robo.dataset.synthetic import make_dataset
    from robo.dataset.validate import save_report, validate_dataset

    root = copy_project(tmp_path_factory.mktemp("view") / "proj")
    for name, codec in (("raw", "h264"), ("av1", "libsvtav1")):
        make_dataset(root / "data" / name, episodes=len(FRAMES), frames=FRAMES, size=SIZE, dim=STATE_DIM,
                     action_dim=ACTION_DIM, codec=codec, tasks=("reach the goal", "reach the goal slowly"))
    report = validate_dataset(root / "data" / "raw")
    report["dataset"] = "data/raw"  # as robo validate writes it: relative to the project root it runs in
    save_report(report, root / "reports" / "validate.json")
    evaluation(root / "reports" / "eval" / "flow")
    return root


def check_dataset_page(tags: Tags, root: Path) -> None:
    """Every episode's two videos decoded, and their spans start and end on the episode's own first
    and last frames: their colours as robo's reader decodes them, and the frames' times in the file
    (where the page learnt them; see roboView.shown). Two plots per episode, laid out, one line per
    dimension through each of its frames."""
    from robo.dataset.reader import LeRobotDataset

    ds = LeRobotDataset(root)
    videos = tags.all("video")[: 2 * len(FRAMES)]  # then the probe's
    assert [v["src"].split("#")[0].split("/")[-3] for v in videos] == ds.meta.video_keys * len(FRAMES)
    timed = 0
    for n, v in enumerate(videos):
        ep, key = ds.meta.episodes[n // 2], ds.meta.video_keys[n % 2]
        assert v.get("data-ready") == "1" and v.get("data-video-width") == str(SIZE) and "data-error" not in v, v
        first, last = ep["dataset_from_index"], ep["dataset_to_index"] - 1
        # neighbouring episodes' frames differ by 20 in mean red (robo.dataset.synthetic.image)
        for shown, frame in ((v["data-rgb"], first), (v["data-rgb-end"], last)):
            decoded = ds[frame][key].reshape(-1, 3).mean(0)
            assert max(abs(a - b) for a, b in zip(rgb(shown), decoded, strict=True)) < 4, (n, shown, decoded)
        start, end = ep[f"videos/{key}/from_timestamp"], ep[f"videos/{key}/to_timestamp"] - 1 / ds.meta.fps
        for attr, at in (("data-media-time", start), ("data-media-time-end", end)):
            if attr in v:
                assert float(v[attr]) == pytest.approx(at, abs=1e-3), (n, attr)
                timed += 1
    assert timed, "no frame time known"
    ds.close()
    plots = tags.all("svg", "plot")
    assert len(plots) == 2 * len(FRAMES) and all(p.get("data-drawn") == "1" for p in plots)
    assert [p["data-feature"] for p in plots] == ["observation.state", "action"] * len(FRAMES)
    lines = tags.all("polyline")
    assert len(lines) == len(FRAMES) * (STATE_DIM + ACTION_DIM)
    per_line = [n for n in FRAMES for _ in range(STATE_DIM + ACTION_DIM)]
    assert [len(line["points"].split()) for line in lines] == per_line


def test_dataset_page_shows_each_episode_with_its_videos_plots_tasks_and_validation(proj: Path, tmp_path: Path):
    r = robo("view", "data/raw", cwd=proj)
    assert r.returncode == 0, r.stderr
    page = proj / ".robo" / "views" / "data-raw.html"  # git- and DVC-ignored: no output's hash changes
    assert page.is_file() and str(page) in r.stdout + r.stderr
    text = page.read_text()
    assert str(proj) not in text  # every link is relative: the page works wherever the project is
    tags = browse(page, tmp_path / "profile", probe=True)
    check_dataset_page(tags, proj / "data" / "raw")
    words = " ".join(tags.text)
    assert "“reach the goal”" in words and "“reach the goal slowly”" in words
    report = json.loads((proj / "reports" / "validate.json").read_text())
    shown = {c["data-check"]: c["data-status"] for c in tags.all("span", "check")}
    assert shown == {name: c["status"] for name, c in report["checks"].items()}


def test_av1_dataset_page_decodes_too_and_says_when_nothing_validated_it(proj: Path, tmp_path: Path):
    page = tmp_path / "pages" / "av1.html"
    r = robo("view", "data/av1", "-o", str(page), cwd=proj)
    assert r.returncode == 0, r.stderr
    tags = browse(page, tmp_path / "profile", probe=True)
    check_dataset_page(tags, proj / "data" / "av1")
    assert {v.get("data-codec") for v in tags.all("video")[: 2 * len(FRAMES)]} == {"av1"}
    assert "No validation report names this dataset" in " ".join(tags.text)


# Plays the second episode's top video twice: where it started, and where it stopped. (Muted:
# Chromium plays it without a user gesture.)
PLAY = """(async () => {
  const v = document.querySelectorAll('video')[2], runs = [];
  for (let i = 0; i < 2; i++) {
    const stopped = new Promise(r => v.addEventListener('pause', () => setTimeout(r, 300), {once: true}));
    await v.play();
    const from = v.currentTime;
    await Promise.race([stopped, new Promise(r => setTimeout(r, 10000))]);
    runs.push([from, v.currentTime, v.paused]);
  }
  return runs;
})()"""


def test_an_episode_video_plays_its_own_span_and_replays_it(proj: Path, tmp_path: Path):
    from robo.dataset.reader import DatasetMeta
    from robo.view import view

    page = view(proj / "data" / "raw", tmp_path / "raw.html")
    tags = browse(page, tmp_path / "profile", then=PLAY)
    v = tags.all("video")[2]
    start, end = float(v["data-start"]), float(v["data-end"])
    ep = DatasetMeta(proj / "data" / "raw").episodes[1]
    key = "videos/observation.images.top"
    assert ep[f"{key}/from_timestamp"] < start < end < ep[f"{key}/to_timestamp"]
    assert len(tags.value) == 2, tags.value
    for began, stopped, paused in tags.value:  # each run from the span's start to its end, then paused there
        assert began == pytest.approx(start, abs=0.05) and stopped == pytest.approx(end, abs=1e-3) and paused


def test_episodes_option_caps_the_episodes_shown(proj: Path, tmp_path: Path):
    from robo.view import view

    tags = parse(view(proj / "data" / "raw", tmp_path / "one.html", episodes=1).read_text())
    assert len(tags.all("video")) == 2 and len(tags.all("svg", "plot")) == 2


def links(page: Path) -> list[Path]:
    """The files a page's src and href attributes name, relative to the page."""
    tags = parse(page.read_text())
    found = [a.get("src") or a.get("href") for _, a in tags.tags]
    return [page.parent / unquote(f.split("#")[0]) for f in found if f and not f.startswith("#")]


def test_evaluation_page_from_the_cli_links_its_rollouts_and_overlay(proj: Path, tmp_path: Path):
    page = tmp_path / "somewhere" / "else" / "flow.html"
    r = robo("view", "reports/eval/flow", "-o", str(page), cwd=proj)
    assert r.returncode == 0, r.stderr
    targets = links(page)
    assert len([t for t in targets if t.suffix == ".mp4"]) == 3 and all(t.is_file() for t in targets), targets


def test_report_writes_and_links_a_page_per_evaluation_that_renders(proj: Path, tmp_path: Path):
    from robo.eval.report import report

    evals = tmp_path / "eval"
    shutil.copytree(proj / "reports" / "eval" / "flow", evals / "flow")
    (evals / "bc").mkdir()  # an evaluation with its metrics only (its rollouts not pulled): a page still
    shutil.copy(evals / "flow" / "metrics.json", evals / "bc" / "metrics.json")
    report(evals, ["flow", "bc"], tmp_path / "rep", preset("report"))
    assert "[flow](view/flow.html) · [bc](view/bc.html)" in (tmp_path / "rep" / "report.md").read_text()
    page = tmp_path / "rep" / "view" / "flow.html"
    assert all(t.is_file() for t in links(page))
    tags = browse(page, tmp_path / "profile")
    videos = tags.all("video")
    assert len(videos) == len(ROLLOUT_RED)
    for v, red in zip(videos, ROLLOUT_RED, strict=True):
        assert v.get("data-ready") == "1" and v.get("data-video-width") == "48", v
        assert abs(rgb(v["data-rgb"])[0] - red) < 6, (v["src"], v["data-rgb"])
    assert [i.get("data-natural-width") for i in tags.all("img")] == ["40"]  # the overlay
    words = " ".join(tags.text)
    # seed 1001's video; in the table 1001, 1003 (no video) and 1001's ablation replay
    assert words.count("failure: collision") == 1 + 3
    assert re.search(r"success\s+50%", words)
    report(evals, ["flow"], tmp_path / "rep", preset("report"))
    assert sorted(p.name for p in (tmp_path / "rep" / "view").iterdir()) == ["flow.html"]  # no stale page


def test_a_video_the_browser_cannot_play_is_named_on_the_page(proj: Path, tmp_path: Path):
    from robo.view import view

    folder = shutil.copytree(proj / "reports" / "eval" / "flow", tmp_path / "flow")
    (folder / "rollouts" / "episode_001_seed1001.mp4").write_bytes(b"not a video")
    tags = browse(view(folder, tmp_path / "flow.html"), tmp_path / "profile")
    assert [bool(v.get("data-error")) for v in tags.all("video")] == [False, True, False]
    assert "this browser cannot play flow/rollouts/episode_001_seed1001.mp4 (codec h264)" in " ".join(tags.text)


@pytest.mark.parametrize(("folder", "expect"), [
    ("conf", "conf: neither a LeRobot v3.0 dataset (meta/info.json) nor an evaluation (metrics.json, episodes.jsonl, "
             "rollouts)"),
    ("nowhere", "nowhere: no such folder"),
    ("half", "half: an evaluation without episodes.jsonl, rollouts"),
])
def test_a_folder_that_is_neither_fails_in_one_line(proj: Path, folder: str, expect: str):
    (proj / "half").mkdir(exist_ok=True)
    (proj / "half" / "metrics.json").write_text("{}")
    r = robo("view", folder, cwd=proj)
    assert r.returncode == 1 and expect in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_the_evaluation_page_gives_each_held_out_phrasing_family_its_row():
    from robo.view.evaluation import breakdowns

    html = breakdowns({"heldout_families": {
        "synonyms": {"episodes": 5, "success_rate": 0.4, "wrong_object_rate": 0.2},
        "distractor": {"episodes": 5, "success_rate": 0.8, "wrong_object_rate": 0.0}}})
    assert "Per held-out phrasing family" in html
    assert html.index("synonyms") < html.index("distractor") and "40%" in html and "wrong object rate" in html
    assert "Per held-out phrasing family" not in breakdowns({"success_rate": 1.0})
