"""The multi-task loss of CE-GR-NET (Eq. 9): smooth L1 on the regression maps plus a class term.

    L = w_q SL1(Q) + w_cos SL1(cos 2theta) + w_sin SL1(sin 2theta) + w_w SL1(W) + w_c CE(class)
        [+ lambda * sum |gamma| over each branch's own half, CE-GR-NET only]

Smooth L1 is averaged over all pixels; the class term is a pixel-wise cross entropy with the background
class down-weighted (most pixels are background) and `IGNORE_CLASS` pixels left out.

Optional, off by default (not in Eq. 9): a hard-pixel quality term, `hard_quality` times the mean smooth L1
of the `hard_quality_fraction` worst quality pixels of each image. The top-1 grasp is the quality map's
peak, so what matters is the few pixels that outrank the labels (a peak on an object without labels) or
fall below them (a label the map misses); the all-pixel mean gives them the weight of one pixel in 50,176.

Optional, off by default (not in Eq. 9): `angle_background` and `width_background` < 1 weight the pixels
outside every label (target quality 0) by that much in the cos 2theta and sin 2theta terms and in the width
term, which become weighted means (0: labelled pixels only). The targets there are 0 and those pixels are
about 98 % of the image, so the all-pixel mean pulls the prediction towards zero where the labels are too
(the width head then opens too little); the decoder reads angle and width only at the quality peak.

Optional, off by default (not in Eq. 9): an ungraspable-object quality term, `ungraspable_quality` times the
mean smooth L1 of the quality over the pixels of objects without labels (target "ungraspable", from the
cell's instance masks; 0 when a batch has none). A peak there is a wrong top-1 grasp, and those pixels are
a few per cent of the image, so in the all-pixel mean the belt, which is easy, outweighs them.

Optional, off by default (not in Eq. 9): a top-1 term, `top1` times the per-image cross entropy of where the
smoothed quality map peaks: the quality, smoothed as the decoder smooths it (Gaussian, sigma
`grasp_decoding.QUALITY_SIGMA_PX`), divided by `top1_temperature`, is a softmax over the image's pixels, and
the term is -log of its mass on the labelled pixels (target quality > 0, widened by `TOP1_MARGIN_PX`),
averaged over the images that have a label. It is near 0 when the map's highest values all lie on labels,
and about log(1 + n / m) when n wrong pixels match the m best labelled ones, so it acts on the pixels that
outrank the labels, wherever they are (objects without labels, the belt, the edge of a labelled object). The
quality is not clipped to [0, 1] first, as the decoder clips it, so that the gradient does not vanish above 1.

Angle targets (`ANGLE_TARGETS`): with "owner", the cos 2theta, sin 2theta and width targets of a pixel are
those of the one label that owns it in the maps (`grasp_maps.rectangles_to_maps`). Most labelled pixels are
covered by several labels (a box's short-side and long-side grasps), and the owner is an arbitrary one of
them, so the targets contradict each other across images. With "nearest" (targets from a dataset made with
`covering_labels=True`), a pixel's targets are those of the covering label whose (cos 2theta, sin 2theta)
is nearest the prediction (smooth L1), with that label's width: any covering label is a right grasp there.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F

from perception.grasp_decoding import QUALITY_SIGMA_PX
from perception.grasp_maps import IGNORE_CLASS
from perception.grasp_rectangle import BACKGROUND_CLASS

#: How far (pixels, Chebyshev) around the labelled pixels the top-1 term counts a peak as on a label: a peak
#: that close still matches its label's rectangle (IoU > 0.25), and the smoothed map's blob around a label is
#: wider than the label's filled region.
TOP1_MARGIN_PX = 2

#: What the angle and width terms are measured against; see the module docstring.
ANGLE_TARGETS = ("owner", "nearest")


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
    hard_quality: float = 0.0       # weight of the hard-pixel quality term (0: off, Eq. 9 as the paper)
    hard_quality_fraction: float = 0.02  # share of each image's pixels that the hard-pixel term averages
    angle_background: float = 1.0   # weight of unlabelled pixels in the cos 2theta and sin 2theta terms (1: Eq. 9)
    width_background: float = 1.0   # weight of unlabelled pixels in the width term (1: Eq. 9)
    ungraspable_quality: float = 0.0  # weight of the ungraspable-object quality term (0: off, Eq. 9 as the paper)
    top1: float = 0.0               # weight of the top-1 term (0: off, Eq. 9 as the paper)
    top1_temperature: float = 0.05  # quality difference that the top-1 term's softmax weighs e times more

    def to_dict(self) -> dict:
        return asdict(self)


def grasp_loss(outputs: dict[str, torch.Tensor], targets: dict[str, torch.Tensor], weights: LossWeights = LossWeights(),
               *, sparsity_penalty: torch.Tensor | None = None) -> tuple[torch.Tensor, dict[str, float]]:
    """Total loss and its parts (floats) for network `outputs` (B, 1|K, S, S) and dataset `targets` (B, S, S).

    When `targets` hold the covering labels ("covering_*", (B, K, S, S)), the angle and width terms use the
    "nearest" angle target (`nearest_label_targets`); otherwise the owner's.
    """
    if "covering_valid" in targets:
        targets = nearest_label_targets(outputs, targets)
    parts = {"quality": F.smooth_l1_loss(outputs["quality"].float().squeeze(1), targets["quality"])}
    pixel_weights = {b: torch.where(targets["quality"] > 0, 1.0, b)   # one map per weight other than 1 (Eq. 9)
                     for b in {weights.angle_background, weights.width_background} if b != 1.0}
    for name, background in (("cos2", weights.angle_background), ("sin2", weights.angle_background),
                             ("width", weights.width_background)):
        prediction = outputs[name].float().squeeze(1)
        if background == 1.0:
            parts[name] = F.smooth_l1_loss(prediction, targets[name])
        else:
            per_pixel = F.smooth_l1_loss(prediction, targets[name], reduction="none")
            parts[name] = (pixel_weights[background] * per_pixel).sum() / pixel_weights[background].sum().clamp(min=1.0)
    logits = outputs["class_logits"].float()
    class_weight = torch.ones(logits.shape[1], device=logits.device)
    class_weight[BACKGROUND_CLASS] = weights.background_class
    parts["class"] = F.cross_entropy(logits, targets["class_id"], weight=class_weight, ignore_index=IGNORE_CLASS)
    total = (weights.quality * parts["quality"] + weights.cos2 * parts["cos2"] + weights.sin2 * parts["sin2"]
             + weights.width * parts["width"] + weights.class_ * parts["class"])
    if weights.hard_quality > 0:
        parts["hard_quality"] = hard_pixel_loss(outputs["quality"].float().squeeze(1), targets["quality"],
                                                weights.hard_quality_fraction)
        total = total + weights.hard_quality * parts["hard_quality"]
    if weights.ungraspable_quality > 0:
        parts["ungraspable_quality"] = masked_mean_loss(outputs["quality"].float().squeeze(1), targets["quality"],
                                                        targets["ungraspable"])
        total = total + weights.ungraspable_quality * parts["ungraspable_quality"]
    if weights.top1 > 0:
        parts["top1"] = top1_loss(outputs["quality"].float().squeeze(1), targets["quality"], weights.top1_temperature)
        total = total + weights.top1 * parts["top1"]
    if sparsity_penalty is not None:
        parts["sparsity"] = sparsity_penalty
        total = total + weights.sparsity * sparsity_penalty
    return total, {k: float(v.detach()) for k, v in parts.items()}


def hard_pixel_loss(prediction: torch.Tensor, target: torch.Tensor, fraction: float) -> torch.Tensor:
    """Mean smooth L1 over the `fraction` (0, 1] of each image's pixels where it is largest; (B, S, S) maps."""
    if not 0 < fraction <= 1:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    per_pixel = F.smooth_l1_loss(prediction, target, reduction="none").flatten(1)
    k = max(1, round(fraction * per_pixel.shape[1]))
    return per_pixel.topk(k, dim=1).values.mean()


