name: diffusion
n_obs_steps: 2
horizon: 16
n_action_steps: 8
cameras: null
normalization: {STATE: min_max, VISUAL: mean_std, ACTION: min_max}   # diffusion samples in [-1, 1]: keep ACTION min_max
state: true            # false: cameras only
environment_state: false  # true: also read the simulator's object poses (an oracle; deploy asks the robot)
state_noise: 0.0       # training-time noise on the normalised state (std)
vision:
  channels: [32, 64, 128]
  blocks: 1
  norm: group           # the paper replaces BatchNorm with GroupNorm
  maxpool: true
  keypoints: 32
  feature_dim: 64
  resize: null          # [h, w]: frames scaled to this size before the crop (null: as recorded)
  crop: null
  pretrained: null
lr: 1.0e-3              # short CPU runs; diffusion_gpu: 1e-4
weight_decay: 1.0e-6
steps_factor: 1.0        # trains round(steps_factor x train.steps) steps
mask_padding: false
task_words: []          # e.g. [red, green, blue, left, right]: a task-id control (no language)
film: false            # true: the task conditions the camera encoder (FiLM)
use_ema: true
ema_power: 0.75
ema_max_decay: 0.9999
down_dims: [32, 64, 128]
kernel_size: 5
n_groups: 8
time_embed_dim: 128
num_inference_steps: 10
num_train_timesteps: 100
beta_schedule: squaredcos_cap_v2
beta_start: 1.0e-4
beta_end: 0.02
prediction_type: sample # on short CPU runs sample commits to one mode where epsilon blends them (obstacle: 100% vs 68-94%)
clip_sample: true
clip_sample_range: 1.0
