"""Grasp networks: CE-GR-NET (channel exchange), its no-exchange ablation and GR-ConvNet.

`build_model(ModelConfig(...))` makes any of them from a plain, JSON-able config, which is what weight
files store beside the state dict (`perception.weights_io`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from torch import nn

from perception.grasp_rectangle import NUM_CLASSES
from perception.models.cegrnet import CEGRNet
from perception.models.channel_exchange import EXCHANGE_THRESHOLD
from perception.models.grconvnet import GRConvNet
from perception.models.layers import MAP_NAMES

#: Model names accepted by `ModelConfig.name` and the `--model` option of the training command.
MODEL_NAMES = ("cegrnet", "cegrnet_noexchange", "grconvnet")


@dataclass(frozen=True)
class ModelConfig:
    """Architecture of a grasp network; `name` one of MODEL_NAMES."""

    name: str = "cegrnet"
    channels: int = 32
    num_classes: int = NUM_CLASSES
    threshold: float = EXCHANGE_THRESHOLD
    dropout: float = 0.0
    input_px: int = 224

    def __post_init__(self) -> None:
        if self.name not in MODEL_NAMES:
            raise ValueError(f"unknown model {self.name!r}; choose one of {', '.join(MODEL_NAMES)}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ModelConfig":
        known = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        return cls(**known)


def build_model(config: ModelConfig) -> nn.Module:
    """A freshly initialised network for `config`."""
    if config.name == "grconvnet":
        return GRConvNet(config.channels, config.num_classes, dropout=config.dropout)
    return CEGRNet(config.channels, config.num_classes, exchange=config.name == "cegrnet",
                   threshold=config.threshold, dropout=config.dropout)


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


__all__ = ["MAP_NAMES", "MODEL_NAMES", "CEGRNet", "GRConvNet", "ModelConfig", "build_model", "count_parameters"]
