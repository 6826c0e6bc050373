# Training on the Lightning Trainer (CPU defaults). The checkpoint goes to paths.checkpoint.
steps: 1500             # optimiser steps in total (a resumed run ends at the same step)
batch_size: 64          # samples per step and device
lr: null                # AdamW learning rate; null: the policy's lr
weight_decay: null      # AdamW weight decay; null: the policy's weight_decay
betas: [0.95, 0.999]    # AdamW betas
warmup_steps: 100       # linear warm-up steps, then cosine decay
min_lr_ratio: 0.0       # the cosine ends at min_lr_ratio * lr
grad_clip: 10.0         # max gradient norm; 0 disables clipping
precision: 32-true      # 32-true | bf16-mixed | 16-mixed
seed: 0                 # weights, data order and noise
deterministic: true     # deterministic kernels (needed for exact resume equivalence)
accelerator: auto       # auto | cpu | gpu
devices: auto           # auto | N | "0,1"
strategy: auto          # auto | ddp (several GPUs or nodes; the same config scales out)
num_nodes: 1            # nodes for DDP
num_workers: 0          # data-loader worker processes (0: load in the training process)
threads: null           # torch CPU threads; null: every core (DVC runs one stage at a time); 1 for
                        # jobs run side by side (dvc queue start -j 2): they oversubscribe otherwise
resume: false           # continue from the checkpoint at paths.checkpoint
stop_after: null        # stop (with a checkpoint) after this step, e.g. for a time-limited job
save_every: 500         # checkpoint every N steps and at the end
log_every: 25           # log loss, lr, samples/s every N steps
metrics_file: null      # DVC metrics JSON; null: <paths.checkpoint>_metrics.json (next to the folder)
curve_file: null        # DVC plot TSV (step, loss, lr); null: <paths.checkpoint>_loss.tsv
