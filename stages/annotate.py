"""robo annotate annotate.source=template annotate.template='go {side} around the obstacle'

Sets each episode's natural-language task — as recorded, from a YAML/CSV file (episode → task)
or from a template over the per-episode metadata the recorder saved — and writes a new dataset
version at paths.annotated_dataset from paths.raw_dataset (videos hardlinked, not copied).
"""

from robo.stage import Stage

stage = Stage(
    name="annotate",
    help="Set episode tasks (recorded / file / template) into a new dataset version.",
    params=["annotate"],
)


@stage.run
def run(cfg) -> dict:
    from pathlib import Path

    from rich.table import Table

    from robo import tracking
    from robo.console import console
    from robo.dataset import layout
    from robo.dataset.annotate import annotate

    a = cfg.annotate
    summary = annotate(cfg.paths.raw_dataset, cfg.paths.annotated_dataset, source=a.source,
                       file=a.file, template=a.template)
    table = Table(title=f"annotate ({a.source}): {summary['episodes_changed']} of "
                  f"{summary['episodes']} episodes changed")
    for col in ("episode", "before", "after"):
        table.add_column(col)
    for c in summary["changes"][:20]:
        table.add_row(str(c["episode"]), "; ".join(c["before"]), "; ".join(c["after"]))
    if summary["changes"]:
        console.print(table)
    # What changed, kept with the new version (LeRobot ignores extra files in meta/).
    report = Path(cfg.paths.annotated_dataset) / "meta" / "annotation_report.json"
    layout.write_json_atomic(report, {k: summary[k] for k in sorted(summary)})
    tracking.log_artifact(str(report))
    return {k: v for k, v in summary.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
