"""robo eval policy=diffusion eval.episodes=50

Evaluates a checkpoint in the task's simulator (issue 6).
"""

from robo.stage import Stage, not_yet

stage = Stage(
    name="eval",
    help="Evaluate a trained policy in MuJoCo: success rate, collisions, rollouts.",
    params=["eval", "env", "policy"],
)
run = stage.run(not_yet("eval", "issue 6 has not landed"))
