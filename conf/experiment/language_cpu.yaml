# @package _global_
# Language-conditioned multi-object pick-and-place (pipelines/language/): vla against two controls,
# flow told the task as a one-hot of its words (no language model) and flow told nothing.
# Sized for a 2-core CPU (dvc repro's time: README). The policies read the arm's state and the
# objects' poses, not the cameras (README, language section: with the cameras the grounded vla's
# target blends the cubes' positions again). Composed by:
#   robo compose +experiment=language_cpu -o pipelines/language/params.yaml
defaults:
  - /policy@policies.flow_task_id: flow
  - override /env: pick_place_multi
env:
  expert_roll_noise: 0.5  # demos that grasp off the cube's axis, as the pick_place preset (README)
  environment_state: true # each cube's and pad's pose in observation.environment_state
paths:
  root: pipelines/language/data       # inside the pipeline's own DVC project (robo pipeline language)
  reports: pipelines/language/reports
record:
  episodes: 180           # 60 scenes, each told each of the 3 cubes (30 per cube-and-pad pair)
  instructions_per_scene: 3
train:
  steps: 3000
  batch_size: 32
  val_episodes: 9         # a validation loss on held-out demos (README)
eval:
  episodes: 50            # even episodes: the dataset's phrasings, odd: held-out ones
  ablation_episodes: 50   # x blank, swap: the swap target (>= 90% followed) measured on 50 (README)
  camera_codec: true      # frames as training decoded them, for a policy given cameras (README)
pipeline:
  policies: [vla, flow_task_id, flow]
# 32-step chunks executed but for the last step, as the pick_place CPU preset (there: half chunks
# lost the cube at the chunk boundaries; README). Half-width camera encoders for runs that turn the
# cameras back on (policies.<name>.cameras=null).
policies:
  vla:
    horizon: 32
    n_action_steps: 31
    cameras: []
    vision: {channels: [16, 32, 64]}
    entity_tokens: true       # one token per cube and pad from its pose ...
    entity_grounding: true    # ... told how well its name matches the instruction's words
    grounding_contrast: true  # ... and its share among its kind: left pad against right pad
    instruction_tokens: false # the instruction reaches it through the grounding only (README)
    lr: 1.0e-3
    steps_factor: 2.0         # 6,000 steps (3,000 placed 68%, 6,000 86% with the mean score; README)
  flow_task_id:
    horizon: 32
    n_action_steps: 31
    cameras: []
    vision: {channels: [16, 32, 64]}
    task_words: [red, green, blue, left, right]   # = env.objects + env.targets
  flow:
    horizon: 32
    n_action_steps: 31
    cameras: []
    vision: {channels: [16, 32, 64]}
