"""robo edit "edit.delete={flagged: {report: reports/validate.json}}" paths.edited_dataset=data/curated

Curates datasets into a new version at paths.edited_dataset, never editing the inputs: merge
edit.inputs, keep/delete episodes (indices, ranges, a file, a query over the episode table,
validate findings), drop or rename features, split into named subsets. Whole video files are
hardlinked, cut ones remuxed at key frames; meta/robo_edit.json records the inputs and operations.
"""

from robo.edit.config import EditConfig
from robo.stage import Stage

stage = Stage(
    name="edit",
    help="Curate datasets (delete, keep, split, merge, drop/rename features) into a new version.",
    params=["edit"],
    outputs=["edited_dataset"],
    inputs=["annotated_dataset"],
    config=EditConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo.config import typed
    from robo.edit import edit

    return edit(typed(cfg.edit), output=cfg.paths.edited_dataset)
