"""Schemas own types, meanings and checks; conf/ owns every value (no default lives twice)."""

from __future__ import annotations

import dataclasses
import re

import pytest
from omegaconf import OmegaConf
from robo_testing import ROOT, robo

from robo.config import compose, validate
from robo.config.schema import KINDS, Schema, all_schemas, defaults_of, drift, node_schema, param, stage_schemas
from robo.config.validate import check_node
from robo.errors import ConfigError


def conf_options() -> list[tuple[str, str]]:
    """(group, option) of every YAML file of every group under conf/ (experiments are global presets)."""
    out = []
    for folder in sorted(p for p in (ROOT / "conf").iterdir() if p.is_dir() and p.name != "experiment"):
        out += [(folder.name, f.stem) for f in sorted(folder.glob("*.yaml"))]
    return out


def test_no_schema_field_carries_a_default():
    """A default in a dataclass would be a second home for a value conf/ already holds."""
    with_defaults = {where: sorted(defaults_of(schema)) for where, schema in all_schemas().items()
                     if defaults_of(schema)}
    assert not with_defaults, f"schema fields with defaults (put the value in conf/ instead): {with_defaults}"
    assert len(all_schemas()) >= 20  # every kind's plugins and every stage node were found


@pytest.mark.parametrize(("group", "option"), conf_options())
def test_every_conf_option_gives_every_field_a_value_and_agrees_with_its_schema(group, option):
    cfg = compose([f"{group}={option}"], root=ROOT)
    node = cfg[group]
    schema = node_schema(group, node)
    assert schema is not None, f"conf/{group}/{option}.yaml: no schema"
    check_node(group, node, schema)  # unknown keys, wrong types, missing values, the schema's checks
    assert drift(schema, OmegaConf.to_container(node, resolve=True)) == {}


def test_drift_check_finds_a_default_that_differs_from_conf():
    """The check the test above runs, on the three cases the first version drifted on."""

    @dataclasses.dataclass
    class Old(Schema):
        steps: int = 2000
        episodes: int = 20
        goal_jitter: list = dataclasses.field(default_factory=lambda: [0.03, 0.01])

    assert drift(Old, {"steps": 1500, "episodes": 100, "goal_jitter": [0.0, 0.0]}) == {
        "steps": (2000, 1500), "episodes": (20, 100), "goal_jitter": ([0.03, 0.01], [0.0, 0.0])}
    assert drift(Old, {"steps": 2000, "episodes": 20, "goal_jitter": [0.03, 0.01]}) == {}


def test_a_yaml_that_leaves_a_field_out_fails_naming_it(tmp_path):
    import shutil

    shutil.copytree(ROOT / "conf", tmp_path / "conf")
    path = tmp_path / "conf" / "train" / "default.yaml"
    path.write_text("\n".join(line for line in path.read_text().splitlines() if not line.startswith("grad_clip")))
    with pytest.raises(ConfigError, match=r"train\.grad_clip has no value.*conf/train/"):
        validate(compose([], root=tmp_path))


def test_each_stage_schema_is_its_own_node():
    assert set(stage_schemas()) == {"annotate", "calibrate", "deploy", "edit", "eval", "import", "record", "report",
                                    "stats", "train", "validate"}
    assert set(KINDS) == {"env", "robot", "teleop", "policy"}


@pytest.mark.parametrize("override", ["policy.horizon=10", "policy.n_action_steps=40", "policy.prediction_type=noise",
                                      "policy=act policy.n_obs_steps=2", "train.betas=[0.9]", "eval.episodes=0"])
def test_config_time_checks_reject_before_any_work(override, tmp_path):
    """What used to fail only once the dataset was loaded (e.g. the U-Net's downsampling) fails at compose."""
    out = robo("train", "--cfg", *override.split(), cwd=ROOT)
    assert out.returncode == 2, out.stdout
    line = out.stderr.strip()
    assert len(line.splitlines()) == 1 and override.split()[-1].split("=")[0] in line, line
    assert robo("compose", *override.split(), "-o", str(tmp_path / "p.yaml"), cwd=ROOT).returncode == 2


