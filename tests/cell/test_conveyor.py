"""The belt carries objects at its set speed, and a change at run time takes effect."""

import pytest

from cell.config import CellConfig, ConfigError
from cell.world import build_cell


def _one_box_cell(speed_mps: float):
    cfg = CellConfig(seed=3)
    cfg.conveyor.speed_mps = speed_mps
    cfg.spawner.category_mix = {"paper_box": 1.0}
    cfg.spawner.pool_per_category = 1
    cell = build_cell(cfg)
    (slot,) = cell.spawner.populate(cell.model, cell.data, 1, (-0.6, -0.45))
    cell.settle(0.6)
    return cell, slot


def _speed_over(cell, slot, seconds: float) -> float:
    x0 = cell.pool.pose(cell.data, slot)[0][0]
    cell.step(int(seconds / cell.model.opt.timestep))
    return (cell.pool.pose(cell.data, slot)[0][0] - x0) / seconds


def test_an_object_on_a_belt_at_0p2_mps_moves_at_0p2_mps():
    cell, slot = _one_box_cell(0.2)
    cell.step(250)  # 0.5 s to pick up speed
    assert _speed_over(cell, slot, 1.0) == pytest.approx(0.2, abs=0.004)


def test_a_belt_speed_change_at_run_time_takes_effect():
    cell, slot = _one_box_cell(0.2)
    cell.step(250)
    cell.set_belt_speed(0.05)
    cell.step(250)
    assert cell.belt_speed_mps == 0.05
    assert _speed_over(cell, slot, 1.0) == pytest.approx(0.05, abs=0.004)
    cell.set_belt_speed(0.0)
    cell.step(250)
    assert abs(_speed_over(cell, slot, 0.5)) < 0.001


def test_a_belt_built_stopped_can_be_started():
    cell, slot = _one_box_cell(0.0)
    cell.set_belt_speed(0.3)
    cell.step(300)
    assert _speed_over(cell, slot, 0.5) == pytest.approx(0.3, abs=0.006)


@pytest.mark.parametrize("bad", [-0.1, 0.6, float("nan")])
def test_a_belt_speed_outside_0_to_0p5_is_refused_with_a_clear_error(bad):
    cell, _ = _one_box_cell(0.1)
    with pytest.raises(ConfigError, match="belt speed"):
        cell.set_belt_speed(bad)
    cfg = CellConfig()
    cfg.conveyor.speed_mps = bad
    with pytest.raises(ConfigError, match="belt speed"):
        cfg.validate()


def test_objects_that_fall_off_the_end_land_in_the_residue_bin_and_are_removed():
    cfg = CellConfig(seed=5)
    cfg.conveyor.speed_mps = 0.5
    cfg.spawner.category_mix = {"metal_can": 1.0, "paper_box": 1.0}
    cfg.spawner.pool_per_category = 1
    cell = build_cell(cfg)
    slots = cell.spawner.populate(cell.model, cell.data, 2, (0.3, 0.55))
    assert len(slots) == 2
    removed = []
    for _ in range(40):  # up to 4 s
        cell.step(50)
        removed += cell.remove_fallen()
        if len(removed) == 2:
            break
    assert sorted(s.index for s in removed) == sorted(s.index for s in slots)
    assert cell.pool.active_slots() == []
    # Parked bodies go back to sleep and cost nothing.
    cell.step(1500)
    for s in cell.pool.slots:
        assert cell.data.tree_asleep[cell.model.body_treeid[s.body_id]] >= 0, f"parked body {s.body_name} is awake"
