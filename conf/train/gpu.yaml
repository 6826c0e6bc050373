# Paper-scale training on GPUs; add train.strategy=ddp train.devices=N for several GPUs.
defaults:
  - default
  - _self_

steps: 100000
warmup_steps: 500
precision: bf16-mixed   # mixed precision on recent GPUs
deterministic: false    # fast (non-deterministic) CUDA kernels
accelerator: gpu
loader:
  workers: 8            # decoding threads for the cache or the stream
save_every: 5000
log_every: 100
