# @package _global_
# pick_place with both cameras, sized for a 2-core CPU (about 40 minutes end to end here).
# Composed into pipelines/pick_place/params.yaml by:
#   robo compose +experiment=pick_place_cpu -o pipelines/pick_place/params.yaml
defaults:
  - override /env: pick_place
paths:
  root: pipelines/pick_place/data       # inside the pipeline's own DVC project (robo pipeline pick_place)
  reports: pipelines/pick_place/reports
record:
  episodes: 60            # not 200: at 3000 steps 200 scored lower (act 60%, diffusion 20% against 82%, 30%; README)
train:
  steps: 3000
  batch_size: 32
eval:
  episodes: 30
  camera_codec: true      # frames as training decoded them: +9 and +11.5 points for act here (README)
pipeline:
  policies: [bc, act, diffusion, flow]   # one task, one instruction: vla is compared on obstacle
  deployed: [act, diffusion]             # the best one here, and the one with real-time chunking
# Half-width camera encoders ([16, 32, 64] instead of [32, 64, 128]): diffusion's step on two
# 96x96 cameras drops from 0.41 s to 0.22 s here, which buys 3000 steps for each policy.
policies:
  bc:
    vision: {channels: [16, 32, 64]}
  act:
    vision: {channels: [16, 32, 64]}
  diffusion:
    vision: {channels: [16, 32, 64]}
  flow:
    vision: {channels: [16, 32, 64]}
