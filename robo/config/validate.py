"""Validate a composed config against the schemas, with one-line errors; typed views of nodes."""

from __future__ import annotations

import dataclasses
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException, ValidationError

from robo.config.schema import PRESET_NODES, Invalid, node_schema, root_nodes
from robo.errors import ConfigError, RoboError
from robo.registry import suggest


def _fields(dc: Any) -> list[str]:
    return [f.name for f in dataclasses.fields(dc)]


def _where(key: str) -> str:
    group = PRESET_NODES.get(key.split(".")[0], key.split(".")[0])
    return f"conf/{group}/"


def check_node(key: str, value: Any, schema: type | None) -> DictConfig:
    """The node merged onto its schema: unknown keys, wrong types, missing values and the
    schema's own checks are ConfigErrors naming the key."""
    if schema is None:
        raise ConfigError(f"config node {key} needs a `name` (the plugin to use)")
    if not isinstance(value, DictConfig):
        raise ConfigError(f"config node {key} must be a mapping, got {type(value).__name__}")
    try:
        typed = OmegaConf.merge(OmegaConf.structured(schema), value)
    except ConfigKeyError as exc:
        full = f"{key}.{exc.full_key}" if exc.full_key else key
        from robo.secrets import is_secret, refuse_as_config

        if is_secret(full):
            raise refuse_as_config(full) from None
        parent = exc.object_type if dataclasses.is_dataclass(exc.object_type) else schema
        hint = suggest(str(exc.key), _fields(parent))
        if "did you mean" in hint:
            hint = f" (did you mean {full.rsplit('.', 1)[0]}.{hint.split(chr(39))[1]}?)"
        raise ConfigError(f"unknown key {full}{hint}") from None
    except ValidationError as exc:
        full = f"{key}.{exc.full_key}" if exc.full_key else key
        raise ConfigError(f"bad value for {full}: {str(exc).splitlines()[0]}") from None
    except OmegaConfBaseException as exc:
        raise ConfigError(f"invalid config node {key}: {str(exc).splitlines()[0]}") from None
    missing = sorted(OmegaConf.missing_keys(typed))
    if missing:
        raise ConfigError(f"{key}.{missing[0]} has no value: every value lives in conf/; set it in "
                          f"the YAML under {_where(key)}")
    _check(key, typed)
    return typed


def _check(key: str, typed: DictConfig) -> None:
    """The schema's checks (Schema.__post_init__), nested nodes first so that an error names its full key."""
    for name, child in typed.items():
        if isinstance(child, DictConfig) and dataclasses.is_dataclass(OmegaConf.get_type(child)):
            _check(f"{key}.{name}", child)
    try:
        OmegaConf.to_object(typed)
    except Invalid as exc:
        bad = OmegaConf.select(typed, exc.key, default=None)
        raise ConfigError(f"bad value {key}.{exc.key}={bad}: {exc.message}") from None


def validate(cfg: DictConfig) -> DictConfig:
    """The typed config; ConfigError naming the first bad key, type, value or choice."""
    nodes = root_nodes()
    known = [*nodes, *PRESET_NODES]
    for key in cfg:
        if key not in known:
            raise ConfigError(f"unknown config node '{key}'{suggest(str(key), known)}")
    missing = [k for k in nodes if k not in cfg]
    if missing:
        raise ConfigError(f"config is missing node(s) {', '.join(missing)}: check conf/config.yaml defaults")
    out: dict[str, Any] = {}
    for key in cfg:
        value = cfg[key]
        try:
            if key in PRESET_NODES:
                out[key] = {name: check_node(f"{key}.{name}", sub, node_schema(key, sub))
                            for name, sub in value.items()}
            else:
                out[key] = check_node(str(key), value, node_schema(str(key), value))
        except RoboError as exc:  # an unknown plugin name
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"{key}.name: {exc}") from None
    typed = OmegaConf.create(out)
    OmegaConf.set_struct(typed, True)
    _check_pipeline(typed)
    return typed


def _check_pipeline(cfg: DictConfig) -> None:
    """Every policy the pipeline compares needs its preset under `policies`."""
    presets = list(cfg.get("policies") or {})
    for name in cfg.pipeline.policies:
        if name not in presets:
            raise ConfigError(f"pipeline.policies names '{name}' but there is no preset policies.{name}: add "
                              f"`- policy@policies.{name}: <conf/policy option>` to conf/config.yaml's defaults"
                              f"{suggest(str(name), presets) if presets else ''}")


def check_deployed(cfg: DictConfig, source: str) -> None:
    """A DVC parameter file deploys only policies it trains: a sweep that sets pipeline.policies
    (`dvc exp run -S`) must also set pipeline.deployed, or deploy@<p> would find no checkpoint."""
    pipeline = cfg.get("pipeline") or {}
    trained = list(pipeline.get("policies") or [])
    for name in pipeline.get("deployed") or []:
        if name not in trained:
            raise ConfigError(f"{source}: pipeline.deployed names '{name}' but pipeline.policies={trained} does not "
                              f"train it: add it there, or set pipeline.deployed to a subset (e.g. -S "
                              f"'pipeline.deployed=[]')")


def typed(node: Any) -> Any:
    """A validated config node as its schema dataclass (plain Python values, fast attribute access)."""
    if dataclasses.is_dataclass(node):
        return node
    if not OmegaConf.is_config(node) or not dataclasses.is_dataclass(OmegaConf.get_type(node)):
        raise TypeError("typed() needs a node of a validated config (see robo.config.validate)")
    return OmegaConf.to_object(node)


def plugin_config(kind: str, cfg: Any) -> Any:
    """The typed config of a plugin kind (env, robot, teleop, policy) from a validated node, a
    schema instance, or a plain mapping such as a checkpoint's config.json (checked like a node)."""
    from robo.config.schema import registry

    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        return cfg
    if OmegaConf.is_config(cfg) and dataclasses.is_dataclass(OmegaConf.get_type(cfg)):
        return typed(cfg)
    node = cfg if OmegaConf.is_config(cfg) else OmegaConf.create(dict(cfg))
    return typed(check_node(kind, node, registry(kind).config(str(node.get("name")))))
