paths:
  root: pipelines/metaworld/data
  reports: pipelines/metaworld/reports
  calibration: pipelines/metaworld/data/calibration
  raw_dataset: pipelines/metaworld/data/raw
  validation: pipelines/metaworld/reports/validate.json
  annotated_dataset: pipelines/metaworld/data/annotated
  edited_dataset: pipelines/metaworld/data/edited
  dataset: pipelines/metaworld/data/dataset
  checkpoints: pipelines/metaworld/data/checkpoints
  checkpoint: pipelines/metaworld/data/checkpoints/diffusion
  trainings: pipelines/metaworld/reports/train
  training: pipelines/metaworld/reports/train/diffusion
  evaluations: pipelines/metaworld/reports/eval
  evaluation: pipelines/metaworld/reports/eval/diffusion
  rollouts: pipelines/metaworld/reports/eval/diffusion/rollouts/dataset
  report: pipelines/metaworld/reports/report
  deployments: pipelines/metaworld/reports/deploy
  deployment: pipelines/metaworld/reports/deploy/diffusion
env:
  name: metaworld
  task: do the named Meta-World task
  instructions:
  - '{goal}'
  - please {goal}
  - 'your task: {goal}'
  heldout_instructions:
  - now {goal}
  - '{goal}, please'
  heldout_families: {}
  fps: 80
  physics_substeps: 5
  episode_seconds: 2.5
  cameras: []
  image_size: 96
  tasks:
  - reach-v3
  - push-v3
  - pick-place-v3
  - door-open-v3
  - drawer-open-v3
  - drawer-close-v3
  - button-press-topdown-v3
  - peg-insert-side-v3
  - window-open-v3
  - window-close-v3
  goals: benchmark
  benchmark_seed: 0
robot:
  name: direct
  id: direct_0
teleop:
  name: scripted
policy:
  name: diffusion
  n_obs_steps: 2
  horizon: 16
  n_action_steps: 8
  cameras: null
  normalization:
    STATE: min_max
    VISUAL: mean_std
    ACTION: min_max
  state: true
  environment_state: false
  state_noise: 0.0
  vision:
    channels:
    - 32
    - 64
    - 128
    blocks: 1
    norm: group
    maxpool: true
    keypoints: 32
    feature_dim: 64
    resize: null
    crop: null
    pretrained: null
  lr: 0.001
  weight_decay: 1.0e-06
  steps_factor: 1.0
  mask_padding: false
  task_words: []
  film: false
  use_ema: true
  ema_power: 0.75
  ema_max_decay: 0.9999
  down_dims:
  - 32
  - 64
  - 128
  kernel_size: 5
  n_groups: 8
  time_embed_dim: 128
  num_inference_steps: 10
  num_train_timesteps: 100
  beta_schedule: squaredcos_cap_v2
  beta_start: 0.0001
  beta_end: 0.02
  prediction_type: sample
  clip_sample: true
  clip_sample_range: 1.0
tracking:
  enabled: true
  uri: null
  experiment: robo
  required: true
pipeline:
  policies:
  - bc
  - flow
  - flow_task_id
  - vla
  deployed: []
calibrate:
  overwrite: true
  min_range_ticks: 200
  sweep_seconds: 1.5
record:
  episodes: 100
  seed: 0
  resume: false
  overwrite: false
  discard_failed: true
  max_attempts: 5
  instructions_per_scene: 1
  realtime: false
  video_codec: h264
  max_file_mb: 0.5
import:
  source: null
  layout: auto
  fps: null
  task: null
  state_keys: null
  cameras: null
  robot_type: null
  overwrite: false
  video_codec: h264
  max_file_mb: 0.5
validate:
  dataset: pipelines/metaworld/data/raw
  check_videos: true
  tolerance_s: 0.0001
  stats_rtol: 0.0001
  calibration: pipelines/metaworld/data/calibration/direct_0.json
  calibration_margin: 0.0
  clear_quarantine: false
annotate:
  source: template
  file: null
  templates:
  - '{goal}'
  - please {goal}
  - 'your task: {goal}'
edit:
  inputs:
  - pipelines/metaworld/data/annotated
  keep: null
  delete: null
  split: null
  seed: 0
  remove_features: []
  rename_features: {}
  overwrite: false
stats:
  image_samples_per_episode: 20
  bins: 4096
  compact: true
