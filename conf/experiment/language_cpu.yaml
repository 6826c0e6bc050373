# @package _global_
# The language task (pipelines/language/): pick_place_multi from both cameras, the arm's joint state
# and the instruction, with no object poses at training or inference; vla against two controls on
# equal terms (below). Sized for a
# 2-core CPU. It does not work yet: vla 0% (docs/notes/language.md); language_oracle_cpu is the
# same task with the simulator's object poses, an oracle a real robot lacks. Composed by:
#   robo compose +experiment=language_cpu -o pipelines/language/params.yaml
defaults:
  - /policy@policies.vla_blind: vla
  - /policy@policies.flow_task_id: flow
  - override /env: pick_place_multi
env:
  expert_roll_noise: 0.5  # demos that grasp off the cube's axis, as the pick_place preset
paths:
  root: pipelines/language/data       # inside the pipeline's own DVC project (robo pipeline language)
  reports: pipelines/language/reports
record:
  episodes: 90            # 15 per (object, target) pair of the 3 cubes x 2 pads
  instructions_per_scene: 1
train:
  steps: 3000
  batch_size: 32
eval:
  episodes: 30            # even episodes: the dataset's phrasings, odd: held-out ones
  ablation_episodes: 10
  camera_codec: true      # frames as training decoded them
pipeline:
  policies: [vla, vla_blind, flow_task_id]
# The controls on equal terms with vla: vla_blind is vla told nothing (the no-language control: its
# choice of cube is chance, 1/3), flow_task_id is flow told the task as a one-hot of its words (no
# language model), at vla's lr and steps. 32-step chunks executed but for the last step, as the
# pick_place CPU preset (there: half chunks lost the cube at the chunk boundaries); half-width
# camera encoders.
policies:
  vla:
    horizon: 32
    n_action_steps: 31
    vision: {channels: [16, 32, 64]}
    steps_factor: 1.0         # train.steps, as the controls (the obstacle preset's vla trains 0.667 of them)
  vla_blind:
    horizon: 32
    n_action_steps: 31
    vision: {channels: [16, 32, 64]}
    steps_factor: 1.0
    blind: true
  flow_task_id:
    horizon: 32
    n_action_steps: 31
    vision: {channels: [16, 32, 64]}
    task_words: [red, green, blue, left, right]   # = env.objects + env.targets
    lr: 5.0e-4                # vla's
