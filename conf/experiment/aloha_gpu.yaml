# @package _global_
# ALOHA transfer-cube at the ACT paper's scale on a GPU: 50 scripted demonstrations at gym-aloha's
# 480 x 640, the *_gpu policy presets and the gpu trainer. Needs .venv-aloha.
#   robo compose +experiment=aloha_gpu -o pipelines/aloha/params.yaml
defaults:
  - override /env: aloha_transfer_cube
  - override /robot: direct
  - override /train: gpu
  - override /policy@policies.act: act_gpu
  - override /policy@policies.diffusion: diffusion_gpu
paths:
  root: pipelines/aloha/data
  reports: pipelines/aloha/reports
env:
  image_size: 480
  image_width: 640
record:
  episodes: 50
eval:
  episodes: 50
  camera_codec: true
  workers: 8
pipeline:
  policies: [act, diffusion]
  deployed: []
