"""robo: declarative robot-learning pipeline stages over one Hydra config, DVC and MLflow."""

import os

# MuJoCo picks its GL backend when first imported: headless EGL unless the user chose one.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
