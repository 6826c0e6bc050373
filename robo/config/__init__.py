"""Composition (Hydra), validation (dataclass schemas) and the parameter file."""
