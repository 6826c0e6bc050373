# @package _global_
# The language task from the cameras alone, without the objects' poses: language_cpu as it was up
# to the eighth round (README, language section), where it does not work yet (vla 0%). 90 demos,
# one instruction per scene, every policy reading both cameras, vla without entity tokens.
#   robo compose +experiment=language_cameras_cpu -o pipelines/language_cameras/params.yaml
defaults:
  - language_cpu
env:
  environment_state: false
paths:
  root: pipelines/language_cameras/data
  reports: pipelines/language_cameras/reports
record:
  episodes: 90            # 15 per (object, target) pair of the 3 cubes x 2 pads
  instructions_per_scene: 1
train:
  val_episodes: 0
eval:
  episodes: 30
  ablation_episodes: 10
policies:
  vla:
    cameras: null
    entity_tokens: false
    entity_grounding: false
    grounding_contrast: false
    instruction_tokens: true
    lr: 5.0e-4
    steps_factor: 1.0
  flow_task_id:
    cameras: null
  flow:
    cameras: null
