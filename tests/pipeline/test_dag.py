"""The whole default DAG through `dvc repro` on tiny settings, in a temporary copy."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest
import yaml
from robo_testing import clone_project, git, robo
from robo_testing import dvc as _dvc
from robo_testing import wait_for_queue as _wait_for_queue

TINY = [
    "record.episodes=6",
    "record.video_codec=h264",
    "train.steps=4",
    "train.batch_size=8",
    "train.save_every=4",
    "train.log_every=2",
    "train.warmup_steps=1",
    "eval.episodes=2",
    "eval.workers=1",
    "eval.videos=1",
    "eval.ablation_episodes=1",
    "eval.overlay_demos=3",
    "deploy.episodes=1",
    "deploy.latencies_ms=[100]",
    # three of the five policies: the DAG's wiring is the same for each (each policy's own training,
    # eval and deploy have their own tests); diffusion and vla cover chunking and instructions
    "pipeline.policies=[bc,diffusion,vla]",
    "pipeline.deployed=[bc,diffusion]",
    "deploy.episode_seconds=1",
]
POLICIES = ("bc", "diffusion", "vla")


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> Path:
    """A git clone of the project, shrunk through parameters only, after `dvc repro`."""
    repo = clone_project(tmp_path_factory.mktemp("dag") / "repo")
    out = robo("compose", *TINY, cwd=repo)
    assert out.returncode == 0, out.stderr
    git(repo, "commit", "-qam", "tiny settings")
    _dvc(repo, "repro")
    return repo


def test_every_stage_writes_its_outputs(repo: Path) -> None:
    params = yaml.safe_load((repo / "params.yaml").read_text())
    paths = params["paths"]
    assert list((repo / paths["calibration"]).glob("*.json"))
    for key in ("raw_dataset", "annotated_dataset", "dataset"):
        info = json.loads((repo / paths[key] / "meta" / "info.json").read_text())
        assert info["codebase_version"] == "v3.0" and info["total_episodes"] == 6
    assert (repo / paths["dataset"] / "meta" / "stats.json").is_file()
    report = json.loads((repo / paths["validation"]).read_text())
    assert report["ok"] is True and report["num_errors"] == 0
    assert params["pipeline"]["policies"] == list(POLICIES)
    for policy in POLICIES:
        ckpt = repo / paths["checkpoints"] / policy
        assert {"config.json", "model.safetensors", "stats.safetensors"} <= {p.name for p in ckpt.iterdir()}
        metrics = json.loads((repo / paths["evaluations"] / policy / "metrics.json").read_text())
        episodes = [json.loads(line) for line in
                    (repo / paths["evaluations"] / policy / "episodes.jsonl").read_text().splitlines()]
        assert sorted(e["ablation"] for e in episodes if e["ablation"]) == ["blank", "swap"]
        assert metrics["ablation_swap"]["episodes"] == 1
        episodes = [e for e in episodes if not e["ablation"]]
        # the metrics are the episodes' own: the seeds eval.seed + i, their successes and lengths
        assert [e["seed"] for e in episodes] == [params["eval"]["seed"] + i for i in range(2)]
        assert metrics["episodes"] == 2 and metrics["policy"] == policy
        assert metrics["success_rate"] == sum(e["success"] for e in episodes) / 2
        assert metrics["mean_length"] == sum(e["length"] for e in episodes) / 2
        assert all(1 <= e["length"] <= 120 and e["chunk_latency_ms"] for e in episodes)
        assert metrics["success_ci_low"] <= metrics["success_rate"] <= metrics["success_ci_high"]
        assert list((repo / paths["evaluations"] / policy / "rollouts").glob("*.mp4"))
        assert (repo / paths["evaluations"] / policy / "overlay.png").stat().st_size > 10_000
    table = (repo / paths["report"] / "report.md").read_text()
    for policy in POLICIES:
        assert f"| {policy} |" in table
    assert (repo / paths["report"] / "success.png").is_file()
    run = json.loads((repo / paths["report"] / "run.json").read_text())  # the results pages name it
    assert run["commit"] == git(repo, "rev-parse", "HEAD").stdout.strip()
    assert run["machine"]["cores"] >= 1 and run["versions"]["torch"] and run["date"].startswith("20")
    for policy, modes in [("diffusion", ("sync", "async", "async_rtc")), ("bc", ("sync", "async"))]:
        deployment = repo / paths["deployments"] / policy  # bc has no real-time chunking: skipped
        table = json.loads((deployment / "metrics.json").read_text())
        assert set(table) == {f"{m}@100ms" for m in modes}, policy
        assert all(row["episodes"] == 1 and 0 <= row["idle_share"] <= 1 and row["rtt_ms_p50"] > 0
                   for row in table.values())
        assert table["sync@100ms"]["rtt_ms_p50"] >= 100  # the injected delay is in the round trip
        assert len((deployment / "episodes.jsonl").read_text().splitlines()) == len(modes)
        assert (deployment / "latency.png").stat().st_size > 10_000
    shown = _dvc(repo, "metrics", "show", "--json")
    assert "success_rate" in shown.stdout
    # the README's short command: the report's headline figures, no warnings about other pipelines
    short = _dvc(repo, "metrics", "show", "reports/report/metrics.json")
    assert "WARNING" not in short.stderr + short.stdout, short.stderr
    assert all(f"{p}.success_rate" in short.stdout for p in POLICIES), short.stdout
    assert len(short.stdout.splitlines()[0].split()) <= 1 + 2 * len(POLICIES)  # a short table



def test_lineage_links_an_evaluation_to_its_checkpoint_and_dataset(repo: Path) -> None:
    """`robo lineage` walks dvc.lock back from an eval and finds each step's MLflow run by DVC hashes."""
    out = robo("lineage", "reports/eval/diffusion/metrics.json", "--json", cwd=repo)
    assert out.returncode == 0, out.stderr
    chain = {step["stage"]: step for step in json.loads(out.stdout)}
    assert next(iter(chain)) == "eval@diffusion"
    assert set(chain) == {"eval@diffusion", "train@diffusion", "stats", "annotate", "validate", "record", "calibrate"}
    assert all(step["run"] for step in chain.values()), {k: bool(v["run"]) for k, v in chain.items()}
    lock = yaml.safe_load((repo / "dvc.lock").read_text())["stages"]
    dataset = next(o["md5"] for o in lock["stats"]["outs"] if o["path"] == "data/dataset")
    checkpoint = next(o["md5"] for o in lock["train@diffusion"]["outs"] if o["path"] == "data/checkpoints/diffusion")
    train, ev = chain["train@diffusion"]["run"]["tags"], chain["eval@diffusion"]["run"]["tags"]
    assert train["robo.in.dataset"] == dataset and train["robo.out.checkpoint"] == checkpoint
    assert ev["robo.in.checkpoint"] == checkpoint and ev["robo.in.dataset"] == dataset
    assert chain["eval@diffusion"]["parents"] == ["calibrate", "stats", "train@diffusion"]
    shown = robo("lineage", "reports/eval/diffusion", cwd=repo).stdout
    assert "train@diffusion" in shown and "no MLflow run" not in shown, shown

