"""How sure an accuracy is, and whether two weights files differ on the same images.

An accuracy of `right` of `n` images gets its 95 % Wilson interval. Two weights files scored on the same images
are compared on the images where exactly one of them is right (a sign test: under "no difference" each such
image is equally likely to favour either file), which is far more sensitive than comparing the two accuracies'
intervals, because the images both get right or both get wrong carry no information about the difference.

    right only with the first: 28, only with the second: 17  ->  two-sided p = 0.14
"""

from __future__ import annotations

from collections.abc import Mapping

from scipy.stats import binomtest


def accuracy_interval(right: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson interval (fractions in [0, 1]) of an accuracy of `right` of `n`."""
    if n < 1 or not 0 <= right <= n:
        raise ValueError(f"need 0 <= right <= n and n >= 1, got right={right}, n={n}")
    ci = binomtest(right, n).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def paired_sign_test(first: Mapping[str, bool], second: Mapping[str, bool]) -> dict:
    """Compare per-image outcomes (image id -> right) of two weights files on the images both scored.

    Returns `images` (scored by both), `only_first` and `only_second` (right with one file only) and `p_value`,
    the exact two-sided binomial test of those discordant images against an even split (1.0 when there are none).
    """
    common = sorted(first.keys() & second.keys())
    if not common:
        raise ValueError("the two results share no scored image")
    only_first = sum(1 for k in common if first[k] and not second[k])
    only_second = sum(1 for k in common if second[k] and not first[k])
    discordant = only_first + only_second
    p_value = binomtest(only_first, discordant).pvalue if discordant else 1.0
    return {"images": len(common), "only_first": only_first, "only_second": only_second, "p_value": float(p_value)}


__all__ = ["accuracy_interval", "paired_sign_test"]
