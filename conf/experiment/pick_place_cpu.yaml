# @package _global_
# pick_place with both cameras, sized for a 2-core CPU (dvc repro took 35 minutes here; README).
# Composed into pipelines/pick_place/params.yaml by:
#   robo compose +experiment=pick_place_cpu -o pipelines/pick_place/params.yaml
defaults:
  - override /env: pick_place
env:
  # The demos grasp up to ~30 degrees off the cube's axis and still carry it (std 0.5 rad): a
  # policy's imprecise roll then leads to a grasp the data shows, not to letting go (README).
  expert_roll_noise: 0.5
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
# Each chunked policy executes its whole chunk before predicting the next. On the same checkpoints,
# against half chunks: act 67% -> 93% (32 of 32 instead of 16), diffusion 34% -> 50% and flow
# 18% -> 36% (15 of 15 instead of 8), over 3 training seeds. Diffusion and flow also predict 32
# steps as act does, 31 of 31 executed: diffusion 77%, flow 58% over 3 seeds; with the off-axis
# demos above, diffusion 98% and flow 90% over 3 seeds (README, fourth round).
policies:
  bc:
    vision: {channels: [16, 32, 64]}
  act:
    n_vae_encoder_layers: 2   # as measured (the obstacle preset has 1)
    n_action_steps: 32
    vision: {channels: [16, 32, 64]}
  diffusion:
    horizon: 32
    n_action_steps: 31
    vision: {channels: [16, 32, 64]}
  flow:
    horizon: 32
    n_action_steps: 31
    vision: {channels: [16, 32, 64]}
