"""Schema shared by the simulated tasks (light: no mujoco import). Each task's own schema lives
in its package (`robo/env/<task>/__init__.py`) and builds the task: `config.build()`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from robo.config.schema import Invalid, Schema, param


@dataclass
class TaskConfig(Schema):
    name: str = param("the task (its package under robo/env/)")
    task: str = param("instruction stored with every recorded frame")
    instructions: list[str] = param("instruction templates over the expert's episode metadata (e.g. "
                                    "'pass the post on the {expert_side}'): annotate phrases each episode "
                                    "with one, eval instructs with them")
    heldout_instructions: list[str] = param("phrasings never put in a dataset: eval alone uses them")
    heldout_families: dict[str, list[str]] = param(
        "more held-out phrasings, by family (e.g. synonyms: [...], distractor: [...]), each reported on its own; "
        "eval's held-out episodes take heldout_instructions and the families in turn. {other_<field>}: a value "
        "of that instruction choice other than the episode's (e.g. {other_object}: a cube not to touch)")
    fps: int = param("control rate (frames/s); one action per frame", min=1)
    physics_substeps: int = param("physics steps per control step (timestep = 1 / (fps * substeps))", min=1)
    episode_seconds: float = param("time limit of an episode (s)", min=1e-3)
    cameras: list[str] = param("cameras rendered offscreen as observation.images.<cam>; [] for none")
    image_size: int = param("camera images are image_size x image_size RGB", min=8)

    def __post_init__(self) -> None:
        from robo.dataset.instructions import template_fields

        for key in ("instructions", "heldout_instructions"):
            if not getattr(self, key):
                raise Invalid(key, "list at least one phrasing")
            for t in getattr(self, key):
                try:
                    template_fields(t)
                except ValueError as exc:
                    raise Invalid(key, str(exc)) from None
        for family, templates in self.heldout_families.items():
            if not templates:
                raise Invalid(f"heldout_families.{family}", "list at least one phrasing, or drop the family")
            for t in templates:
                try:
                    template_fields(t)
                except ValueError as exc:
                    raise Invalid(f"heldout_families.{family}", str(exc)) from None
        super().__post_init__()

    def build(self, fast_visual: bool = True) -> Any:
        """The gymnasium Env of this task (imports mujoco)."""
        raise NotImplementedError(f"{type(self).__name__} does not say how to build its task")
