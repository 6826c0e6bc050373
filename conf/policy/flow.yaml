name: flow
n_obs_steps: 2
horizon: 16
n_action_steps: 8
cameras: null
normalization: {STATE: min_max, VISUAL: mean_std, ACTION: min_max}
state: true            # false: cameras only
environment_state: false  # true: also read the simulator's object poses (an oracle; deploy asks the robot)
state_noise: 0.0       # training-time noise on the normalised state (std)
vision:
  channels: [32, 64, 128]
  blocks: 1
  norm: group
  maxpool: true
  keypoints: 32
  feature_dim: 64
  resize: null          # [h, w]: frames scaled to this size before the crop (null: as recorded)
  crop: null
  pretrained: null
lr: 1.0e-3              # short CPU runs; flow_gpu: 1e-4
weight_decay: 1.0e-6
steps_factor: 1.0        # trains round(steps_factor x train.steps) steps
mask_padding: false
task_words: []          # e.g. [red, green, blue, left, right]: a task-id control (no language)
film: false            # true: the task conditions the camera encoder (FiLM)
use_ema: true
ema_power: 0.75
ema_max_decay: 0.9999
down_dims: [32, 64, 128]   # the same backbone as diffusion: a fair comparison
kernel_size: 5
n_groups: 8
time_embed_dim: 128
num_inference_steps: 10
time_beta_alpha: 1.5    # pi0's time sampling: more weight on the noisy end
time_beta_beta: 1.0
time_max: 0.999
time_scale: 1000.0
prediction_type: velocity   # pi0's; sample: the clean chunk, as diffusion's CPU default
clip_sample: false
clip_sample_range: 1.0
