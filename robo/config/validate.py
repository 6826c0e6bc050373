"""Validate a composed config against the dataclass schemas, with one-line errors."""

from __future__ import annotations

import dataclasses
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException, ValidationError

from robo.config.schema import NODES, PRESET_NODES, node_schema
from robo.errors import ConfigError
from robo.registry import suggest


def _fields(dc: Any) -> list[str]:
    return [f.name for f in dataclasses.fields(dc)]


def _check_node(key: str, value: Any, schema: Any) -> DictConfig:
    if isinstance(schema, dict):  # variants chosen by the node's `name`
        if not isinstance(value, DictConfig) or "name" not in value:
            raise ConfigError(f"config node {key} needs a `name` (one of: {', '.join(sorted(schema))})")
        name = value.name
        if name not in schema:
            raise ConfigError(f"unknown {key}.name '{name}'{suggest(str(name), sorted(schema))}")
        schema = schema[name]
    if not isinstance(value, DictConfig):
        raise ConfigError(f"config node {key} must be a mapping, got {type(value).__name__}")
    try:
        typed = OmegaConf.merge(OmegaConf.structured(schema), value)
    except ConfigKeyError as exc:
        full = f"{key}.{exc.full_key}" if exc.full_key else key
        parent_dc = exc.object_type if dataclasses.is_dataclass(exc.object_type) else schema
        bad = str(exc.key)
        hint = suggest(bad, _fields(parent_dc))
        if "did you mean" in hint:
            hint = f" (did you mean {full.rsplit('.', 1)[0]}.{hint.split(chr(39))[1]}?)"
        raise ConfigError(f"unknown key {full}{hint}") from None
    except ValidationError as exc:
        full = f"{key}.{exc.full_key}" if exc.full_key else key
        want = getattr(exc, "ref_type", None) or getattr(exc, "object_type", None)
        msg = str(exc).splitlines()[0]
        raise ConfigError(f"bad value for {full}: {msg}") from None
    except OmegaConfBaseException as exc:
        raise ConfigError(f"invalid config node {key}: {str(exc).splitlines()[0]}") from None
    return typed


def validate(cfg: DictConfig) -> DictConfig:
    """Return the typed config; raise ConfigError naming the first bad key, type or choice."""
    known = list(NODES) + list(PRESET_NODES)
    for key in cfg:
        if key not in known:
            raise ConfigError(f"unknown config node '{key}'{suggest(str(key), known)}")
    missing = [k for k in NODES if k not in cfg]
    if missing:
        raise ConfigError(f"config is missing node(s) {', '.join(missing)}: check conf/config.yaml defaults")
    out: dict[str, Any] = {}
    for key in cfg:
        schema = node_schema(str(key))
        value = cfg[key]
        if key in PRESET_NODES:
            out[key] = {name: _check_node(f"{key}.{name}", sub, schema) for name, sub in value.items()}
        else:
            out[key] = _check_node(str(key), value, schema)
    typed = OmegaConf.create(out)
    OmegaConf.set_struct(typed, True)
    return typed
