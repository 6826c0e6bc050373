# @package _global_
# pick_place with both cameras, sized for a 2-core CPU (about an hour end to end).
# Composed into pipelines/pick_place/params.yaml by:
#   robo compose +experiment=pick_place_cpu -o pipelines/pick_place/params.yaml
defaults:
  - override /env: pick_place
paths:
  root: data/pick_place
  reports: reports/pick_place
record:
  episodes: 60
train:
  steps: 3000
  batch_size: 32
eval:
  episodes: 30
report:
  policies: [bc, act, diffusion, flow]
