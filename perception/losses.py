"""The multi-task loss of CE-GR-NET (Eq. 9): smooth L1 on the regression maps plus a class term.

    L = w_q SL1(Q) + w_cos SL1(cos 2theta) + w_sin SL1(sin 2theta) + w_w SL1(W) + w_c CE(class)
        [+ lambda * sum |gamma| over each branch's own half, CE-GR-NET only]

Smooth L1 is averaged over all pixels; the class term is a pixel-wise cross entropy with the background
class down-weighted (most pixels are background) and `IGNORE_CLASS` pixels left out.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F

from perception.grasp_maps import IGNORE_CLASS
from perception.grasp_rectangle import BACKGROUND_CLASS


@dataclass(frozen=True)
class LossWeights:
    """Weights of Eq. 9 and of the gamma sparsity penalty."""

    quality: float = 1.0
    cos2: float = 1.0
    sin2: float = 1.0
    width: float = 1.0
    class_: float = 0.5
    background_class: float = 0.2   # weight of background pixels inside the cross entropy
    sparsity: float = 2e-3          # lambda of the L1 penalty on own-half BatchNorm gammas

    def to_dict(self) -> dict:
        return asdict(self)


def grasp_loss(outputs: dict[str, torch.Tensor], targets: dict[str, torch.Tensor], weights: LossWeights = LossWeights(),
               *, sparsity_penalty: torch.Tensor | None = None) -> tuple[torch.Tensor, dict[str, float]]:
    """Total loss and its parts (floats) for network `outputs` (B, 1|K, S, S) and dataset `targets` (B, S, S)."""
    parts: dict[str, torch.Tensor] = {}
    for name in ("quality", "cos2", "sin2", "width"):
        parts[name] = F.smooth_l1_loss(outputs[name].float().squeeze(1), targets[name])
    logits = outputs["class_logits"].float()
    class_weight = torch.ones(logits.shape[1], device=logits.device)
    class_weight[BACKGROUND_CLASS] = weights.background_class
    parts["class"] = F.cross_entropy(logits, targets["class_id"], weight=class_weight, ignore_index=IGNORE_CLASS)
    total = (weights.quality * parts["quality"] + weights.cos2 * parts["cos2"] + weights.sin2 * parts["sin2"]
             + weights.width * parts["width"] + weights.class_ * parts["class"])
    if sparsity_penalty is not None:
        parts["sparsity"] = sparsity_penalty
        total = total + weights.sparsity * sparsity_penalty
    return total, {k: float(v.detach()) for k, v in parts.items()}
