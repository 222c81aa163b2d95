"""The object stream: seeded, clutter levels as asked, no interpenetration, bodies recycled."""

import numpy as np
import pytest

from cell.config import CellConfig
from cell.spawner import min_distance_m
from cell.world import build_cell


def _object_contacts(cell):
    """(max penetration m, number of object-object contacts) among objects in the cell."""
    m, d = cell.model, cell.data
    bodies = {s.body_id for s in cell.pool.active_slots()}
    worst, pairs = 0.0, 0
    for c in d.contact[: d.ncon]:
        b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
        if b1 in bodies or b2 in bodies:
            worst = max(worst, -c.dist)
        if b1 in bodies and b2 in bodies and b1 != b2:
            pairs += 1
    return worst, pairs


def _scene(clutter: str, seed: int):
    cfg = CellConfig(seed=seed)
    cfg.spawner.clutter = clutter
    cell = build_cell(cfg)
    slots = cell.populate_view(8)
    return cell, slots


@pytest.mark.parametrize("clutter", ["isolated", "touching", "overlapping"])
def test_no_object_interpenetrates_another_or_the_belt_at_spawn_or_at_rest(clutter):
    for seed in range(3):
        cell, slots = _scene(clutter, seed)
        assert len(slots) >= 5
        cell.step(1)
        assert _object_contacts(cell)[0] < 0.002
        cell.settle(1.0 if clutter != "overlapping" else 2.0)  # a pile takes longer to stop sliding
        assert _object_contacts(cell)[0] < 0.002
        for s in slots:
            v = cell.pool.velocity(cell.data, s)
            assert np.linalg.norm(v[:3]) < 0.01, f"{s.category} still moving"


def test_isolated_objects_keep_their_distance():
    cell, slots = _scene("isolated", 1)
    cell.settle(1.0)
    boxes = [cell.spawner.world_aabb(cell.data, s) for s in slots]
    for i in range(len(boxes)):
        for j in range(i):
            assert cell.spawner._xy_gap(*boxes[i], *boxes[j]) > 0.03
    assert _object_contacts(cell)[1] == 0


def test_touching_clutter_puts_objects_1_to_3_mm_from_a_neighbour():
    near = total = 0
    for seed in range(3):
        cell, slots = _scene("touching", seed)
        cell.settle(1.0)
        for a in slots:
            total += 1
            near += min(min_distance_m(cell.model, cell.data, a, b) for b in slots if b is not a) < 0.004
    assert near >= total // 2


def test_overlapping_clutter_puts_objects_on_each_other():
    pairs = 0
    for seed in range(3):
        cell, _ = _scene("overlapping", seed)
        cell.settle(1.0)
        pairs += _object_contacts(cell)[1]
    assert pairs > 0


def test_overlapping_clutter_makes_footprints_overlap_seen_from_above():
    def overlapping_pairs(clutter):
        n = 0
        for seed in range(3):
            cell, slots = _scene(clutter, seed)
            cell.settle(1.0)
            boxes = [cell.spawner.world_aabb(cell.data, s) for s in slots]
            n += sum(cell.spawner._xy_gap(*boxes[i], *boxes[j]) < -0.01 for i in range(len(boxes)) for j in range(i))
        return n

    assert overlapping_pairs("overlapping") >= 3
    assert overlapping_pairs("isolated") == 0


def test_the_stream_spawns_upstream_at_the_arrival_rate_and_recycles_bodies():
    cfg = CellConfig(seed=4)
    cfg.conveyor.speed_mps = 0.4
    cfg.spawner.arrival_rate_per_s = 1.0
    cfg.spawner.pool_per_category = 1
    cell = build_cell(cfg)
    spawned, removed = [], []
    while cell.time_s < 30.0:
        slot = cell.spawn_stream()
        if slot is not None:
            pos, _ = cell.pool.pose(cell.data, slot)
            assert pos[0] < cell.layout.start_x_m + 0.45
            spawned.append(slot.instance_id)
        cell.step(25)
        removed += [s.index for s in cell.remove_fallen()]
        assert len(cell.pool.active_slots()) <= len(cell.pool.slots)
    # A Poisson stream with a 0.5 s minimum gap at 1 /s gives about 0.67 /s, less when bodies are busy.
    assert 12 <= len(spawned) <= 30
    assert len(removed) >= len(spawned) - 8  # what is still on the belt at the end
    assert len(set(spawned)) == len(spawned)  # every spawn is a new instance
    assert max(np.bincount([s for s in removed])) >= 2  # the same body came back


def test_the_same_seed_gives_the_same_stream():
    def run(seed):
        cfg = CellConfig(seed=seed)
        cfg.spawner.arrival_rate_per_s = 2.0
        cell = build_cell(cfg)
        out = []
        while cell.time_s < 4.0:
            slot = cell.spawn_stream()
            if slot is not None:
                out.append((slot.category, tuple(np.round(cell.pool.pose(cell.data, slot)[0], 9))))
            cell.step(10)
        return out

    assert run(2) == run(2)
    assert run(2) != run(3)
