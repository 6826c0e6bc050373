"""robo: declarative robot-learning pipeline stages over one Hydra config, DVC and MLflow."""

__version__ = "0.1.0"
