"""Where a training run executes: Lightning Fabric for accelerators, several devices or processes and
reduced precision; the same loop on one CPU process without it otherwise. Fabric's import alone
costs about 5 s here (it pulls in torch._dynamo, torchmetrics and scipy), a tenth of a default
pipeline's training stage; on one CPU process in full precision Fabric's calls are plain torch calls,
and `Plain` makes exactly those (tests/train/test_devices.py: the same weights either way).
"""

from __future__ import annotations

import os
from typing import Any

import torch


class Plain:
    """Fabric's interface as the trainer uses it, for one process on the CPU in 32-bit floats."""

    global_rank, world_size, is_global_zero = 0, 1, True
    device = torch.device("cpu")

    def launch(self) -> None:
        pass

    def setup(self, module: torch.nn.Module, optimizer: torch.optim.Optimizer):
        return module, optimizer

    def to_device(self, batch: Any) -> Any:
        return batch  # the loader's tensors are on the CPU already

    def backward(self, loss: torch.Tensor) -> None:
        loss.backward()

    def clip_gradients(self, module: torch.nn.Module, optimizer, max_norm: float) -> torch.Tensor:
        # as Fabric clips in full precision: a non-finite norm is an error, not a silent NaN step
        return torch.nn.utils.clip_grad_norm_(module.parameters(), max_norm, error_if_nonfinite=True)

    def barrier(self) -> None:
        pass

    def all_reduce(self, tensor: torch.Tensor, reduce_op: str = "mean") -> torch.Tensor:
        return tensor


def plain_fits(options) -> bool:
    """True when the run is one process on the CPU in full precision, where Fabric adds nothing."""
    if str(options.accelerator) not in ("auto", "cpu") or str(options.devices) not in ("auto", "1"):
        return False
    if str(options.strategy) != "auto" or int(options.num_nodes) != 1 or str(options.precision) != "32-true":
        return False
    for launcher in ("WORLD_SIZE", "SLURM_NTASKS"):  # torchrun's or SLURM's processes: Fabric joins the group
        if int(os.environ.get(launcher, "1") or 1) > 1:
            return False
    # accelerator=auto picks a GPU (or Apple's MPS) when there is one: that is Fabric's job
    return str(options.accelerator) == "cpu" or not (torch.cuda.is_available() or torch.backends.mps.is_available())


def runtime(options):
    """Plain() where it fits, else a Fabric for the options."""
    if plain_fits(options):
        return Plain()
    from lightning.fabric import Fabric

    devices = str(options.devices)
    return Fabric(accelerator=options.accelerator, devices=int(devices) if devices.lstrip("-").isdigit() else devices,
                  strategy=options.strategy, num_nodes=options.num_nodes, precision=options.precision)
