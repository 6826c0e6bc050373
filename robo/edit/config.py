"""Schema of the `edit` node (light: no pyarrow import)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from robo.config.schema import Invalid, Schema, param


@dataclass
class EditConfig(Schema):
    inputs: list[str] = param("datasets to read, merged in this order when there are several (same features, "
                              "shapes, fps and codec); episodes are numbered across them from 0")
    keep: Optional[Any] = param("episodes to keep, the rest dropped: a selection {episodes: [3, '10:20'], "
                                "file: <indices>, where: {length: {lt: 100}, metadata.success: true}, flagged: "
                                "{report: <validate JSON>, level: errors|warnings|any}} (parts: all must hold) "
                                "or a list of them (any); null: all")
    delete: Optional[Any] = param("episodes to drop (after keep), a selection as keep's; null: none")
    split: Optional[dict[str, Any]] = param("subsets written as datasets <output>/<name>: {train: 0.9, val: 0.1} "
                                            "(fractions of a seeded shuffle) or {name: selection}; null: one dataset")
    seed: int = param("seed of split's shuffle")
    remove_features: list[str] = param("features to drop, e.g. [observation.images.wrist] (a camera's videos go)")
    rename_features: dict[str, str] = param("features to rename {old: new} (columns, stats, a camera's folder)")
    overwrite: bool = param("replace an output folder that robo edit did not write (one it wrote is replaced)")

    def check(self) -> None:
        if not self.inputs:
            raise Invalid("inputs", "name at least one dataset folder")
        both = set(self.remove_features) & set(self.rename_features)
        if both:
            raise Invalid("rename_features", f"{sorted(both)[0]!r} is also in remove_features; do one")
