# @package _global_
# ALOHA transfer-cube (gym-aloha) with its top camera at 96 x 128, sized for a 2-core CPU.
# Needs .venv-aloha (bash scripts/setup.sh aloha). Composed into pipelines/aloha/params.yaml by:
#   robo compose +experiment=aloha_cpu -o pipelines/aloha/params.yaml
defaults:
  - override /env: aloha_transfer_cube
  - override /robot: direct             # the benchmark's own 14 joint targets: no servo bus
paths:
  root: pipelines/aloha/data            # inside the pipeline's own DVC project (robo pipeline aloha)
  reports: pipelines/aloha/reports
record:
  episodes: 50                          # the ACT paper's count of scripted demonstrations
train:
  steps: 8000                           # act: 44% at 3,000 steps (chunk 32), 74% at 8,000 (docs/notes/speed.md)
  batch_size: 32
  threads: 2
eval:
  episodes: 50
  camera_codec: true                    # frames as training decoded them (pick_place: +9 to +11.5 points)
pipeline:
  policies: [act, diffusion]            # the two the ACT and Diffusion Policy papers report on this task
  deployed: []
policies:
  act:
    n_vae_encoder_layers: 2   # as measured (the obstacle preset has 1)
    vision: {channels: [16, 32, 64]}
    horizon: 100              # the ACT paper's chunk (2 s at 50 fps): the weakest seed 62% -> 86% at 8,000 steps
    n_action_steps: 50        # half of it executed before the next chunk
  diffusion:
    vision: {channels: [16, 32, 64]}
    steps_factor: 0.375       # 3,000 steps, as before: its step costs 2.4x act's; reported beside act
