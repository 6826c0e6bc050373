"""Typed schemas of the composed configuration: types and meanings here, values in conf/.

A schema is a dataclass whose fields are declared with `param("meaning")`: a type and a
one-line doc, **no default**. Every value lives in exactly one place, the YAML under conf/
(composition fails when a YAML leaves a field out), so a default cannot exist twice and drift.
`robo <stage> --help` prints each field with its type, its value from conf/ and its doc.
Checks that types cannot express (`choices`, `min`, or a `check()` method across fields) run when
the composed config is validated, before any stage works.

Root nodes: the spine's own (`paths`, `tracking`, `pipeline`, below), one per plugin kind
(`env`, `robot`, `teleop`, `policy`: the plugin named by the node's `name` owns its schema, see
robo/registry.py), and one per stage (each `Stage` names its schema, see robo/stage.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Optional


def param(doc: str, *, choices: tuple | None = None, min: float | None = None) -> Any:
    """A schema field: its meaning (shown by --help), optional allowed values or lower bound."""
    return field(metadata={"doc": doc, "choices": choices, "min": min})


class Invalid(ValueError):
    """A field value the schema rejects; validation turns it into a one-line ConfigError."""

    def __init__(self, key: str, message: str):
        super().__init__(f"{key}: {message}")
        self.key, self.message = key, message


@dataclass
class Schema:
    """Base of every schema: checks `choices` and `min` of each field, then `check()`."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            choices, low = f.metadata.get("choices"), f.metadata.get("min")
            if choices is not None and value not in choices:
                raise Invalid(f.name, f"{value!r} is not one of {', '.join(map(str, choices))}")
            if low is not None and value is not None and value < low:
                raise Invalid(f.name, f"{value} must be >= {low}")
        self.check()

    def check(self) -> None:
        """Constraints across fields: raise Invalid(field, message)."""


def docs(schema: type) -> list[tuple[str, Any, str]]:
    """(dotted field name, type, doc) of a schema, nested schemas flattened."""
    import typing

    hints = typing.get_type_hints(schema)
    out = []
    for f in dataclasses.fields(schema):
        kind = hints.get(f.name, f.type)
        if dataclasses.is_dataclass(kind):
            out += [(f"{f.name}.{k}", t, d) for k, t, d in docs(kind)]
        else:
            out.append((f.name, kind, f.metadata.get("doc", "")))
    return out


def defaults_of(schema: type) -> dict[str, Any]:
    """Fields that carry a default (none should: values belong to conf/); name -> default."""
    out = {}
    for f in dataclasses.fields(schema):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


@dataclass
class PathsConfig(Schema):
    root: str = param("datasets and checkpoints (DVC-tracked outputs) go below this folder")
    reports: str = param("reports and metrics go below this folder")
    calibration: str = param("calibrate writes one JSON per robot id here")
    raw_dataset: str = param("record writes the dataset as recorded here")
    validation: str = param("validate writes its JSON report here (a DVC metric)")
    annotated_dataset: str = param("annotate writes the version with tasks set here")
    edited_dataset: str = param("edit writes the curated version here (or one dataset per split subset below it)")
    dataset: str = param("stats writes the final version (with meta/stats.json) here; train reads it")
    checkpoints: str = param("train writes one checkpoint folder per policy below this")
    checkpoint: str = param("the checkpoint folder of this run (train writes, eval and deploy read)")
    trainings: str = param("train writes one folder of figures per policy below this")
    training: str = param("train writes the metrics JSON and loss curve TSV of this run here (git-tracked)")
    evaluations: str = param("eval writes one folder per policy below this")
    evaluation: str = param("eval writes metrics, episodes and rollouts of this run here")
    rollouts: str = param("eval.save_dataset=true writes the evaluation episodes here as a LeRobot dataset (inside "
                          "paths.evaluation: swapped in with it, and DVC tracks it with rollouts/)")
    report: str = param("report writes its table, metrics JSON and bar chart here")
    deployments: str = param("deploy bench writes one folder per policy below this")
    deployment: str = param("deploy bench writes its latency metrics and plot of this run here")


