# diffusion: Diffusion Policy. A 1-D temporal conv U-Net with FiLM conditioning on the observation
# window denoises the action chunk: DDPM training, DDIM sampling, EMA weights.
name: diffusion
n_obs_steps: 2          # observation frames the policy reads (the current and previous one)
horizon: 16             # actions per chunk, starting at the oldest observation frame
n_action_steps: 8       # actions executed per chunk (from the current frame on)
cameras: null           # camera names to use; null: every camera of the dataset; []: state only
normalization:          # per feature type (STATE, VISUAL, ACTION) or exact feature key
  STATE: min_max        # mean_std | min_max (to [-1, 1]) | identity
  VISUAL: mean_std
  ACTION: min_max       # diffusion samples in [-1, 1]: keep min_max
vision:                 # camera encoder: small ResNet + spatial-softmax keypoints
  channels: [32, 64, 128]   # width of each ResNet stage
  blocks: 1             # residual blocks per stage
  norm: group           # group | batch (group: the paper replaces BatchNorm)
  maxpool: true         # stem max-pool: 96x96 images -> 6x6 keypoint maps, 5x cheaper
  keypoints: 32         # spatial-softmax keypoints per camera
  feature_dim: 64       # features per camera
  crop: null            # [h, w] random crop in training, centre crop at inference
  pretrained: null      # local .safetensors with encoder weights; null: random init
lr: 1.0e-3              # AdamW lr (train.lr overrides); 1e-3 for short CPU runs, diffusion_gpu: 1e-4
weight_decay: 1.0e-6    # AdamW weight decay (train.weight_decay overrides)
mask_padding: false     # true: steps past the episode end are left out of the loss; false: learnt (hold at the goal)
use_ema: true           # serve an exponential moving average of the weights
ema_power: 0.75         # EMA warm-up: decay = 1 - (1 + step) ** -power
ema_max_decay: 0.9999   # EMA decay cap
down_dims: [32, 64, 128]    # U-Net widths per level (1.4 M parameters; [64, 128, 256]: 4.5 M)
kernel_size: 5          # temporal convolution kernel
n_groups: 8             # GroupNorm groups
time_embed_dim: 128     # diffusion-step embedding size
num_inference_steps: 10 # DDIM steps at inference
num_train_timesteps: 100    # DDPM steps in training
beta_schedule: squaredcos_cap_v2  # squaredcos_cap_v2 | linear | scaled_linear
beta_start: 1.0e-4      # linear schedules only
beta_end: 0.02          # linear schedules only
prediction_type: sample # sample (predict the actions) | epsilon (predict the noise); on short CPU runs
                        # sample commits to one mode where epsilon blends them (obstacle: 100% vs 68-94%)
clip_sample: true       # clip the predicted clean chunk to the normalised range
clip_sample_range: 1.0  # clip bound
