# The one configuration every stage reads. `robo compose` (and `dvc exp run`) turn it into
# params.yaml. Group choices are overridable: `robo train policy=act train.steps=200`.
# Values live here and in the groups' YAML; their types and meanings in the schemas
# (robo <stage> --help lists them).
defaults:
  - paths: default
  - env: obstacle
  - robot: sim
  - teleop: scripted
  - policy: diffusion
  - tracking: local
  - pipeline: default
  - calibrate: default
  - record: default
  - import: default
  - validate: default
  - annotate: default
  - edit: default
  - stats: default
  - train: default
  - eval: default
  - report: default
  - deploy: default
  # The pipeline trains every policy of pipeline.policies from one params.yaml: presets under policies.*
  - policy@policies.bc: bc
  - policy@policies.act: act
  - policy@policies.diffusion: diffusion
  - policy@policies.flow: flow
  - policy@policies.vla: vla
  - _self_

# Hydra's own settings; never part of params.yaml. Sweep folders are named by `robo`
# itself, so the config holds no time resolver.
hydra:
  run:
    dir: .robo/hydra/run
  sweep:
    dir: .robo/hydra/sweep
  output_subdir: null
  job:
    chdir: false