def test_train_help_lists_the_policy_and_train_parameters():
    out = robo("train", "--help", cwd=ROOT)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "policy=diffusion" in text and "act_gpu" in text  # the choice and the options
    for key, kind, value, doc in [("policy.horizon", "int", "16", "actions predicted per chunk"),
                                  ("policy.vision.crop", "list[int] | null", "null", "random crop"),
                                  ("train.steps", "int", "1500", "optimiser steps"),
                                  ("train.lr", "float | null", "null", "the policy's lr")]:
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(key + " "))
        assert kind in line and line.rstrip().endswith(f"= {value}"), line
        following = text.split(line, 1)[1].splitlines()[1]
        assert doc in following, following
    assert "record.episodes" not in text  # only the nodes `train` reads


def test_pipeline_policies_need_their_presets():
    with pytest.raises(ConfigError, match=r"pipeline.policies names 'mine'.*policies.mine"):
        validate(compose(["pipeline.policies=[bc,mine]"], root=ROOT))


def test_a_parameter_file_deploys_only_policies_it_trains(tmp_path):
    cfg = compose(["pipeline.policies=[bc,flow]"], root=ROOT)
    assert list(validate(cfg).pipeline.deployed) == ["vla"]  # one stage's own run ignores the deploy list
    OmegaConf.save(cfg, tmp_path / "params.yaml")  # what `dvc exp run -S pipeline.policies=[bc,flow]` leaves
    out = robo("calibrate", "--params", str(tmp_path / "params.yaml"), "tracking.enabled=false", cwd=ROOT)
    assert out.returncode != 0 and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert re.search(r"params.yaml: pipeline.deployed names 'vla' but pipeline.policies=\['bc', 'flow'\].*"
                     r"pipeline.deployed=\[\]", out.stderr), out.stderr
    bad = robo("compose", "pipeline.policies=[bc,flow]", "-o", str(tmp_path / "p.yaml"), cwd=ROOT)
    assert bad.returncode != 0 and "pipeline.deployed names 'vla'" in bad.stderr
    ok = robo("compose", "pipeline.policies=[bc,flow]", "pipeline.deployed=[flow]", "-o", str(tmp_path / "p.yaml"),
              cwd=ROOT)
    assert ok.returncode == 0, ok.stderr


def test_param_metadata_checks():
    @dataclasses.dataclass
    class Probe(Schema):
        mode: str = param("a mode", choices=("a", "b"))
        n: int = param("a count", min=1)

    Probe(mode="a", n=1)
    with pytest.raises(ValueError, match="mode"):
        Probe(mode="c", n=1)
    with pytest.raises(ValueError, match="n"):
        Probe(mode="a", n=0)


def test_library_entries_are_named_after_their_verb():
    """Each stage's run() calls a library function named after the verb (eval: evaluate, import: import_dataset)."""
    import inspect

    from stages import stages

    for name, stage in stages().items():
        source = inspect.getsource(stage.fn)
        # a stage with actions (deploy serve | run | bench) has one entry per action
        for verb in stage.actions or [{"eval": "evaluate", "import": "import_dataset"}.get(name, name)]:
            assert f"import {verb}" in source or f" {verb}(" in source, (name, verb)


@pytest.mark.parametrize(("override", "key"), [
    ("robot.id=../outside", "robot.id"), ("robot.id=a/b", "robot.id"), ("robot.id=..", "robot.id"),
    ("annotate.templates=['{x.__class__}']", "annotate.templates"),
    ("annotate.templates=['{side[0]}']", "annotate.templates"),
    ("annotate.templates=['{side!r}']", "annotate.templates"),
    ("env.instructions=['go {side.x}']", "env.instructions")])
def test_identifiers_and_templates_are_checked_before_they_reach_a_path_or_an_object(override, key):
    out = robo("calibrate", "--cfg", override, cwd=ROOT)
    assert out.returncode == 2 and key in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert robo("calibrate", "--cfg", "robot.id=arm-2.left_A", cwd=ROOT).returncode == 0
