"""Test-time views: run a grasp network on turned and mirrored copies of its input and average the maps.

A view is a horizontal flip (u -> S - 1 - u) or not, then `quarter_turns` turns of 90 degrees
counter-clockwise on screen about the image centre, the same geometry as the training augmentation
(`perception.grasp_dataset`: flips, and rotations by any angle). Each view's output maps are turned back
to the input's pixels. A grasp angle theta becomes theta' = s theta + k pi/2 in a view of k quarter turns
(s = -1 with a flip, else 1), so the view's cos 2theta' and sin 2theta' map back by the sign (-1)^k on both
and s on sin 2theta. The mean over the views is an exact symmetrisation: with the 8 views of
`VIEW_SETS[8]`, the maps of a turned or mirrored image are the turned or mirrored maps.

    VIEW_SETS = {1: no augmentation, 2: identity + flip, 4: the four quarter turns, 8: all of them, flipped too}

The paper (and `GraspNetwork` by default) uses one view; n views cost n forward passes.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class View:
    """A flip of the columns (first), then `quarter_turns` counter-clockwise quarter turns on screen."""

    flip: bool
    quarter_turns: int

    def apply(self, x: torch.Tensor) -> torch.Tensor:
        """The view of images (..., S, S) (rows v, columns u)."""
        if self.flip:
            x = torch.flip(x, dims=(-1,))
        return torch.rot90(x, self.quarter_turns, dims=(-2, -1))

    def undo(self, x: torch.Tensor) -> torch.Tensor:
        """Maps (..., S, S) of the view back in the pixels of the original image (values unchanged)."""
        x = torch.rot90(x, -self.quarter_turns, dims=(-2, -1))
        return torch.flip(x, dims=(-1,)) if self.flip else x

    def angle_signs(self) -> tuple[float, float]:
        """Signs that map the view's (cos 2theta, sin 2theta) back to the original image's."""
        turn = -1.0 if self.quarter_turns % 2 else 1.0
        return turn, (-turn if self.flip else turn)


VIEW_SETS: dict[int, tuple[View, ...]] = {
    1: (View(False, 0),),
    2: (View(False, 0), View(True, 0)),
    4: tuple(View(False, k) for k in range(4)),
    8: tuple(View(f, k) for f in (False, True) for k in range(4)),
}


def views_for(count: int) -> tuple[View, ...]:
    """The views of `VIEW_SETS[count]`; a clear error for another count."""
    if count not in VIEW_SETS:
        raise ValueError(f"test-time views must be one of {sorted(VIEW_SETS)}, got {count!r}")
    return VIEW_SETS[count]


def stack_views(x: torch.Tensor, views: tuple[View, ...]) -> torch.Tensor:
    """(V * B, C, S, S): every view of the batch (B, C, S, S), view-major. The images must be square."""
    if x.shape[-1] != x.shape[-2]:
        raise ValueError(f"test-time views need square images, got {tuple(x.shape[-2:])}")
    return torch.cat([v.apply(x) for v in views], dim=0)


def average_views(out: dict[str, torch.Tensor], views: tuple[View, ...]) -> dict[str, torch.Tensor]:
    """The mean over views of the maps of `stack_views`'s batch, each turned back (angles sign-corrected).

    `out` holds (V * B, C, S, S) maps named as `perception.models.layers.MAP_NAMES`; returns (B, C, S, S).
    """
    averaged = {}
    for name, maps in out.items():
        per_view = maps.float().chunk(len(views), dim=0)
        total = torch.zeros_like(per_view[0])
        for view, m in zip(views, per_view):
            m = view.undo(m)
            if name in ("cos2", "sin2"):
                m = m * view.angle_signs()[0 if name == "cos2" else 1]
            total = total + m
        averaged[name] = total / len(views)
    return averaged
