"""dvc.yaml agrees with the stages: same parameter nodes, paths only through ${paths.*}."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def _stages() -> dict:
    return yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]


def test_each_dvc_stage_lists_exactly_the_nodes_its_robo_stage_reads() -> None:
    for name, spec in _stages().items():
        body = spec.get("do", spec)
        stage = importlib.import_module(f"stages.{name}").stage
        declared = [p.replace("policies.${item}", "policy") for p in body.get("params", [])]
        assert sorted(declared) == sorted(stage.params), name
        assert body["cmd"].split()[:3] == ["robo", name, "--params"], name


def test_paths_are_never_written_twice() -> None:
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    literal = {v for k, v in params["paths"].items()}
    text = (ROOT / "dvc.yaml").read_text()
    for value in literal:
        assert not re.search(rf"(?<![\w/$]){re.escape(value)}(?![\w])", text), value


def test_pick_place_pipeline_is_generated_from_the_default_one() -> None:
    from robo.config.pipelines import render

    text = render(ROOT, "pick_place")
    assert (ROOT / "pipelines" / "pick_place" / "dvc.yaml").read_text() == text
    # eval draws the overlay picture for obstacle only: the pick_place DAG must not expect one
    assert "overlay.png" not in text and "episodes.jsonl" in text


def test_pick_place_params_are_fresh(tmp_path: Path) -> None:
    from robo.config.compose import write_params

    fresh = tmp_path / "params.yaml"
    write_params(fresh, ["+experiment=pick_place_cpu"], ROOT)
    assert (ROOT / "pipelines" / "pick_place" / "params.yaml").read_text() == fresh.read_text()
    assert yaml.safe_load(fresh.read_text())["env"]["name"] == "pick_place"
