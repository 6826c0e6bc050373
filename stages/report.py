"""robo report report.policies=[bc,diffusion]

Collects the eval metrics of each policy into a markdown table (policy, success with its 95%
interval, collisions, latency), a JSON metrics file for `dvc metrics show` and a bar chart PNG.
"""

from robo.stage import Stage

stage = Stage(
    name="report",
    help="Compare evaluated policies: markdown table, metrics JSON and a bar chart.",
    params=["report"],
    outputs=["report"],
)


@stage.run
def run(cfg):
    from robo.eval.report import write_report

    return write_report(cfg)
