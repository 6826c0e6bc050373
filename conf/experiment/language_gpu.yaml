# @package _global_
# The language pipeline at paper scale on a GPU: more demonstrations, the gpu trainer, wider
# encoders and a wider vla (a Hugging Face VLM prefix: add policies.vla.backbone.path=<local folder>).
#   robo compose +experiment=language_gpu -o pipelines/language/params.yaml
defaults:
  - /policy@policies.flow_task_id: flow_gpu
  - override /env: pick_place_multi
  - override /train: gpu
  - override /policy@policies.flow: flow_gpu
paths:
  root: pipelines/language/data       # inside the pipeline's own DVC project (robo pipeline language)
  reports: pipelines/language/reports
record:
  episodes: 600
eval:
  episodes: 100
  ablation_episodes: 50
  camera_codec: true      # frames as training decoded them: +9 and +11.5 points for act here (README)
  workers: 8
pipeline:
  policies: [vla, flow_task_id, flow]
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
    task_words: [red, green, blue, left, right]
