# @package _global_
# Language-conditioned multi-object pick-and-place (pipelines/language/): vla against two controls,
# flow told the task as a one-hot of its words (no language model) and flow told nothing.
# Sized for a 2-core CPU (goal: under an hour end to end). Composed by:
#   robo compose +experiment=language_cpu -o pipelines/language/params.yaml
defaults:
  - /policy@policies.flow_task_id: flow
  - override /env: pick_place_multi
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
# Half-width camera encoders, as the pick_place CPU preset.
policies:
  vla:
    vision: {channels: [16, 32, 64]}
  flow_task_id:
    vision: {channels: [16, 32, 64]}
    task_words: [red, green, blue, left, right]   # = env.objects + env.targets
  flow:
    vision: {channels: [16, 32, 64]}