@dataclass
class TrackingConfig(Schema):
    enabled: bool = param("log every stage run to MLflow")
    uri: Optional[str] = param("MLflow tracking URI; null: the embedded SQLite store in <project>/.robo")
    experiment: str = param("MLflow experiment name")
    required: bool = param("a store that fails after retries fails the stage (naming it, once the stage's work "
                           "is done); false: warn and go on untracked")


@dataclass
class PipelineConfig(Schema):
    policies: list[str] = param("policies the DVC pipeline trains, evaluates and compares, in table "
                                "order; each from its preset under `policies`")
    deployed: list[str] = param("policies of `policies` the pipeline's deploy stage benchmarks behind the "
                                "policy server (deploy@<p>); [] for none")


# Root nodes of the spine; plugin kinds map to their registry ('module:NAME', imported lazily).
SPINE: dict[str, type] = {"paths": PathsConfig, "tracking": TrackingConfig, "pipeline": PipelineConfig}
KINDS: dict[str, str] = {
    "env": "robo.env:ENVS",
    "robot": "robo.robot:ROBOTS",
    "teleop": "robo.teleop:TELEOPS",
    "policy": "robo.policy:POLICIES",
}
# Nodes holding several presets of one kind, e.g. `policies: {bc: <policy>, act: <policy>}` for
# the comparison pipeline: each value validates like the kind named here.
PRESET_NODES: dict[str, str] = {"policies": "policy"}


def registry(kind: str):
    import importlib

    module, _, attr = KINDS[kind].partition(":")
    return getattr(importlib.import_module(module), attr)


def stage_schemas() -> dict[str, type]:
    """Stage name -> the schema of its config node (stages without options have none)."""
    from stages import stages

    return {name: s.config for name, s in stages().items() if s.config is not None}


def root_nodes() -> list[str]:
    return [*SPINE, *KINDS, *stage_schemas()]


def node_schema(key: str, value: Any = None) -> type | None:
    """The schema of root node `key` (for a plugin kind: of the plugin `value.name`); None if unknown."""
    kind = PRESET_NODES.get(key, key)
    if kind in SPINE:
        return SPINE[kind]
    if kind in KINDS:
        name = value.get("name") if hasattr(value, "get") else None
        return registry(kind).config(str(name)) if name is not None else None
    return stage_schemas().get(kind)


def drift(schema: type, values: Any) -> dict[str, tuple[Any, Any]]:
    """Fields whose schema default differs from the value conf/ gives them: key -> (default, value).
    Nested schemas are compared field by field."""
    import typing

    out: dict[str, tuple[Any, Any]] = {}
    hints = typing.get_type_hints(schema)
    defaults = defaults_of(schema)
    for f in dataclasses.fields(schema):
        value = values.get(f.name) if hasattr(values, "get") else getattr(values, f.name, None)
        if dataclasses.is_dataclass(hints.get(f.name)) and value is not None:
            out.update({f"{f.name}.{k}": v for k, v in drift(hints[f.name], value).items()})
        elif f.name in defaults and defaults[f.name] != value:
            out[f.name] = (defaults[f.name], value)
    return out


def all_schemas() -> dict[str, type]:
    """Every schema of the configuration, nested ones included: dotted origin -> schema."""
    import typing

    found: dict[str, type] = dict(SPINE)
    for kind in KINDS:
        reg = registry(kind)
        found.update({f"{kind}.{name}": reg.config(name) for name in reg.names()})
    found.update(stage_schemas())
    todo = list(found.items())
    while todo:
        where, schema = todo.pop()
        for name, kind in typing.get_type_hints(schema).items():
            if dataclasses.is_dataclass(kind) and f"{where}.{name}" not in found:
                found[f"{where}.{name}"] = kind
                todo.append((f"{where}.{name}", kind))
    return found
