"""Compose conf/ with Hydra exactly as DVC's Hydra integration does, and read params files."""

from __future__ import annotations

import dataclasses
import re
import typing
from pathlib import Path
from typing import Any

import yaml
from omegaconf import DictConfig, OmegaConf

from robo.errors import ConfigError
from robo.project import CONFIG_NAME, conf_dir, find_root
from robo.registry import suggest

PARAMS_FILE = "params.yaml"


def _hydra_error(exc: Exception, overrides: list[str]) -> ConfigError:
    """Turn Hydra's multi-line composition errors into one line naming the key or choice."""
    from hydra.errors import MissingConfigException

    if isinstance(exc, MissingConfigException):
        missing = exc.missing_cfg_file or ""
        group, _, choice = missing.partition("/")
        options = sorted(exc.options or [])
        if group and options:
            hint = suggest(choice, options)
            valid = ", ".join(options)
            near = f"{hint.strip()[:-1]}; " if "did you mean" in hint else "("
            return ConfigError(f"unknown choice {group}={choice} {near}valid: {valid})")
    text = str(exc)
    cause = str(exc.__cause__ or "")
    m = re.search(r"Could not override '([^']+)'", text) or re.search(
        r"Could not append to config\. An item is already at '([^']+)'", text
    )
    if m and "not in struct" in (cause + text):
        from robo.secrets import is_secret, refuse_as_config

        if is_secret(m.group(1)):
            return refuse_as_config(m.group(1))
        return ConfigError(f"unknown key {m.group(1)}{suggest_key(m.group(1))}")
    m = re.search(r"Could not load '([^']+)'", text)
    if m:
        return ConfigError(f"cannot load config '{m.group(1)}' under conf/: {text.splitlines()[0]}")
    first = " ".join(line.strip() for line in (text + " " + cause).splitlines() if line.strip())
    return ConfigError(f"invalid overrides {' '.join(overrides)}: {first}")


def _not_in_file(key: str, path: Path) -> ConfigError:
    from robo.secrets import is_secret, refuse_as_config

    if is_secret(key):
        return refuse_as_config(key)
    hint = suggest_key(key)
    if hint == f" (did you mean {key}?)":  # a key robo knows that the file predates
        return ConfigError(f"{path} has no {key}: it was composed before robo had that key; "
                           f"recompose it (robo compose ... -o {path})")
    return ConfigError(f"unknown key {key} in {path}{hint}")


def suggest_key(full_key: str) -> str:
    """' (did you mean train.batch_size?)' from the schema(s) of the node the key falls in."""
    from robo.config.schema import KINDS, PRESET_NODES, node_schema, registry, root_nodes

    parts = full_key.split(".")
    root = PRESET_NODES.get(parts[0], parts[0])
    if root in KINDS:
        reg = registry(root)
        tables = [reg.config(n) for n in reg.names()]
        if parts[0] in PRESET_NODES:
            parts = parts[1:]  # policies.<preset>.key
    else:
        schema = node_schema(root)
        if schema is None:
            return suggest(parts[0], [*root_nodes(), *PRESET_NODES])
        tables = [schema]
    fields: set[str] = set()
    for dc in tables:
        for part in parts[1:-1]:
            kind = typing.get_type_hints(dc).get(part)
            dc = kind if dataclasses.is_dataclass(kind) else None
            if dc is None:
                break
        if dc is not None and dataclasses.is_dataclass(dc):
            fields |= {x.name for x in dataclasses.fields(dc)}
    if not fields:
        return ""
    prefix = ".".join(full_key.split(".")[:-1])
    hint = suggest(parts[-1], sorted(fields))
    if "did you mean" in hint:
        return f" (did you mean {prefix}.{hint.split(chr(39))[1]}?)"
    return f" (valid keys under {prefix}: {', '.join(sorted(fields))})"


