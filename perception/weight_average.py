"""An exponential moving average of a network's weights during training (`perception.train --ema-decay`).

After every optimiser step each parameter and floating-point buffer (BatchNorm running statistics included)
of the copy moves towards the trained network's: average <- d * average + (1 - d) * current, with
d = min(decay, (1 + n) / (10 + n)) after n updates, so that the first steps' random weights fade quickly.
Integer buffers (BatchNorm's batch counters) are copied. The average is what validation scores and what
best.pt keeps; the trained network itself is left untouched, so the run's arithmetic is the same with or
without it.
"""

from __future__ import annotations

import copy

import torch


def decay_at(decay: float, updates: int) -> float:
    """The averaging weight of the old average at the update after `updates` earlier ones."""
    return min(decay, (1.0 + updates) / (10.0 + updates))


class WeightAverage:
    """The moving average of `model`'s weights; `self.model` is a frozen copy of the network that holds it."""

    def __init__(self, model: torch.nn.Module, decay: float):
        if not 0.0 < decay < 1.0:
            raise ValueError(f"the averaging decay must lie in (0, 1), got {decay}")
        self.decay = decay
        self.updates = 0
        self.model = copy.deepcopy(model).eval()
        for p in self.model.parameters():
            p.requires_grad_(False)

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        """Move the average one step towards `model`'s current weights (same architecture)."""
        d = decay_at(self.decay, self.updates)
        current = model.state_dict()
        for name, average in self.model.state_dict().items():
            if average.is_floating_point():
                average.lerp_(current[name].to(average.dtype), 1.0 - d)
            else:
                average.copy_(current[name])
        self.updates += 1

    def state_dict(self) -> dict:
        """What a checkpoint keeps to continue the average exactly."""
        return {"decay": self.decay, "updates": self.updates, "state_dict": self.model.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.decay = float(state["decay"])
        self.updates = int(state["updates"])
        self.model.load_state_dict(state["state_dict"])
