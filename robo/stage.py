"""What a stage is: a verb, a one-line help, the config nodes it reads, the paths it writes, the
schema of its own node, and `run(cfg)`.

A stage module (`stages/<verb>.py`) declares `stage = Stage(...)` and decorates its `run`; the
CLI builds `robo <verb>` from that. `run` turns the config into the typed arguments of the
library entry named after the verb (e.g. `robo.train.train(...)`) and does the I/O that is the
stage's own.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

# Nodes every stage may read without declaring them: they never change what a stage computes
# in a way DVC must track (paths are deps/outs in dvc.yaml; tracking only says where to log).
ALWAYS = ("paths", "tracking")


@dataclass
class Stage:
    name: str
    help: str
    params: list[str] = field(default_factory=list)  # config nodes it reads (its DVC params)
    outputs: list[str] = field(default_factory=list)  # paths.* it writes (a sweep job gets its own)
    inputs: list[str] = field(default_factory=list)  # paths.* it reads (their hashes go to its run)
    config: type | None = None  # schema of the node named after the stage, if it has one
    # sub-commands: `robo deploy serve ...` is `robo deploy deploy.action=serve ...`
    actions: tuple[str, ...] = ()
    fn: Callable[[DictConfig], Any] | None = None

    def run(self, fn: Callable[[DictConfig], Any]) -> Callable[[DictConfig], Any]:
        """Decorator: register the function that does the stage's work."""
        self.fn = fn
        return fn

    def view(self, cfg: DictConfig) -> DictConfig:
        """The config the stage may read: its declared nodes plus paths and tracking.

        Reading any other node raises, so a stage cannot silently depend on a parameter that
        DVC does not know it uses.
        """
        keys = [k for k in (*ALWAYS, *self.params) if k in cfg]
        view = OmegaConf.masked_copy(cfg, keys)
        OmegaConf.set_readonly(view, True)
        OmegaConf.set_struct(view, True)
        return view

    def execute(self, cfg: DictConfig, root: Path) -> dict[str, Any]:
        """Run the stage inside one MLflow run; return its summary figures."""
        from robo import startup, tracking

        if self.fn is None:
            raise RuntimeError(f"stages/{self.name}.py decorates no run function with @stage.run")
        view = self.view(cfg)
        start = time.perf_counter()
        with tracking.stage_run(self.name, cfg, list(self.params), root, self.inputs, self.outputs):
            startup.ready()  # the CLI's set-up is done (robo/startup.py)
            figures = dict(self.fn(view) or {})
            figures.setdefault("wall_s", round(time.perf_counter() - start, 3))
            tracking.log_metrics(figures)
        return figures