train:
  steps: 2000
  batch_size: 64
  lr: null
  weight_decay: null
  betas:
  - 0.95
  - 0.999
  warmup_steps: 100
  min_lr_ratio: 0.0
  grad_clip: 10.0
  precision: 32-true
  compile: false
  channels_last: true
  seed: 0
  deterministic: true
  accelerator: auto
  devices: auto
  strategy: auto
  num_nodes: 1
  loader:
    mode: auto
    cache_gb: null
    workers: null
    segment_frames: 32
    shuffle_segments: 32
  threads: 1
  resume: false
  stop_after: null
  save_every: 500
  keep_checkpoints: 2
  log_every: 25
  val_episodes: 0
  val_every: 500
  val_batches: 8
eval:
  episodes: 30
  seed: 100000
  workers: 2
  videos: 3
  n_action_steps: null
  temporal_ensemble: null
  num_inference_steps: null
  guidance_scale: null
  rtc: false
  instructions: both
  ablations:
  - blank
  - swap
  ablation_episodes: 10
  camera_codec: false
  save_dataset: false
  overlay_demos: 40
  device: cpu
report:
  title: Policy comparison
deploy:
  action: serve
  host: 127.0.0.1
  port: 8000
  token_env: ROBO_DEPLOY_TOKEN
  token_file: null
  tls_cert_file: null
  tls_key_file: null
  tls_ca_file: null
  max_frame_mb: 16.0
  max_connections: 16
  workers: 1
  max_instruction_chars: 1000
  mode: async
  chunk_threshold: 0.5
  similarity: 0.01
  aggregate: weighted_average
  rtc: false
  rtc_guidance: estimate
  deadline_ms: 1000.0
  instruction: null
  episodes: 2
  seed: 300000
  extra_latency_ms: 0.0
  latencies_ms:
  - 300.0
  modes:
  - sync
  - async
  - async_rtc
  episode_seconds: 10.0
