# @package _global_
# The language task with an oracle: every policy reads each cube's and pad's pose from the simulator
# (observation.environment_state, policy.environment_state: true), which a real robot does not have,
# and not the cameras; vla reads the instruction through how well the poses' names (red, left_pad)
# match its words. 92-96% here (docs/notes/language.md) rests on that state and that lookup; the
# language task as a robot would do it is language_cpu. Composed by:
#   robo compose +experiment=language_oracle_cpu -o pipelines/language_oracle/params.yaml
defaults:
  - language_cpu
env:
  environment_state: true # each cube's and pad's pose in observation.environment_state
paths:
  root: pipelines/language_oracle/data   # its own DVC project (robo pipeline language_oracle)
  reports: pipelines/language_oracle/reports
record:
  episodes: 180           # 60 scenes, each told each of the 3 cubes (30 per cube-and-pad pair)
  instructions_per_scene: 3
train:
  val_episodes: 9         # a validation loss on held-out demos
eval:
  episodes: 50
  ablation_episodes: 50   # x blank, swap: the swap target (>= 90% followed) measured on 50
pipeline:
  policies: [vla, flow_task_id, flow]   # flow told nothing: the control of the runs in docs/notes/language.md
policies:
  vla:
    cameras: []
    environment_state: true
    entity_tokens: true       # one token per cube and pad from its pose ...
    entity_grounding: true    # ... told how well its name matches the instruction's words
    grounding_contrast: true  # ... and its share among its kind: left pad against right pad
    instruction_tokens: false # the instruction reaches it through the grounding only
    lr: 1.0e-3
    steps_factor: 2.0         # 6,000 steps (3,000 placed 68%, 6,000 86% with the mean score)
  flow_task_id:
    cameras: []
    environment_state: true
    lr: 1.0e-3                # flow's own, as those runs
  flow:
    horizon: 32
    n_action_steps: 31
    vision: {channels: [16, 32, 64]}
    cameras: []
    environment_state: true
