"""`robo view`: one static HTML page for a dataset or an evaluation, working from file:// offline."""

from __future__ import annotations

import os
import re
from pathlib import Path

from robo import atomic
from robo.errors import RoboError

EVAL_PARTS = ("metrics.json", "episodes.jsonl", "rollouts")
VIEWS = ".robo/views"  # default pages: git- and DVC-ignored, so a page never changes a tracked output's hash


def kind(path: Path) -> str:
    """"dataset" (a LeRobot dataset folder) or "evaluation" (robo eval's folder); else a one-line error."""
    path = Path(path)
    if not path.is_dir():
        raise RoboError(f"{path}: no such folder; robo view takes a LeRobot v3.0 dataset folder or an "
                        "evaluation folder")
    if (path / "meta" / "info.json").is_file():
        return "dataset"
    missing = [p for p in EVAL_PARTS if not (path / p).exists()]
    if not missing:
        return "evaluation"
    if (path / "metrics.json").is_file():
        raise RoboError(f"{path}: an evaluation without {', '.join(missing)} (dvc pull it, or run robo eval)")
    raise RoboError(f"{path}: neither a LeRobot v3.0 dataset (meta/info.json) nor an evaluation "
                    f"({', '.join(EVAL_PARTS)})")


def default_output(path: Path) -> Path:
    """`.robo/views/<path in the project, dashed>.html` inside a robo project; outside one, a
    `<folder>.view.html` beside the folder (never inside it: that would change a DVC output)."""
    from robo.project import find_root

    target = Path(os.path.abspath(path))
    try:
        root = find_root(target)
    except RoboError:
        return target.with_name(f"{target.name}.view.html")
    rel = target.relative_to(root).as_posix() if target != root else target.name
    return root / VIEWS / (re.sub(r"[^\w.@=-]+", "-", rel).strip("-") + ".html")


def view(path: str | Path, out: str | Path | None = None, episodes: int = 50,
         validation: str | Path | None = None) -> Path:
    """Write the page for the dataset or evaluation at `path` to `out` (default: default_output);
    the page links its videos and pictures by paths relative to itself. Returns `out`."""
    path = Path(path)
    what = kind(path)
    out = Path(out) if out is not None else default_output(path)
    if out.is_dir():
        raise RoboError(f"{out}: is a folder; -o takes the .html file to write")
    if what == "dataset":
        from robo.view.dataset import dataset_page

        text = dataset_page(path, out.parent, episodes, Path(validation) if validation else None)
    else:
        if validation:
            raise RoboError("--validation is for dataset pages; an evaluation has no validation report")
        from robo.view.evaluation import eval_page

        text = eval_page(path, out.parent)
    atomic.write_text(out, text)
    return out
