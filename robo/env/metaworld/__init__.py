"""metaworld: Meta-World v3's Sawyer tasks (metaworld 3.1.1, its own MuJoCo 3.3.0: run in
.venv-metaworld, `bash scripts/setup.sh metaworld`). One task (MT1) or several drawn per episode
(MT10), driven by `robot=direct` in Meta-World's 4-d action. The adapter is in `task.py`; this
schema does not import metaworld, so compose and validate work in the core environment."""

from __future__ import annotations

from dataclasses import dataclass

from robo.config.schema import Invalid, param
from robo.env.config import TaskConfig
from robo.registry import suggest

# Meta-World v3's task names (metaworld.env_dict.ALL_V3_ENVIRONMENTS; a test checks the two agree)
# and a goal phrase for each: MT10's written out, the others read off the name.
MT10: dict[str, str] = {
    "reach-v3": "reach the goal",
    "push-v3": "push the puck to the goal",
    "pick-place-v3": "pick up the puck and place it at the goal",
    "door-open-v3": "open the door",
    "drawer-open-v3": "open the drawer",
    "drawer-close-v3": "close the drawer",
    "button-press-topdown-v3": "press the button from the top",
    "peg-insert-side-v3": "insert the peg into the hole from the side",
    "window-open-v3": "open the window",
    "window-close-v3": "close the window",
}
V3_TASKS: tuple[str, ...] = (
    "assembly-v3", "basketball-v3", "bin-picking-v3", "box-close-v3", "button-press-topdown-v3",
    "button-press-topdown-wall-v3", "button-press-v3", "button-press-wall-v3", "coffee-button-v3",
    "coffee-pull-v3", "coffee-push-v3", "dial-turn-v3", "disassemble-v3", "door-close-v3", "door-lock-v3",
    "door-open-v3", "door-unlock-v3", "hand-insert-v3", "drawer-close-v3", "drawer-open-v3",
    "faucet-open-v3", "faucet-close-v3", "hammer-v3", "handle-press-side-v3", "handle-press-v3",
    "handle-pull-side-v3", "handle-pull-v3", "lever-pull-v3", "pick-place-wall-v3", "pick-out-of-hole-v3",
    "pick-place-v3", "plate-slide-v3", "plate-slide-side-v3", "plate-slide-back-v3",
    "plate-slide-back-side-v3", "peg-insert-side-v3", "peg-unplug-side-v3", "soccer-v3", "stick-push-v3",
    "stick-pull-v3", "push-v3", "push-wall-v3", "push-back-v3", "reach-v3", "reach-wall-v3",
    "shelf-place-v3", "sweep-into-v3", "sweep-v3", "window-open-v3", "window-close-v3",
)
FPS = 80  # Meta-World's control rate: frame_skip 5 x timestep 2.5 ms
SUBSTEPS = 5
MAX_PATH = 500  # Meta-World's episode length (max_path_length)


def goal_phrase(task: str) -> str:
    """The human goal of a v3 task ("drawer-open-v3" -> "open the drawer")."""
    return MT10.get(task) or task.removesuffix("-v3").replace("-", " ")


@dataclass
class MetaWorldConfig(TaskConfig):
    tasks: list[str] = param("Meta-World v3 tasks (e.g. [drawer-open-v3]); several: each episode draws one, "
                             "seeded (MT10: the ten of metaworld.MT10)")
    goals: str = param("benchmark: each seed picks one of the benchmark's 50 train goals per task "
                       "(metaworld.MT1 / MT10 train tasks, env.set_task); fresh: each seed draws a new "
                       "start from the task's own random reset space (Meta-World's seeded_rand_vec)",
                       choices=("benchmark", "fresh"))
    benchmark_seed: int = param("seed of the benchmark's goal set (metaworld.MT1(task, seed) / MT10(seed))")

    def check(self) -> None:
        if not self.tasks:
            raise Invalid("tasks", "name at least one Meta-World v3 task (e.g. drawer-open-v3)")
        for t in self.tasks:
            if t not in V3_TASKS:
                raise Invalid("tasks", f"unknown Meta-World v3 task '{t}'{suggest(t, V3_TASKS)}")
        if len(set(self.tasks)) != len(self.tasks):
            raise Invalid("tasks", "list each task once")
        if self.fps != FPS:
            raise Invalid("fps", f"Meta-World steps at {FPS} frames/s (frame_skip 5 x 2.5 ms): set env.fps={FPS}")
        if self.physics_substeps != SUBSTEPS:
            raise Invalid("physics_substeps", f"Meta-World's frame_skip is {SUBSTEPS}: set "
                                              f"env.physics_substeps={SUBSTEPS}")

    def build(self, fast_visual: bool = True):
        import importlib.util

        from robo.errors import RoboError

        if importlib.util.find_spec("metaworld") is None:
            raise RoboError("env=metaworld needs the metaworld extra (metaworld is missing): run "
                            "`bash scripts/setup.sh metaworld` and use .venv-metaworld")
        from robo.env.metaworld.task import MetaWorldEnv

        return MetaWorldEnv(self, fast_visual=fast_visual)


CONFIG = MetaWorldConfig
