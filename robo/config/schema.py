"""Typed schemas of the composed configuration.

Each domain owns the schema of its groups in a light module (`robo/<domain>/config.py`, no
torch or mujoco imports). A group whose variants differ (env, robot, teleop, policy) maps the
node's `name` to a dataclass. Root-level nodes owned by the spine live here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from robo.registry import load_object


@dataclass
class PathsConfig:
    root: str = "data"
    reports: str = "reports"
    calibration: str = "data/calibration"
    raw_dataset: str = "data/raw"
    validation: str = "reports/validate.json"
    annotated_dataset: str = "data/annotated"
    dataset: str = "data/dataset"
    checkpoints: str = "data/checkpoints"
    checkpoint: str = "data/checkpoints/diffusion"
    evaluations: str = "reports/eval"
    evaluation: str = "reports/eval/diffusion"
    report: str = "reports/report"


@dataclass
class TrackingConfig:
    enabled: bool = True
    uri: Optional[str] = None  # null: embedded SQLite store inside the project
    experiment: str = "robo"


# Root nodes: name → dataclass, or 'module:Attr' of a dataclass, or of a {name: dataclass} table
# for groups whose variants are picked by the node's `name` key.
NODES: dict[str, Any] = {
    "paths": PathsConfig,
    "tracking": TrackingConfig,
    "env": "robo.env.config:ENV_SCHEMAS",
    "robot": "robo.robot.config:ROBOT_SCHEMAS",
    "teleop": "robo.env.config:TELEOP_SCHEMAS",
    "policy": "robo.policy.config:POLICY_SCHEMAS",
    "calibrate": "robo.robot.config:CalibrateConfig",
    "record": "robo.env.config:RecordConfig",
    "validate": "robo.dataset.config:ValidateConfig",
    "annotate": "robo.dataset.config:AnnotateConfig",
    "stats": "robo.dataset.config:StatsConfig",
    "train": "robo.train.config:TrainConfig",
    "eval": "robo.eval.config:EvalConfig",
    "report": "robo.eval.config:ReportConfig",
    "deploy": "robo.deploy.config:DeployConfig",
}

# Nodes holding several presets of one group, e.g. `policies: {bc: <policy>, act: <policy>}`
# for the comparison pipeline: each value validates like the group named here.
PRESET_NODES: dict[str, str] = {"policies": "policy"}


def node_schema(node: str) -> Any:
    """The dataclass, or {name: dataclass} table, for a root node; None when unknown."""
    target = NODES.get(node)
    if target is None and node in PRESET_NODES:
        target = NODES[PRESET_NODES[node]]
    if isinstance(target, str):
        target = load_object(target)
    return target