def compose(overrides: list[str] | None = None, root: Path | None = None) -> DictConfig:
    """Compose conf/config.yaml with Hydra overrides and resolve interpolations (not validated)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    overrides = list(overrides or [])
    try:
        with initialize_config_dir(str(conf_dir(root)), version_base=None):
            cfg = hydra_compose(config_name=CONFIG_NAME, overrides=overrides)
        OmegaConf.resolve(cfg)
    except (HydraException, OmegaConfBaseException) as exc:
        raise _hydra_error(exc, overrides) from None
    return cfg


def write_params(output: Path, overrides: list[str] | None = None, root: Path | None = None) -> None:
    """Write the composed config the way `dvc exp run` does, with DVC's own function."""
    from dvc.utils.hydra import compose_and_dump
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    root = root or find_root()
    overrides = list(overrides or [])
    try:
        compose_and_dump(output, str(conf_dir(root)), None, CONFIG_NAME, str(root), overrides)
    except (HydraException, OmegaConfBaseException) as exc:
        raise _hydra_error(exc, overrides) from None


def render_params(overrides: list[str] | None = None, root: Path | None = None) -> str:
    """The text `robo compose` would write, without touching params.yaml."""
    return OmegaConf.to_yaml(compose(overrides, root))


def load_params(path: Path, overrides: list[str] | None = None) -> DictConfig:
    """Read an already-composed parameter file (how DVC calls stages) and apply dotted overrides.

    A group override such as `policy=bc` selects the preset composed under `policies.bc`,
    which is how the comparison pipeline trains each policy from one params.yaml.
    """
    from robo.config.schema import PRESET_NODES

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"parameter file {path} not found: run `robo compose` to write it")
    try:
        cfg = OmegaConf.load(path)
    except Exception as exc:  # noqa: BLE001 - yaml errors carry multi-line context
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(cfg, DictConfig):
        raise ConfigError(f"{path}: expected a mapping of config nodes at the top level")
    from robo.config.validate import check_deployed

    check_deployed(cfg, str(path))  # the file as DVC wrote it; a stage's own overrides may narrow the lists
    parsed = []
    for item in overrides or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"override '{item}' is not key=value")
        parsed.append((item, key, value))
    plurals = {v: k for k, v in PRESET_NODES.items()}
    chosen = {key for _, key, _ in parsed if key in plurals}
    # Whatever the order on the command line: the presets' own values first (policies.vla.film=true),
    # then the selection (policy=vla copies policies.vla), then values of the selected node (policy.lr=...).
    under = lambda key: key.split(".", 1)[0] in chosen and "." in key  # noqa: E731
    ordered = ([o for o in parsed if o[1] not in chosen and not under(o[1])] + [o for o in parsed if o[1] in chosen]
               + [o for o in parsed if under(o[1])])
    for item, key, value in ordered:
        plural = plurals.get(key)
        if plural is not None:
            presets = cfg.get(plural) or {}
            if value not in presets:
                raise ConfigError(
                    f"{path}: no preset {plural}.{value} for override {item}{suggest(value, list(presets))}"
                )
            cfg[key] = presets[value]
            continue
        node = cfg
        parts = key.split(".")
        for part in parts[:-1]:
            if part not in node:
                raise _not_in_file(key, path)
            node = node[part]
        if parts[-1] not in node:
            raise _not_in_file(key, path)
        node[parts[-1]] = yaml.safe_load(value) if value != "" else ""
    OmegaConf.resolve(cfg)
    return cfg


def preset(group: str, option: str | None = None, root: Path | None = None, **values) -> Any:
    """The typed config of one node as conf/ composes it, with some values changed:
    `preset("policy", "act", horizon=8, vision={"channels": [8, 16]})`. For library users and
    tests: values come from conf/, so nothing in Python repeats them."""
    from robo.config.schema import KINDS, node_schema
    from robo.config.validate import check_node, typed

    cfg = compose([f"{group}={option}"] if option else [], root)
    if group not in cfg:
        raise ConfigError(f"no config node {group!r}{suggest(group, list(cfg))}")
    node = OmegaConf.merge(cfg[group], values) if values else cfg[group]
    schema = node_schema(group, node)
    if schema is None and group in KINDS:
        raise ConfigError(f"{group} node has no `name`")
    return typed(check_node(group, node, schema))
