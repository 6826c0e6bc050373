"""robo deploy policy=diffusion deploy.port=8765

Serves a checkpoint for asynchronous chunk-by-chunk inference (a later issue).
"""

from robo.stage import Stage, not_yet

stage = Stage(
    name="deploy",
    help="Serve a trained policy for asynchronous inference (not implemented yet).",
    params=["deploy", "policy"],
)
run = stage.run(not_yet("deploy", "the async deployment issue has not landed"))
