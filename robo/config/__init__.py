"""Composition (Hydra), validation (the schemas) and the parameter file.

    from robo.config import preset
    policy = preset("policy", "act", horizon=8)     # typed, values from conf/
"""

from robo.config.compose import compose, load_params, preset
from robo.config.validate import typed, validate

__all__ = ["compose", "load_params", "preset", "typed", "validate"]
