"""dvc.yaml agrees with the stages: same parameter nodes, paths only through ${paths.*}."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest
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


PIPELINES = {"pick_place": "pick_place", "language": "pick_place_multi", "language_oracle": "pick_place_multi",
             "aloha": "aloha_transfer_cube", "metaworld": "metaworld"}  # folder -> its task


@pytest.mark.parametrize("name", sorted(PIPELINES))
def test_task_pipelines_are_generated_from_the_default_one(name: str) -> None:
    from robo.config.pipelines import render

    text = render(ROOT, name)
    assert (ROOT / "pipelines" / name / "dvc.yaml").read_text() == text
    # eval draws the overlay picture for obstacle only: these DAGs must not expect one
    assert "overlay.png" not in text and "episodes.jsonl" in text


@pytest.mark.parametrize("name", sorted(PIPELINES))
def test_task_pipeline_params_are_fresh(tmp_path: Path, name: str) -> None:
    from robo.config.compose import write_params

    assert sorted(p.name for p in (ROOT / "pipelines").iterdir() if p.is_dir()) == sorted(PIPELINES)
    fresh = tmp_path / "params.yaml"
    write_params(fresh, [f"+experiment={name}_cpu"], ROOT)
    assert (ROOT / "pipelines" / name / "params.yaml").read_text() == fresh.read_text()
    assert yaml.safe_load(fresh.read_text())["env"]["name"] == PIPELINES[name]


def test_language_pipeline_compares_vla_with_its_controls_from_the_cameras() -> None:
    params = yaml.safe_load((ROOT / "pipelines" / "language" / "params.yaml").read_text())
    assert params["pipeline"]["policies"] == ["vla", "vla_blind", "flow_task_id"]
    words = params["policies"]["flow_task_id"]["task_words"]
    assert words == [*params["env"]["objects"], *params["env"]["targets"]]
    assert params["policies"]["flow_task_id"]["name"] == "flow"
    assert set(params["eval"]["ablations"]) == {"blank", "swap"}
    # the controls on equal terms: vla told nothing is vla but for that; the task-id flow at vla's lr and steps
    vla, blind, task_id = (params["policies"][p] for p in ("vla", "vla_blind", "flow_task_id"))
    assert blind["blind"] and not vla["blind"] and {**blind, "blind": False} == vla
    assert task_id["lr"] == vla["lr"] and task_id["steps_factor"] == vla["steps_factor"] == 1.0
    assert task_id["horizon"] == vla["horizon"] and task_id["vision"] == vla["vision"]
    # what a robot has: its cameras and joints; the simulator's object poses are neither recorded nor read
    assert params["env"]["environment_state"] is False
    policies = params["pipeline"]["policies"]
    assert all(params["policies"][p]["cameras"] is None for p in policies)
    assert not any(params["policies"][p]["environment_state"] for p in policies)
    vla = params["policies"]["vla"]
    assert vla["instruction_tokens"] and not (vla["entity_tokens"] or vla["entity_grounding"]
                                              or vla["grounding_contrast"])
    assert params["paths"]["root"] == "pipelines/language/data"


def test_the_oracle_language_preset_is_the_language_one_reading_the_simulators_poses() -> None:
    cams = yaml.safe_load((ROOT / "pipelines" / "language" / "params.yaml").read_text())
    poses = yaml.safe_load((ROOT / "pipelines" / "language_oracle" / "params.yaml").read_text())
    assert poses["env"]["environment_state"] is True
    # every policy asks for the oracle by name and reads no camera: the comparison is of how each is told the task
    assert all(poses["policies"][p]["environment_state"] for p in poses["pipeline"]["policies"])
    assert [poses["policies"][p]["cameras"] for p in ("vla", "flow_task_id", "flow")] == [[], [], []]
    assert poses["policies"]["vla"]["entity_grounding"] and poses["record"]["instructions_per_scene"] == 3
    assert poses["policies"]["vla"]["grounding_contrast"] and not poses["policies"]["vla"]["instruction_tokens"]
    # the swapped-instruction target (>= 90% followed) on as many episodes as the main figures
    assert poses["eval"]["ablation_episodes"] == poses["eval"]["episodes"] == 50
    assert poses["paths"]["root"] == "pipelines/language_oracle/data"
    # the same task, chunks and training budget as the camera preset
    assert poses["pipeline"]["policies"] == ["vla", "flow_task_id", "flow"]  # the controls of its runs
    assert cams["env"]["instructions"] == poses["env"]["instructions"]
    assert cams["train"]["steps"] == poses["train"]["steps"]
    assert cams["policies"]["vla"]["horizon"] == poses["policies"]["vla"]["horizon"] == 32


# Code that cannot change what a stage computes: output formatting, tracking, errors, writer locks,
# finding the project, composing and checking the config (its values are DVC params already).
NOT_RESULTS = {"robo/console.py", "robo/tracking.py", "robo/errors.py", "robo/project.py", "robo/registry.py",
               "robo/lock.py", "robo/stage.py", "robo/config", "robo/lineage.py", "robo/__init__.py", "robo/cli.py",
               "robo/__main__.py"}


PLUGIN_PACKAGES = {"robo.env", "robo.robot", "robo.teleop", "robo.policy"}


def _imports(path: Path) -> set[str]:
    """Every robo module a file imports, at the top or inside functions."""
    import ast

    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return {m for m in found if m.split(".")[0] == "robo"}


def _file(module: str) -> Path | None:
    base = ROOT / Path(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _unit(path: Path) -> str:
    """The dependency a module falls under: its top-level package folder, or the module file."""
    rel = path.relative_to(ROOT).parts
    return "/".join(rel[:2]) if len(rel) > 2 or rel[1] in ("__init__.py",) else "/".join(rel)


def code_units(stage: str) -> set[str]:
    todo, seen, units = [ROOT / "stages" / f"{stage}.py"], set(), set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for module in _imports(path):
            found = _file(module)
            if found is not None:
                units.add(_unit(found))
                todo.append(found)
                if module in PLUGIN_PACKAGES:  # its plugins load by name at run time
                    todo += [p for p in found.parent.glob("*/*.py")]
    return units - NOT_RESULTS


def test_each_stage_depends_on_all_the_code_it_runs() -> None:
    """Walks what each stage module imports (lazily too): every robo package it reaches must be a
    dep of its DVC stage, so a fix in that code reruns the stage."""
    for name, spec in _stages().items():
        body = spec.get("do", spec)
        deps = {d for d in body.get("deps", []) if not d.startswith("${")}
        need = code_units(name) | {f"stages/{name}.py"}
        missing = {u for u in need if not any(u == d or u.startswith(d.rstrip("/") + "/") for d in deps)}
        assert not missing, f"dvc.yaml stage {name} misses deps {sorted(missing)}"


def test_each_stage_declares_the_paths_its_dvc_outputs_are() -> None:
    """A sweep gives each job its own copy of the paths a stage declares it writes: they must be
    the paths dvc.yaml tracks as its outputs (through the cmd's own `paths.x=...` overrides)."""
    from stages import stages

    for name, spec in _stages().items():
        body = spec.get("do", spec)
        overrides = dict(re.findall(r"paths\.(\w+)=\$\{paths\.(\w+)\}", body["cmd"]))
        by_source = {src: key for key, src in overrides.items()}
        written = set()
        for kind in ("outs", "metrics", "plots"):
            for entry in body.get(kind, []):
                path = entry if isinstance(entry, str) else next(iter(entry))
                for ref in re.findall(r"\$\{paths\.(\w+)\}", path):
                    written.add(by_source.get(ref, ref))
        assert written == set(stages()[name].outputs), (name, written, stages()[name].outputs)


# deps that only order the DAG: annotate runs after validate passes, and does not read its report
ORDER_ONLY = {("annotate", "validation")}


def test_each_stage_declares_the_paths_its_dvc_deps_are() -> None:
    """A stage's run records the hashes of the paths it declares it reads (lineage): they must be
    the paths dvc.yaml tracks as its data dependencies."""
    from stages import stages

    for name, spec in _stages().items():
        body = spec.get("do", spec)
        overrides = dict(re.findall(r"paths\.(\w+)=\$\{paths\.(\w+)\}", body["cmd"]))
        by_source = {src: key for key, src in overrides.items()}
        refs = [ref for dep in body.get("deps", []) for ref in re.findall(r"\$\{paths\.(\w+)\}", dep)]
        read = {by_source.get(ref, ref) for ref in refs}
        read -= {key for stage, key in ORDER_ONLY if stage == name}
        assert read == set(stages()[name].inputs), (name, read, stages()[name].inputs)
