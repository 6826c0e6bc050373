# Flow matching at paper scale for a GPU: the same backbone as diffusion_gpu (fair comparison).
# Use with train=gpu: `robo train policy=flow_gpu train=gpu`.
defaults:
  - flow
  - _self_

lr: 1.0e-4              # paper lr for long GPU runs
down_dims: [256, 512, 1024]   # as diffusion_gpu
vision:
  channels: [64, 128, 256, 512]  # ResNet-18 stages
  blocks: 2
  norm: group
  maxpool: true
  keypoints: 32
  feature_dim: 64
  crop: [84, 84]
