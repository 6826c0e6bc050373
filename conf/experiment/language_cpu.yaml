# @package _global_
# Language-conditioned multi-object pick-and-place (pipelines/language/): vla against two controls,
# flow told the task as a one-hot of its words (no language model) and flow told nothing.
# Sized for a 2-core CPU: dvc repro took 44 minutes here (README). Composed by:
#   robo compose +experiment=language_cpu -o pipelines/language/params.yaml
defaults:
  - /policy@policies.flow_task_id: flow
  - override /env: pick_place_multi
env:
  expert_roll_noise: 0.5  # demos that grasp off the cube's axis, as the pick_place preset (README)
paths:
  root: pipelines/language/data       # inside the pipeline's own DVC project (robo pipeline language)
  reports: pipelines/language/reports
record:
  episodes: 90            # 15 per (object, target) pair of the 3 cubes x 2 pads
train:
  steps: 3000
  batch_size: 32
eval:
  episodes: 30            # even episodes: the dataset's phrasings, odd: held-out ones
  ablation_episodes: 10   # x blank, swap
  camera_codec: true      # frames as training decoded them: +9 and +11.5 points for act here (README)
pipeline:
  policies: [vla, flow_task_id, flow]
# Half-width camera encoders, and 32-step chunks executed but for the last step, as the pick_place
# CPU preset (there: half chunks lost the cube at the chunk boundaries; README).
policies:
  vla:
    horizon: 32
    n_action_steps: 31
    vision: {channels: [16, 32, 64]}
  flow_task_id:
    horizon: 32
    n_action_steps: 31
    vision: {channels: [16, 32, 64]}
    task_words: [red, green, blue, left, right]   # = env.objects + env.targets
  flow:
    horizon: 32
    n_action_steps: 31
    vision: {channels: [16, 32, 64]}
