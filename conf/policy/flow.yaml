# flow: flow matching on the diffusion backbone (same U-Net and conditioning, a fair comparison):
# straight noise-to-action path, velocity target, pi0 time sampling, Euler integration.
name: flow
n_obs_steps: 2          # observation frames the policy reads (the current and previous one)
horizon: 16             # actions per chunk, starting at the oldest observation frame
n_action_steps: 8       # actions executed per chunk (from the current frame on)
cameras: null           # camera names to use; null: every camera of the dataset; []: state only
normalization:          # per feature type (STATE, VISUAL, ACTION) or exact feature key
  STATE: min_max        # mean_std | min_max (to [-1, 1]) | identity
  VISUAL: mean_std
  ACTION: min_max
vision:                 # camera encoder: small ResNet + spatial-softmax keypoints
  channels: [32, 64, 128]   # width of each ResNet stage
  blocks: 1             # residual blocks per stage
  norm: group           # group | batch
  maxpool: true         # stem max-pool: 96x96 images -> 6x6 keypoint maps, 5x cheaper
  keypoints: 32         # spatial-softmax keypoints per camera
  feature_dim: 64       # features per camera
  crop: null            # [h, w] random crop in training, centre crop at inference
  pretrained: null      # local .safetensors with encoder weights; null: random init
lr: 1.0e-3              # AdamW lr (train.lr overrides); 1e-3 for short CPU runs, flow_gpu: 1e-4
weight_decay: 1.0e-6    # AdamW weight decay (train.weight_decay overrides)
mask_padding: false     # true: steps past the episode end are left out of the loss; false: learnt (hold at the goal)
use_ema: true           # serve an exponential moving average of the weights
ema_power: 0.75         # EMA warm-up: decay = 1 - (1 + step) ** -power
ema_max_decay: 0.9999   # EMA decay cap
down_dims: [32, 64, 128]    # U-Net widths per level (1.4 M parameters; [64, 128, 256]: 4.5 M)
kernel_size: 5          # temporal convolution kernel
n_groups: 8             # GroupNorm groups
time_embed_dim: 128     # time embedding size
num_inference_steps: 10 # Euler steps from noise (tau = 0) to actions (tau = 1)
time_beta_alpha: 1.5    # training times tau = time_max * (1 - Beta(alpha, beta))
time_beta_beta: 1.0
time_max: 0.999         # s: the largest training time
time_scale: 1000.0      # tau enters the sinusoidal embedding as tau * time_scale