policies:
  bc:
    name: bc
    n_obs_steps: 1
    horizon: 16
    n_action_steps: 8
    cameras: null
    normalization:
      STATE: min_max
      VISUAL: mean_std
      ACTION: min_max
    state: true
    environment_state: false
    state_noise: 0.0
    vision:
      channels:
      - 32
      - 64
      - 128
      blocks: 1
      norm: group
      maxpool: true
      keypoints: 32
      feature_dim: 64
      resize: null
      crop: null
      pretrained: null
    lr: 0.001
    weight_decay: 1.0e-06
    steps_factor: 1.0
    mask_padding: false
    task_words: []
    film: false
    use_ema: false
    ema_power: 0.75
    ema_max_decay: 0.9999
    hidden_dims:
    - 256
    - 256
    - 256
    dropout: 0.0
  act:
    name: act
    n_obs_steps: 1
    horizon: 32
    n_action_steps: 16
    cameras: null
    normalization:
      STATE: mean_std
      VISUAL: mean_std
      ACTION: mean_std
    state: true
    environment_state: false
    state_noise: 0.0
    vision:
      channels:
      - 32
      - 64
      - 128
      blocks: 1
      norm: group
      maxpool: true
      keypoints: 32
      feature_dim: 64
      resize: null
      crop: null
      pretrained: null
    lr: 0.0005
    weight_decay: 0.0001
    steps_factor: 1.0
    mask_padding: true
    task_words: []
    film: false
    use_ema: false
    ema_power: 0.75
    ema_max_decay: 0.9999
    dim_model: 128
    n_heads: 4
    dim_feedforward: 256
    n_encoder_layers: 2
    n_decoder_layers: 1
    n_vae_encoder_layers: 1
    latent_dim: 32
    use_vae: true
    kl_weight: 10.0
    dropout: 0.0
    temporal_ensemble_coeff: null
  diffusion:
    name: diffusion
    n_obs_steps: 2
    horizon: 16
    n_action_steps: 8
    cameras: null
    normalization:
      STATE: min_max
      VISUAL: mean_std
      ACTION: min_max
    state: true
    environment_state: false
    state_noise: 0.0
    vision:
      channels:
      - 32
      - 64
      - 128
      blocks: 1
      norm: group
      maxpool: true
      keypoints: 32
      feature_dim: 64
      resize: null
      crop: null
      pretrained: null
    lr: 0.001
    weight_decay: 1.0e-06
    steps_factor: 1.0
    mask_padding: false
    task_words: []
    film: false
    use_ema: true
    ema_power: 0.75
    ema_max_decay: 0.9999
    down_dims:
    - 32
    - 64
    - 128
    kernel_size: 5
    n_groups: 8
    time_embed_dim: 128
    num_inference_steps: 10
    num_train_timesteps: 100
    beta_schedule: squaredcos_cap_v2
    beta_start: 0.0001
    beta_end: 0.02
    prediction_type: sample
    clip_sample: true
    clip_sample_range: 1.0
  flow:
    name: flow
    n_obs_steps: 2
    horizon: 16
    n_action_steps: 8
    cameras: null
    normalization:
      STATE: min_max
      VISUAL: mean_std
      ACTION: min_max
    state: true
    environment_state: false
    state_noise: 0.0
    vision:
      channels:
      - 32
      - 64
      - 128
      blocks: 1
      norm: group
      maxpool: true
      keypoints: 32
      feature_dim: 64
      resize: null
      crop: null
      pretrained: null
    lr: 0.001
    weight_decay: 1.0e-06
    steps_factor: 1.0
    mask_padding: false
    task_words: []
    film: false
    use_ema: true
    ema_power: 0.75
    ema_max_decay: 0.9999
    down_dims:
    - 32
    - 64
    - 128
    kernel_size: 5
    n_groups: 8
    time_embed_dim: 128
    num_inference_steps: 10
    time_beta_alpha: 1.5
    time_beta_beta: 1.0
    time_max: 0.999
    time_scale: 1000.0
    prediction_type: velocity
    clip_sample: false
    clip_sample_range: 1.0
  vla:
    name: vla
    n_obs_steps: 1
    horizon: 16
    n_action_steps: 8
    cameras: null
    normalization:
      STATE: min_max
      VISUAL: mean_std
      ACTION: min_max
    state: true
    environment_state: false
    state_noise: 0.0
    vision:
      channels:
      - 32
      - 64
      - 128
      blocks: 1
      norm: group
      maxpool: true
      keypoints: 32
      feature_dim: 64
      resize: null
      crop: null
      pretrained: null
    lr: 0.0005
    weight_decay: 0.0001
    steps_factor: 1.0
    mask_padding: false
    task_words: []
    film: false
    use_ema: false
    ema_power: 0.75
    ema_max_decay: 0.9999
    encoder: all-MiniLM-L6-v2
    max_tokens: 24
    dim_model: 128
    n_heads: 4
    dim_feedforward: 256
    n_prefix_layers: 2
    n_expert_layers: 3
    image_grid: 4
    keypoint_tokens: false
    entity_tokens: false
    entity_grounding: false
    grounding_contrast: false
    instruction_tokens: true
    dropout: 0.0
    num_inference_steps: 10
    time_beta_alpha: 1.5
    time_beta_beta: 1.0
    time_max: 0.999
    blind: false
    instruction_dropout: 0.0
    guidance_scale: 1.0
    backbone:
      path: null
      layers: null
      freeze: true
      dtype: float32
  flow_task_id:
    name: flow
    n_obs_steps: 2
    horizon: 16
    n_action_steps: 8
    cameras: null
    normalization:
      STATE: min_max
      VISUAL: mean_std
      ACTION: min_max
    state: true
    environment_state: false
    state_noise: 0.0
    vision:
      channels:
      - 32
      - 64
      - 128
      blocks: 1
      norm: group
      maxpool: true
      keypoints: 32
      feature_dim: 64
      resize: null
      crop: null
      pretrained: null
    lr: 0.001
    weight_decay: 1.0e-06
    steps_factor: 1.0
    mask_padding: false
    task_words:
    - reach
    - push
    - pick
    - door
    - drawer
    - open
    - close
    - button
    - peg
    - window
    film: false
    use_ema: true
    ema_power: 0.75
    ema_max_decay: 0.9999
    down_dims:
    - 32
    - 64
    - 128
    kernel_size: 5
    n_groups: 8
    time_embed_dim: 128
    num_inference_steps: 10
    time_beta_alpha: 1.5
    time_beta_beta: 1.0
    time_max: 0.999
    time_scale: 1000.0
    prediction_type: velocity
    clip_sample: false
    clip_sample_range: 1.0
