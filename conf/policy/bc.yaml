# bc: an MLP regresses a chunk of actions with MSE. It predicts the mean of the demonstrations,
# so on a bimodal task (left or right around the obstacle) it averages the modes: the baseline.
name: bc
n_obs_steps: 1          # observation frames the policy reads (the current one)
horizon: 16             # actions predicted per chunk, from the current step on
n_action_steps: 8       # actions executed before predicting the next chunk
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
lr: 1.0e-3              # AdamW learning rate (train.lr overrides)
weight_decay: 1.0e-6    # AdamW weight decay (train.weight_decay overrides)
mask_padding: false     # true: steps past the episode end are left out of the loss; false: learnt (hold at the goal)
use_ema: false          # serve an exponential moving average of the weights
ema_power: 0.75         # EMA warm-up: decay = 1 - (1 + step) ** -power
ema_max_decay: 0.9999   # EMA decay cap
hidden_dims: [256, 256, 256]  # MLP hidden layer widths
dropout: 0.0            # dropout after each hidden layer
