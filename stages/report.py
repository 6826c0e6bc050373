"""robo report pipeline.policies=[bc,diffusion]

Collects the eval metrics of each policy of pipeline.policies into a markdown table (policy,
success with its 95% interval, collisions, latency), a JSON metrics file for `dvc metrics show`
and a bar chart PNG.
"""

from robo.eval.config import ReportConfig
from robo.stage import Stage

stage = Stage(
    name="report",
    help="Compare evaluated policies: markdown table, metrics JSON and a bar chart.",
    params=["pipeline", "report"],
    outputs=["report"],
    inputs=["evaluations"],
    config=ReportConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo.config import typed
    from robo.eval.report import report

    return report(cfg.paths.evaluations, list(cfg.pipeline.policies), cfg.paths.report, typed(cfg.report))
