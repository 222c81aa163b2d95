"""An exponential moving average of a network's weights during training (`perception.train --ema-decay`, and
the detector's `perception.train_detector`).

After the n-th optimiser step (n = 1, 2, ...) each parameter and floating-point buffer (BatchNorm running
statistics included) of the copy moves towards the trained network's: average <- d * average + (1 - d) *
current, with d = decay * (1 - exp(-n / ramp_updates)), so that the first steps' weights fade quickly.
Integer buffers (BatchNorm's batch counters) are copied. The trained network itself is left untouched, so a
run's arithmetic is the same with or without the average.
"""

from __future__ import annotations

import copy
import math

import torch


def decay_at(decay: float, updates: int, ramp_updates: float) -> float:
    """The weight of the old average at the `updates`-th update (counted from 1)."""
    return decay * (1.0 - math.exp(-updates / ramp_updates))


class WeightAverage:
    """The moving average of `model`'s weights; `self.model` is a frozen copy of the network that holds it."""

    def __init__(self, model: torch.nn.Module, decay: float, *, ramp_updates: float, updates: int = 0):
        if not 0.0 < decay < 1.0:
            raise ValueError(f"the averaging decay must lie in (0, 1), got {decay}")
        if not ramp_updates > 0:
            raise ValueError(f"ramp_updates must be > 0, got {ramp_updates}")
        self.decay = decay
        self.ramp_updates = ramp_updates
        self.updates = updates
        self.model = copy.deepcopy(model).eval()
        for p in self.model.parameters():
            p.requires_grad_(False)

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        """Move the average one step towards `model`'s current weights (same architecture)."""
        self.updates += 1
        d = decay_at(self.decay, self.updates, self.ramp_updates)
        current = model.state_dict()
        for name, average in self.model.state_dict().items():
            if average.is_floating_point():
                average.mul_(d).add_(current[name].detach(), alpha=1.0 - d)
            else:
                average.copy_(current[name])

    def state_dict(self) -> dict:
        """What a checkpoint keeps to continue the average exactly."""
        return {"decay": self.decay, "ramp_updates": self.ramp_updates, "updates": self.updates,
                "state_dict": self.model.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.decay = float(state["decay"])
        self.ramp_updates = float(state["ramp_updates"])
        self.updates = int(state["updates"])
        self.model.load_state_dict(state["state_dict"])
