# Diffusion Policy at paper scale for a GPU (Chi et al., CNN variant): U-Net [256, 512, 1024]
# (about 63 M parameters) and a ResNet-18-layout camera encoder with random crops.
# Use with train=gpu: `robo train policy=diffusion_gpu train=gpu`.
defaults:
  - diffusion
  - _self_

lr: 1.0e-4              # paper lr for long GPU runs
prediction_type: epsilon    # the paper's choice for long runs
down_dims: [256, 512, 1024]   # paper widths
vision:
  channels: [64, 128, 256, 512]  # ResNet-18 stages
  blocks: 2             # ResNet-18: two blocks per stage
  norm: group           # GroupNorm as in the paper (batch: load ResNet-18 weights unchanged)
  maxpool: true         # ResNet-18 stem
  keypoints: 32
  feature_dim: 64
  crop: [84, 84]        # random 84x84 crops of 96x96 images
