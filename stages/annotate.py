"""robo annotate annotate.source=template "annotate.templates=['go {side} around the obstacle']"

Sets each episode's natural-language task — as recorded, from a YAML/CSV file (episode → task)
or from a template over the per-episode metadata the recorder saved — and writes a new dataset
version at paths.annotated_dataset from paths.raw_dataset (videos hardlinked, not copied).
"""

from robo.dataset.config import AnnotateConfig
from robo.stage import Stage

stage = Stage(
    name="annotate",
    help="Set episode tasks (recorded / file / template) into a new dataset version.",
    params=["annotate"],
    outputs=["annotated_dataset"],
    inputs=["raw_dataset"],
    config=AnnotateConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo import tracking
    from robo.config import typed
    from robo.dataset.annotate import REPORT, annotate, print_changes

    summary = annotate(cfg.paths.raw_dataset, cfg.paths.annotated_dataset, typed(cfg.annotate))
    print_changes(summary)
    tracking.log_artifact(f"{cfg.paths.annotated_dataset}/{REPORT}")
    return {k: v for k, v in summary.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
