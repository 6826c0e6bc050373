"""The edit stage as docs/stages/edit.md tells users to insert it (between annotate and stats), run
with `dvc repro` on a git clone: a change to what it keeps reruns edit and stats, nothing upstream."""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml
from robo_testing import ROOT, clone_project, git, robo
from robo_testing import dvc as _dvc

UPSTREAM = ("calibrate", "record", "validate", "annotate")


def stanza() -> dict:
    """The edit and stats stages of the docs' yaml block."""
    text = (ROOT / "docs" / "stages" / "edit.md").read_text()
    block = re.search(r"```yaml\n(.*?)```", text, re.S).group(1)
    return yaml.safe_load(block)


def ran(out: str) -> set[str]:
    return set(re.findall(r"Running stage '([\w@-]+)'", out))


def test_the_documented_edit_stage_reruns_only_what_its_episodes_feed(tmp_path: Path) -> None:
    repo = clone_project(tmp_path / "repo")
    default = yaml.safe_load((repo / "dvc.yaml").read_text())
    stages = {k: default["stages"][k] for k in UPSTREAM}
    stages.update(stanza())  # the edit stage, and stats reading its output
    (repo / "dvc.yaml").write_text(yaml.safe_dump({"stages": stages}, sort_keys=False))

    def compose(delete: str) -> None:
        out = robo("compose", "record.episodes=4", "record.video_codec=h264", f"edit.delete={delete}", cwd=repo)
        assert out.returncode == 0, out.stderr

    compose("{episodes: [0]}")
    git(repo, "commit", "-qam", "the edit stage, as the docs show")
    first = _dvc(repo, "repro").stdout
    assert ran(first) == {*UPSTREAM, "edit", "stats"}, first[-3000:]
    params = yaml.safe_load((repo / "params.yaml").read_text())
    final = repo / params["paths"]["dataset"]
    info = json.loads((final / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 3
    record = json.loads((repo / params["paths"]["edited_dataset"] / "meta" / "robo_edit.json").read_text())
    assert [e["episode"] for e in record["episodes"]] == [1, 2, 3]

    compose("{episodes: [0, 1]}")
    second = _dvc(repo, "repro").stdout
    assert ran(second) == {"edit", "stats"}, second[-3000:]
    assert json.loads((final / "meta" / "info.json").read_text())["total_episodes"] == 2
    assert "didn't change" in second and all(f"Stage '{s}' didn't change" in second for s in UPSTREAM), second
