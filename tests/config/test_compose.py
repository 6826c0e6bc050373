"""The config spine: composition, overrides, --cfg, --params, schema errors, robo compose."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf
from omegaconf.errors import ConfigAttributeError, ReadonlyConfigError
from robo_testing import robo

from robo.config.compose import compose, load_params
from robo.config.validate import validate
from robo.errors import ConfigError
from robo.stage import Stage
from stages import stages


def test_help_lists_every_stage(project: Path) -> None:
    out = robo("--help", cwd=project)
    assert out.returncode == 0
    names = ["annotate", "calibrate", "deploy", "edit", "eval", "import", "record", "report", "stats", "train",
             "validate"]
    for name in names:
        assert f"\n  {name} " in out.stdout, name
    assert list(stages()) == names  # found in stages/, no list to keep


def test_cfg_prints_resolved_yaml_with_choice(project: Path) -> None:
    out = robo("train", "--cfg", "policy=act", "train.steps=7", cwd=project)
    assert out.returncode == 0, out.stderr
    cfg = yaml.safe_load(out.stdout)
    assert cfg["policy"]["name"] == "act"
    assert cfg["train"]["steps"] == 7
    assert cfg["paths"]["checkpoint"].endswith("/act")  # interpolation resolved


def test_unknown_choice_lists_valid_ones(project: Path) -> None:
    out = robo("train", "--cfg", "policy=difusion", cwd=project)
    assert out.returncode != 0
    line = out.stderr.strip()
    assert len(line.splitlines()) == 1
    assert "policy=difusion" in line and "diffusion" in line and "bc" in line and "flow" in line


def test_misspelt_key_names_the_right_one(project: Path) -> None:
    out = robo("train", "--cfg", "train.bach_size=8", cwd=project)
    assert out.returncode != 0
    assert "train.batch_size" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_wrong_type_names_key(project: Path) -> None:
    out = robo("train", "--cfg", "train.steps=many", cwd=project)
    assert out.returncode != 0
    assert "train.steps" in out.stderr


def test_misspelt_key_in_a_yaml_file_fails_before_work(project: Path) -> None:
    path = project / "conf" / "train" / "default.yaml"
    path.write_text(path.read_text() + "bach_size: 3\n")
    with pytest.raises(ConfigError, match=r"train\.bach_size.*train\.batch_size"):
        validate(compose([], root=project))
    out = robo("train", "--cfg", cwd=project)
    assert out.returncode != 0 and "train.batch_size" in out.stderr


def test_unknown_top_level_node(project: Path) -> None:
    with pytest.raises(ConfigError, match="trian"):
        validate(compose(["+trian={steps: 3}"], root=project))


def test_params_file_is_read_instead_of_composing(project: Path, tmp_path: Path) -> None:
    data = yaml.safe_load((project / "params.yaml").read_text())
    data["train"]["steps"] = 123
    params = tmp_path / "p.yaml"
    params.write_text(yaml.safe_dump(data))
    out = robo("train", "--params", str(params), "--cfg", cwd=project)
    assert out.returncode == 0, out.stderr
    assert yaml.safe_load(out.stdout)["train"]["steps"] == 123
    # a group override under --params picks the preset composed under policies.*
    out = robo("train", "--params", str(params), "--cfg", "policy=bc", "train.batch_size=4", cwd=project)
    cfg = yaml.safe_load(out.stdout)
    assert cfg["policy"]["name"] == "bc" and cfg["train"]["batch_size"] == 4
    bad = robo("train", "--params", str(params), "--cfg", "train.bach_size=4", cwd=project)
    assert bad.returncode != 0 and "train.batch_size" in bad.stderr
    missing = robo("train", "--params", str(tmp_path / "nope.yaml"), cwd=project)
    assert missing.returncode != 0 and "nope.yaml" in missing.stderr


def test_load_params_typed_values(project: Path) -> None:
    cfg = validate(load_params(project / "params.yaml", ["train.steps=9", "tracking.uri=null"]))
    assert cfg.train.steps == 9 and cfg.tracking.uri is None


def test_an_override_of_a_key_the_params_file_predates_says_recompose(project: Path, tmp_path: Path) -> None:
    old = yaml.safe_load((project / "params.yaml").read_text())
    del old["train"]["val_episodes"]  # as a file composed before robo had the key
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(old))
    with pytest.raises(ConfigError, match=r"params.yaml has no train.val_episodes: it was composed before robo had "
                                          r"that key; recompose it"):
        load_params(tmp_path / "params.yaml", ["train.val_episodes=5"])
    with pytest.raises(ConfigError, match=r"unknown key train.val_episode in .* \(did you mean train.val_episodes\?\)"):
        load_params(project / "params.yaml", ["train.val_episode=5"])


def test_a_presets_values_reach_the_selected_policy_whatever_the_order(project: Path) -> None:
    # how benchmarks/seeds.py calls the stages: `policy=vla` first, then the user's policies.vla.* values
    params = project / "params.yaml"
    for order in (["policy=vla", "policies.vla.film=true"], ["policies.vla.film=true", "policy=vla"]):
        cfg = load_params(params, [*order, "policy.lr=0.01"])
        assert cfg.policy.name == "vla" and cfg.policy.film is True and cfg.policy.lr == 0.01, order
    cfg = load_params(params, ["policy.lr=0.01", "policy=vla"])
    assert cfg.policy.lr == 0.01  # a value of the selected node is not undone by the selection
    assert load_params(params, ["policy=vla"]).policy.film is False


def test_stage_view_hides_undeclared_nodes(project: Path) -> None:
    cfg = validate(compose([], root=project))
    stage = Stage("probe", "probe", params=["train"])
    view = stage.view(cfg)
    assert view.train.steps == cfg.train.steps and view.paths.dataset == cfg.paths.dataset
    with pytest.raises(ConfigAttributeError):
        _ = view.policy
    with pytest.raises(ReadonlyConfigError):
        view.train.steps = 1  # read-only: a stage cannot change its own parameters


def test_compose_check_passes_then_fails_after_edit(project: Path) -> None:
    out = robo("compose", "--check", cwd=project)
    assert out.returncode == 0, out.stderr
    path = project / "conf" / "train" / "default.yaml"
    text = path.read_text()
    assert re.search(r"^steps: \d+", text, re.M)
    path.write_text(re.sub(r"^steps: \d+", "steps: 1999", text, flags=re.M))
    out = robo("compose", "--check", cwd=project)
    assert out.returncode != 0 and "stale" in out.stderr
    assert robo("compose", cwd=project).returncode == 0
    assert robo("compose", "--check", cwd=project).returncode == 0
    assert OmegaConf.load(project / "params.yaml").train.steps == 1999


def test_committed_params_yaml_is_fresh() -> None:
    root = Path(__file__).resolve().parents[2]
    out = robo("compose", "--check", cwd=root)
    assert out.returncode == 0, out.stderr


def test_no_executing_resolvers_in_conf() -> None:
    root = Path(__file__).resolve().parents[2]
    for path in (root / "conf").rglob("*.yaml"):
        text = path.read_text()
        assert "${now:" not in text and "${eval:" not in text and "_target_" not in text, path
