name: act
n_obs_steps: 1          # ACT reads the current frame only
horizon: 32
n_action_steps: 16
cameras: null
normalization: {STATE: mean_std, VISUAL: mean_std, ACTION: mean_std}
state: true            # false: cameras only
environment_state: false  # true: also read the simulator's object poses (an oracle; deploy asks the robot)
state_noise: 0.0       # training-time noise on the normalised state (std)
vision:                 # ACT attends to the feature map: keypoints and feature_dim are unused
  channels: [32, 64, 128]
  blocks: 1
  norm: group
  maxpool: true
  keypoints: 32
  feature_dim: 64
  resize: null          # [h, w]: frames scaled to this size before the crop (null: as recorded)
  crop: null
  pretrained: null
lr: 5.0e-4              # short CPU runs; act_gpu: 1e-5 (the paper's)
weight_decay: 1.0e-4
steps_factor: 1.0        # trains round(steps_factor x train.steps) steps
mask_padding: true      # ACT's choice: padded steps past the episode end are not learnt
task_words: []
film: false            # true: the task conditions the camera encoder (FiLM)
use_ema: false
ema_power: 0.75
ema_max_decay: 0.9999
dim_model: 128
n_heads: 4
dim_feedforward: 256
n_encoder_layers: 2
n_decoder_layers: 1
n_vae_encoder_layers: 1   # a 2-D task: 26% less step time than 2 layers, 90% over 3 seeds (reports/seeds/default)
latent_dim: 32
use_vae: true
kl_weight: 10.0
dropout: 0.0            # its RNG costs half a CPU step; act_gpu: 0.1
temporal_ensemble_coeff: null