def _rendered_plots(page: Path, profile: Path) -> int:
    """Non-empty canvases vega drew in `page`, opened by headless Chromium with every network request sent to
    a closed port (only file:// loads)."""
    from browser import OFFLINE, chromium

    out = subprocess.run([chromium(), *OFFLINE, f"--user-data-dir={profile}", "--virtual-time-budget=15000",
                          "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    return len(re.findall(r'<canvas width="[1-9]\d*" height="[1-9]\d*" class="marks"', out.stdout))


def test_dvc_plots_show_renders_offline(repo: Path, tmp_path: Path) -> None:
    """The project's plot page inlines vega (.dvc/plots/offline.html); DVC's own loads it from a CDN."""
    plots = json.loads(_dvc(repo, "plots", "show", "--json").stdout)["data"]
    vega = [k for k, v in plots.items() if any(r.get("type") == "vega" for r in v)]
    assert len(vega) >= len(POLICIES) + 1, sorted(plots)  # a loss curve per policy, the report's success
    _dvc(repo, "plots", "show", "-o", str(tmp_path / "offline"))
    assert _rendered_plots(tmp_path / "offline" / "index.html", tmp_path / "p1") == len(vega)
    from dvc_render.html import PAGE_HTML

    (tmp_path / "cdn.html").write_text(PAGE_HTML)
    _dvc(repo, "plots", "show", "-o", str(tmp_path / "cdn"), "--html-template", str(tmp_path / "cdn.html"))
    assert _rendered_plots(tmp_path / "cdn" / "index.html", tmp_path / "p2") == 0  # the test can fail


def test_a_dvc_remote_gives_a_fresh_clone_the_same_artefacts_and_nothing_to_rerun(repo: Path, tmp_path: Path) -> None:
    """dvc push to a local remote, git clone, dvc pull: byte-identical datasets and checkpoints."""
    import filecmp

    _dvc(repo, "remote", "add", "-d", "shared", str(tmp_path / "store"))
    _dvc(repo, "push")  # no target: the per-task pipelines are DVC projects of their own
    git(repo, "add", "-A")
    git(repo, "commit", "-qm", "tiny run")
    clone = tmp_path / "clone"
    git(tmp_path, "clone", "-q", str(repo), str(clone))
    _dvc(clone, "pull")
    params = yaml.safe_load((repo / "params.yaml").read_text())["paths"]
    folders = [params["dataset"], params["raw_dataset"], *(f"{params['checkpoints']}/{p}" for p in POLICIES)]
    for folder in folders:
        mine = sorted(p.relative_to(repo) for p in (repo / folder).rglob("*") if p.is_file())
        theirs = sorted(p.relative_to(clone) for p in (clone / folder).rglob("*") if p.is_file())
        assert mine and mine == theirs, folder
        assert all(filecmp.cmp(repo / f, clone / f, shallow=False) for f in mine), folder
    again = _dvc(clone, "repro", "dvc.yaml")
    assert "Running stage" not in again.stdout, again.stdout[-2000:]


def test_stage_runs_of_one_repro_share_a_group(repo: Path) -> None:
    from mlflow.tracking import MlflowClient

    client = MlflowClient(f"sqlite:///{repo / '.robo' / 'mlflow.db'}")
    runs = client.search_runs([client.get_experiment_by_name("robo").experiment_id])
    stages = {r.data.tags["robo.dvc_stage"] for r in runs}
    assert {"calibrate", "record", "validate", "annotate", "stats", "train@bc", "eval@vla", "report",
            "deploy@diffusion"} <= stages
    groups = {r.data.tags.get("robo.group") for r in runs}
    assert len(groups) == 1 and groups.pop().startswith("dvc-")


def test_second_repro_does_nothing_and_eval_param_reruns_only_eval(repo: Path) -> None:
    again = _dvc(repo, "repro")
    assert "Running stage" not in again.stdout
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["eval"]["episodes"] = 3
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    status = json.loads(_dvc(repo, "status", "dvc.yaml", "--json").stdout)
    assert set(status) == {f"eval@{p}" for p in POLICIES}
    rerun = _dvc(repo, "repro", "dvc.yaml").stdout
    ran = set(re.findall(r"Running stage '([^']+)'", rerun))
    assert ran == {*(f"eval@{p}" for p in POLICIES), "report"}, rerun[-2000:]


def readme_sweep() -> list[list[str]]:
    """The dvc commands of the docs' "The whole pipeline as DVC experiments" block, as argument lists."""
    import shlex

    text = (Path(__file__).resolve().parents[2] / "docs" / "concepts" / "configuration.md").read_text()
    block = text.split("### The whole pipeline as DVC experiments", 1)[1].split("\n\n", 3)[2]
    lines = block.replace("\\\n", " ").splitlines()
    return [shlex.split(line, comments=True) for line in lines if line.strip().startswith("dvc ")]


@pytest.mark.timeout(2400)  # four queued experiments, two at a time: 5-10 min on 2 cores
def test_the_readmes_sweep_runs_verbatim_and_shows_a_success_rate_per_experiment(repo: Path, tmp_path: Path) -> None:
    """The README's commands as written (tiny settings added through -S), then exp show, apply,
    branch and push to a bare git remote."""
    from mlflow.tracking import MlflowClient

    commands = readme_sweep()
    assert [c[:3] for c in commands] == [["dvc", "exp", "run"], ["dvc", "queue", "start"],
                                         ["dvc", "queue", "status"], ["dvc", "exp", "show"]], commands
    tiny = [a for o in TINY if not o.startswith("pipeline.") for a in ("-S", o)]
    _dvc(repo, *commands[0][1:], *tiny)
    _dvc(repo, *commands[1][1:])
    _wait_for_queue(repo, 4)
    rows = json.loads(_dvc(repo, "exp", "show", "--json").stdout)
    exps = [e for row in rows for e in (row.get("experiments") or [])]
    found = {}
    for exp in exps:
        data = exp["revs"][0]["data"]
        params = data["params"]["params.yaml"]["data"]
        (policy,) = params["pipeline"]["policies"]
        found[(policy, params["train"]["seed"])] = data["metrics"][f"reports/eval/{policy}/metrics.json"]["data"][
            "success_rate"]
        assert f"reports/train/{policy}/metrics.json" in data["metrics"]  # the training's figures too
    assert set(found) == {(p, s) for p in ("diffusion", "flow") for s in range(2)}, found
    assert all(0 <= v <= 1 for v in found.values())
    # the README's table: a figure, not DVC's "!" for a missing metric, in each experiment's row
    table = _dvc(repo, *commands[3][1:]).stdout
    rows = [r for r in table.splitlines() if "── " in r]  # the experiments, under their baseline
    assert len(rows) == 4 and all(re.search(r"\|\s*(0|1|0\.\d+)\s*\|", r) and "!" not in r for r in rows), table

    # The queue ran in temporary copies; their MLflow runs are in the project's own store.
    client = MlflowClient(f"sqlite:///{repo / '.robo' / 'mlflow.db'}")
    runs = client.search_runs([client.get_experiment_by_name("robo").experiment_id], "tags.`robo.dvc_exp` != ''")
    trains = [r for r in runs if r.data.tags.get("robo.stage") == "train"]
    assert {(r.data.tags["robo.dvc_stage"], r.data.params["train.seed"]) for r in trains} >= {
        ("train@diffusion", "1"), ("train@flow", "1")}  # seed 0 of diffusion may come from DVC's run cache
    groups = {r.data.tags["robo.group"] for r in runs}
    assert len(groups) == 1 and groups.pop().startswith("dvc-exp-")

    # apply, branch and push one experiment
    name = next(e["name"] for e in exps if e["revs"][0]["data"]["params"]["params.yaml"]["data"]["train"]["seed"] == 1
                and e["revs"][0]["data"]["params"]["params.yaml"]["data"]["pipeline"]["policies"] == ["flow"])
    # exits 0: the per-task pipelines' never-run outputs are in their own DVC projects, not this one's
    _dvc(repo, "exp", "apply", name)
    applied = yaml.safe_load((repo / "params.yaml").read_text())
    assert applied["train"]["seed"] == 1 and applied["pipeline"]["policies"] == ["flow"]
    metrics = json.loads((repo / "reports" / "eval" / "flow" / "metrics.json").read_text())
    assert metrics["success_rate"] == found[("flow", 1)]
    _dvc(repo, "exp", "branch", name, "flow-seed-1")
    shown = git(repo, "show", "flow-seed-1:params.yaml").stdout
    assert yaml.safe_load(shown)["train"]["seed"] == 1
    git(repo, "checkout", "-q", "--", ".")
    git(repo, "init", "-q", "--bare", str(tmp_path / "remote.git"))
    git(repo, "remote", "add", "shared", str(tmp_path / "remote.git"))
    _dvc(repo, "exp", "push", "shared", name)
    refs = git(tmp_path / "remote.git", "for-each-ref", "refs/exps").stdout
    assert name in refs, refs
