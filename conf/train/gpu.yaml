# Paper-scale training on GPUs; add train.strategy=ddp train.devices=N for several GPUs.
defaults:
  - default
  - _self_

steps: 100000
warmup_steps: 500
precision: bf16-mixed   # mixed precision on recent GPUs
deterministic: false    # fast (non-deterministic) CUDA kernels
accelerator: gpu
num_workers: 8          # video decoding happens in the workers
save_every: 5000
log_every: 100