def masked_mean_loss(prediction: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean smooth L1 over the pixels where `mask` (same shape, 0/1) is 1; 0 when there is none."""
    per_pixel = F.smooth_l1_loss(prediction, target, reduction="none")
    return (per_pixel * mask).sum() / mask.sum().clamp(min=1.0)


def top1_loss(prediction: torch.Tensor, target: torch.Tensor, temperature: float,
              sigma_px: float = QUALITY_SIGMA_PX) -> torch.Tensor:
    """-log of the softmax(smoothed `prediction` / `temperature`) mass on the pixels within `TOP1_MARGIN_PX`
    (Chebyshev) of those where `target` > 0, the mean over the images that have such pixels (0 when none has).

    (B, S, S) quality maps; the prediction is smoothed by a Gaussian of `sigma_px` pixels (0: not smoothed).
    """
    if not temperature > 0:
        raise ValueError(f"temperature must be > 0, got {temperature}")
    if sigma_px > 0:
        prediction = gaussian_smooth(prediction, sigma_px)
    labelled = F.max_pool2d((target > 0).float()[:, None], 2 * TOP1_MARGIN_PX + 1, stride=1,
                            padding=TOP1_MARGIN_PX)[:, 0].flatten(1) > 0
    has_label = labelled.any(dim=1)
    if not bool(has_label.any()):
        return prediction.sum() * 0.0
    logits = prediction.flatten(1)[has_label] / temperature
    labelled = labelled[has_label]
    on_labels = logits.masked_fill(~labelled, float("-inf")).logsumexp(dim=1)
    return (logits.logsumexp(dim=1) - on_labels).mean()


def gaussian_smooth(maps: torch.Tensor, sigma_px: float) -> torch.Tensor:
    """(B, S, S) maps smoothed by a separable Gaussian of `sigma_px` pixels, radius 4 sigma, edges mirrored about
    the border pixel (`scipy.ndimage.gaussian_filter` with mode="mirror")."""
    radius = max(1, int(4.0 * sigma_px + 0.5))
    x = torch.arange(-radius, radius + 1, dtype=maps.dtype, device=maps.device)
    kernel = torch.exp(-0.5 * (x / sigma_px) ** 2)
    kernel = kernel / kernel.sum()
    out = F.pad(maps[:, None], (radius, radius, radius, radius), mode="reflect")
    out = F.conv2d(out, kernel.view(1, 1, 1, -1))
    return F.conv2d(out, kernel.view(1, 1, -1, 1))[:, 0]


@torch.no_grad()
def nearest_label_targets(outputs: dict[str, torch.Tensor], targets: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """`targets` with "cos2", "sin2" and "width" replaced, where a pixel is covered by labels, by those of the
    covering label whose (cos 2theta, sin 2theta) is nearest the prediction (smooth L1; ties: the first)."""
    valid = targets["covering_valid"]
    cos2, sin2 = outputs["cos2"].float(), outputs["sin2"].float()                # (B, 1, S, S): broadcast over K
    distance = (F.smooth_l1_loss(cos2.expand_as(targets["covering_cos2"]), targets["covering_cos2"], reduction="none")
                + F.smooth_l1_loss(sin2.expand_as(targets["covering_sin2"]), targets["covering_sin2"], reduction="none"))
    nearest = distance.masked_fill(~valid, float("inf")).argmin(dim=1, keepdim=True)   # (B, 1, S, S)
    covered = valid.any(dim=1)
    out = dict(targets)
    for name in ("cos2", "sin2", "width"):
        chosen = targets[f"covering_{name}"].gather(1, nearest).squeeze(1)
        out[name] = torch.where(covered, chosen, targets[name])
    return out
