# ACT at paper scale for a GPU (Zhao et al.): width 512, 8 heads, chunk 100, ResNet-18 layout.
# Use with train=gpu and a small lr: `robo train policy=act_gpu train=gpu`.
defaults:
  - act
  - _self_

horizon: 100            # chunk size of the paper
n_action_steps: 100     # execute the whole chunk (or 1 with temporal_ensemble_coeff: 0.01)
dim_model: 512
n_heads: 8
dim_feedforward: 3200
n_encoder_layers: 4
n_decoder_layers: 1     # the reference implementation effectively uses one decoder layer
n_vae_encoder_layers: 4
lr: 1.0e-5
dropout: 0.1
vision:
  channels: [64, 128, 256, 512]  # ResNet-18 stages
  blocks: 2
  norm: batch           # batch: ResNet-18 weights (vision.pretrained) load unchanged
  maxpool: true
