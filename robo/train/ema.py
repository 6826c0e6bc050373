"""Exponential moving average of the weights (Diffusion Policy's EMA with a warm-up power law).

decay(step) = min(max_decay, 1 - (1 + step) ** -power): 0 at the first update, so the average
starts at the weights and early, poor iterates fade quickly.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping

import torch
from torch import nn


class EMA:
    def __init__(self, module: nn.Module, power: float = 0.75, max_decay: float = 0.9999):
        self.power, self.max_decay = power, max_decay
        live = module.state_dict()
        self.shadow = {k: v.detach().clone() for k, v in live.items() if v.dtype.is_floating_point}
        self._keys = list(self.shadow)

    def decay(self, step: int) -> float:
        return max(0.0, min(self.max_decay, 1 - (1 + step) ** -self.power))

    @torch.no_grad()
    def update(self, module: nn.Module, step: int) -> None:
        live = module.state_dict()
        shadow = [self.shadow[k] for k in self._keys]
        current = [live[k].detach().to(self.shadow[k].dtype) for k in self._keys]
        torch._foreach_lerp_(shadow, current, 1.0 - self.decay(step))

    def load(self, tensors: Mapping[str, torch.Tensor]) -> None:
        missing = [k for k in self._keys if k not in tensors]
        if missing:
            from robo.errors import RoboError

            raise RoboError(f"the checkpoint's EMA state lacks {missing[:3]}: resume without EMA changes")
        for k in self._keys:
            self.shadow[k].copy_(tensors[k])

    def weights(self, module: nn.Module) -> dict[str, torch.Tensor]:
        """The state dict to serve: averaged floats, live integer buffers."""
        return {k: self.shadow.get(k, v) for k, v in module.state_dict().items()}

    @contextlib.contextmanager
    def applied(self, module: nn.Module) -> Iterator[None]:
        """`module` holds the averaged weights inside the block (a validation of what is served)."""
        live = module.state_dict()
        saved = {k: live[k].detach().clone() for k in self._keys}
        with torch.no_grad():
            for k in self._keys:
                live[k].copy_(self.shadow[k])
        try:
            yield
        finally:
            with torch.no_grad():
                for k in self._keys:
                    live[k].copy_(saved[k])
