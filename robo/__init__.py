"""robo: declarative robot-learning pipeline stages over one Hydra config, DVC and MLflow."""

import os

# The one place robo sets the rendering environment; it must happen before anything imports
# mujoco, and every robo module is imported after this package. MuJoCo picks its GL backend when
# first imported: headless EGL unless the user chose one (osmesa finds no libOSMesa here).
os.environ.setdefault("MUJOCO_GL", "egl")
# llvmpipe (Mesa's software rasteriser) renders in the calling thread instead of handing each
# 96x96 frame to worker threads: ~17% less CPU per frame, and the other core stays free for video
# encoding (recording) or other rollout workers (eval).
os.environ.setdefault("LP_NUM_THREADS", "0")
# MLflow 3 posts usage telemetry to its servers from every process that imports it (and waits up to
# a second at exit for it); a lab's runs stay local unless the user sets this to false.
os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

__version__ = "0.1.0"
