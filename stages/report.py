"""robo report pipeline.policies=[bc,diffusion]

Collects the eval metrics of each policy of pipeline.policies into a markdown table (policy,
success with its 95% interval, collisions, latency), a JSON metrics file for `dvc metrics show`,
a bar chart PNG, in view/, `robo view`'s page of each policy's evaluation (linked from the table), and
run.json: the commit, date and machine of the run.
"""

from robo.eval.config import ReportConfig
from robo.stage import Stage

stage = Stage(
    name="report",
    help="Compare evaluated policies: markdown table, metrics JSON, a bar chart and a page per evaluation.",
    params=["pipeline", "report"],
    outputs=["report"],
    inputs=["evaluations"],
    config=ReportConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo import provenance
    from robo.config import typed
    from robo.eval.report import report
    from robo.project import find_root

    return report(cfg.paths.evaluations, list(cfg.pipeline.policies), cfg.paths.report, typed(cfg.report),
                  run=provenance.record(find_root()))
