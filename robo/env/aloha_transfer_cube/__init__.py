"""aloha_transfer_cube: ALOHA's bimanual transfer-cube task from the `gym-aloha` package (its scene,
its cube sampling and its reward), with robo's own scripted expert (end-effector keyframes).

Needs the `aloha` extra, which brings MuJoCo 3.8.1: `bash scripts/setup.sh aloha` makes
.venv-aloha. Driven by `robot=direct` (the benchmark's 14 joint targets, grippers normalised).
"""

from __future__ import annotations

from dataclasses import dataclass

from robo.config.schema import Invalid, param
from robo.env.config import TaskConfig

FPS = 50  # gym-aloha's control rate (its DT = 0.02 s)
SUBSTEPS = 10  # its MJCF keeps MuJoCo's 2 ms timestep: 10 physics steps per control step


@dataclass
class AlohaTransferCubeConfig(TaskConfig):
    image_width: int = param("camera images are image_size (height) x image_width RGB; the cameras are "
                             "4:3 (gym-aloha renders 480 x 640)", min=8)
    expert_noise: float = param("expert: std of a random offset (m) of its grasp point along the cube's "
                                "x and y, drawn per episode (0: the exact keyframes)", min=0.0)

    def check(self) -> None:
        if self.fps != FPS:
            raise Invalid("fps", f"must be {FPS}: the benchmark's control rate (gym-aloha's DT = 0.02 s)")
        if self.physics_substeps != SUBSTEPS:
            raise Invalid("physics_substeps", f"must be {SUBSTEPS}: gym-aloha steps its 2 ms physics "
                                              "10 times per control step")

    def build(self, fast_visual: bool = True):
        try:
            from robo.env.aloha_transfer_cube.task import AlohaTransferCubeEnv
        except ImportError as exc:
            from robo.errors import RoboError

            raise RoboError(f"env=aloha_transfer_cube needs the aloha extra ({exc.name} is missing): run "
                            "`bash scripts/setup.sh aloha` and use .venv-aloha") from None
        return AlohaTransferCubeEnv(self, fast_visual=fast_visual)


CONFIG = AlohaTransferCubeConfig
