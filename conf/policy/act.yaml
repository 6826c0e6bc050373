# act: Action Chunking with Transformers, a conditional VAE over action chunks. The encoder over
# the chunk runs in training only; at inference z = 0.
name: act
n_obs_steps: 1          # ACT reads the current frame only
horizon: 32             # chunk size: actions predicted per chunk
n_action_steps: 16      # actions executed per chunk (1 with temporal ensembling)
cameras: null           # camera names to use; null: every camera of the dataset; []: state only
normalization:          # per feature type (STATE, VISUAL, ACTION) or exact feature key
  STATE: mean_std       # mean_std | min_max (to [-1, 1]) | identity
  VISUAL: mean_std
  ACTION: mean_std
vision:                 # camera encoder; ACT reads its feature map as tokens
  channels: [32, 64, 128]   # width of each ResNet stage
  blocks: 1             # residual blocks per stage
  norm: group           # group | batch
  maxpool: true         # stem max-pool: 96x96 images -> 6x6 keypoint maps, 5x cheaper
  keypoints: 32         # (unused by act: it attends to the feature map)
  feature_dim: 64       # (unused by act)
  crop: null            # [h, w] random crop in training, centre crop at inference
  pretrained: null      # local .safetensors with encoder weights; null: random init
lr: 5.0e-4              # AdamW lr (train.lr overrides); 5e-4 for short CPU runs, act_gpu: 1e-5
weight_decay: 1.0e-4    # AdamW weight decay (train.weight_decay overrides)
mask_padding: true     # true: steps past the episode end are left out of the loss; false: learnt (hold at the goal)
use_ema: false          # serve an exponential moving average of the weights
ema_power: 0.75         # EMA warm-up: decay = 1 - (1 + step) ** -power
ema_max_decay: 0.9999   # EMA decay cap
dim_model: 128          # transformer width
n_heads: 4              # attention heads
dim_feedforward: 256    # feed-forward width
n_encoder_layers: 2     # encoder layers over [z, state, image tokens]
n_decoder_layers: 1     # decoder layers (chunk queries attend to the encoder)
n_vae_encoder_layers: 2 # layers of the posterior encoder over [CLS, state, actions]
latent_dim: 32          # size of the style variable z
use_vae: true           # false: plain transformer regression with z = 0
kl_weight: 10.0         # weight of the KL term next to the L1 reconstruction
dropout: 0.0            # transformer dropout (its RNG costs half a CPU step; act_gpu: 0.1)
temporal_ensemble_coeff: null  # e.g. 0.01: predict every step, average chunks (n_action_steps: 1)
