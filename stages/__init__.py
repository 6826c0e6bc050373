"""The pipeline's stages, one module each: `robo <name>` runs `stages/<name>.py`.

Each module defines `stage = Stage(...)` and a `run(cfg)`; heavy imports stay inside run().
"""

# Pipeline order; `robo --help` lists them in this order.
STAGES = ["calibrate", "record", "validate", "annotate", "stats", "train", "eval", "report", "deploy"]
