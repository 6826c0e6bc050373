# @package _global_
# Meta-World MT10 as a language benchmark on one GPU: the corner camera as well as the state, more
# demonstrations and steps. Run in the overlay environment (bash scripts/setup.sh metaworld). Composed by:
#   robo compose +experiment=metaworld_gpu -o pipelines/metaworld/params.yaml
defaults:
  - /policy@policies.flow_task_id: flow_gpu
  - override /env: metaworld
  - override /robot: direct
  - override /train: gpu
  - override /policy@policies.flow: flow_gpu
paths:
  root: pipelines/metaworld/data
  reports: pipelines/metaworld/reports
env:
  task: do the named Meta-World task
  tasks: [reach-v3, push-v3, pick-place-v3, door-open-v3, drawer-open-v3, drawer-close-v3,
          button-press-topdown-v3, peg-insert-side-v3, window-open-v3, window-close-v3]
  cameras: [corner]
  image_size: 96
  episode_seconds: 3.75   # 300 steps
record:
  episodes: 500           # ~50 per task
eval:
  episodes: 100
  ablation_episodes: 50
  camera_codec: true      # frames as training decoded them
  workers: 8
pipeline:
  policies: [vla, flow_task_id, flow]
  deployed: []
policies:
  vla:
    steps_factor: 1.0
    dim_model: 512
    n_heads: 8
    dim_feedforward: 2048
    n_prefix_layers: 4
    n_expert_layers: 6
    vision: {channels: [64, 128, 256, 512], blocks: 2}
  flow_task_id:
    task_words: [reach, push, pick, door, drawer, open, close, button, peg, window]
