# CPU defaults; train=gpu for long runs on GPUs.
steps: 1500
batch_size: 64
lr: null
weight_decay: null
betas: [0.95, 0.999]
warmup_steps: 100
min_lr_ratio: 0.0
grad_clip: 10.0
precision: 32-true
compile: false          # measured on 2 CPU cores: docs/notes/speed.md
channels_last: true    # NHWC convolutions: a ResNet-18 step 1.1-1.3x faster on 2 CPU threads (benchmarks/channels_last.py)
seed: 0
deterministic: true
accelerator: auto
devices: auto
strategy: auto
num_nodes: 1
loader:
  mode: auto            # the frame cache when it fits cache_gb, else streaming
  cache_gb: null        # null: half the free disk under $ROBO_CACHE_DIR, at most $ROBO_CACHE_MAX_GB
  workers: null         # decoding threads; null: one per core
  segment_frames: 32
  shuffle_segments: 32
threads: null           # every core: DVC runs one stage at a time (ACT 1.45x faster on 2 cores than 1 thread)
resume: false
stop_after: null
save_every: 500
keep_checkpoints: 2
log_every: 25
val_episodes: 0         # episodes held out of training for a validation loss, spread evenly; 0: none
val_every: 500          # steps between validations (a multiple of log_every), and at the last step
val_batches: 8          # batches per validation, at most one pass over the held-out windows
