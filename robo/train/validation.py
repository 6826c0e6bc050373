"""A validation loss on held-out episodes (train.val_episodes): the one figure that says whether a
policy learnt the task or memorised its demos, long before an evaluation in the simulator does."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import torch

from robo.errors import RoboError

# the windows and the noise of every validation: the same each time, so the figures compare
VAL_SEED = 1_000_003


def split_episodes(total: int, held_out: int) -> tuple[list[int], list[int]]:
    """(training, held-out) episode indices: `held_out` of `total`, spread evenly over the
    recording order, so each stretch of a recording session (and each task block) gives some."""
    if held_out <= 0:
        return list(range(total)), []
    if held_out >= total:
        raise RoboError(f"train.val_episodes={held_out}: the dataset has {total} episodes; "
                        "hold out fewer, so some are left to train on")
    val = [int((i + 0.5) * total / held_out) for i in range(held_out)]
    chosen = set(val)
    return [e for e in range(total) if e not in chosen], val


class Validator:
    """The mean loss of a model on fixed batches of a held-out dataset, without touching the
    training's random state (a run validates and resumes to the same weights as one that does not)."""

    def __init__(self, dataset, loader, batch_size: int, batches: int):
        if len(dataset) == 0:
            raise RoboError("train.val_episodes: the held-out episodes have no full window")
        self.dataset, self.loader, self.batch_size = dataset, loader, batch_size
        self.batches = min(batches, math.ceil(len(dataset) / batch_size))

    def loss(self, model: torch.nn.Module, to_device: Callable[[Any], Any], device: torch.device) -> float:
        from robo.train.data import train_batches

        cuda = [device] if device.type == "cuda" else []
        was_training = model.training
        total = 0.0
        with torch.random.fork_rng(devices=cuda), torch.no_grad():
            torch.manual_seed(VAL_SEED)
            model.eval()
            try:
                for batch in train_batches(self.dataset, self.loader, batch_size=self.batch_size, seed=VAL_SEED,
                                           start_step=0, end_step=self.batches):
                    loss, _ = model.compute_loss(to_device(batch))
                    total += float(loss)
            finally:
                model.train(was_training)
        return total / self.batches
