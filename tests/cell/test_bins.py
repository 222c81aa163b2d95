"""Bins: the busiest bin gets the shortest swing, and an object is 'in' a bin only inside its walls."""

import numpy as np

from cell.bins import BIN_PLACES_BY_SWING_XY_M, REJECT_BIN, busiest_bins_nearest
from cell.config import CellConfig
from cell.waste import CATEGORIES
from cell.world import build_cell


def test_without_targets_the_bins_keep_their_listed_places():
    cfg = CellConfig()
    places = busiest_bins_nearest(cfg.bins)
    assert places["plastics"] == BIN_PLACES_BY_SWING_XY_M[0]
    assert places[REJECT_BIN] == BIN_PLACES_BY_SWING_XY_M[4]


def test_picking_everything_puts_the_reject_bin_nearest_the_belt():
    cfg = CellConfig()
    cfg.bins.targets = CATEGORIES  # 6 categories have no sorting bin: the reject bin is the busiest
    places = busiest_bins_nearest(cfg.bins)
    assert places[REJECT_BIN] == BIN_PLACES_BY_SWING_XY_M[0]
    assert places["metal"] == BIN_PLACES_BY_SWING_XY_M[4]  # one category only
    assert len(set(places.values())) == len(places)


def test_a_point_counts_as_in_a_bin_only_inside_its_walls():
    cell = build_cell(CellConfig())
    b = cell.bins["metal"]
    centre = np.array(b.center_m) + [0, 0, 0.05]
    assert b.inside(centre)
    assert not b.inside(centre + [b.size_m[0], 0, 0])
    assert not b.inside(centre + [0, 0, 0.3])
    # Bins do not overlap each other or the belt.
    for name, other in cell.bins.items():
        if name != "metal":
            assert not other.inside(centre)
    assert not cell.layout.on_belt(centre)
