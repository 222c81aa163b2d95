"""Closed-loop episodes with the oracle planner, and clear errors for bad episode settings."""

import json

import pytest

from cell.api import CellConfig, EpisodeConfig, run_episode
from cell.run_episode import main as run_main
from cell.waste import CATEGORIES


def test_a_short_oracle_episode_of_20_objects_all_targets_grasps_at_least_95_percent(tmp_path):
    cfg = CellConfig(seed=1)
    cfg.conveyor.speed_mps = 0.1
    summary = run_episode(cfg, EpisodeConfig(planner="oracle", objects=20, targets=CATEGORIES), out_dir=tmp_path)
    assert summary.attempts >= 15
    assert summary.grasp_success_rate >= 0.95, summary.table()
    assert summary.sort_accuracy == 1.0, summary.table()
    written = json.loads((tmp_path / "summary.json").read_text())
    for key in ("planner", "seed", "objects_seen", "targets_seen", "attempts", "grasp_successes",
                "grasp_success_rate", "placed", "sorted_correct", "sort_accuracy", "recovery", "picks_per_minute",
                "sim_seconds", "wall_seconds", "real_time_factor", "planner_ms_median", "cycle_s_median", "failures"):
        assert key in written, key
    assert set(written["failures"]) == {"unreachable", "no_grasp", "missed", "slipped", "dropped", "collision",
                                        "wrong_bin", "timeout"}
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert len(events) == summary.attempts
    assert {"time_s", "object_id", "category", "grasp", "outcome", "reason"} <= set(events[0])


def _error(capsys, *args):
    with pytest.raises(SystemExit) as exc:
        run_main(list(args))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_an_unknown_planner_is_refused(capsys, tmp_path):
    assert "unknown planner 'magic'" in _error(capsys, "--planner", "magic", "--out", str(tmp_path))


def test_an_unknown_target_category_is_refused(capsys, tmp_path):
    assert "banana" in _error(capsys, "--targets", "metal_can,banana", "--out", str(tmp_path))


def test_a_belt_speed_out_of_range_is_refused(capsys, tmp_path):
    assert "belt speed" in _error(capsys, "--conveyor-speed", "0.9", "--out", str(tmp_path))


def test_an_unreachable_bin_layout_is_refused(tmp_path):
    from cell.exceptions import ConfigError

    cfg = CellConfig()
    cfg.bins.positions_xy_m = [(-0.50, -0.42), (0.50, -0.42), (-0.40, -0.74), (1.5, -1.5)]
    with pytest.raises(ConfigError, match="bin 'glass' at \\(1.50, -1.50\\) m is out of the arm's reach"):
        run_episode(cfg, EpisodeConfig(planner="oracle", objects=1))


def test_record_writes_a_playable_mp4_of_the_episode(tmp_path, capsys):
    import av

    video = tmp_path / "ep.mp4"
    assert run_main(["--duration", "2", "--record", str(video), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    with av.open(str(video)) as container:
        frames = sum(1 for _ in container.decode(video=0))
    assert frames >= 35  # 20 fps for 2 simulated seconds
    assert "grasp success" in capsys.readouterr().out


def test_a_record_path_that_is_not_mp4_is_refused(capsys, tmp_path):
    assert ".mp4" in _error(capsys, "--duration", "1", "--record", str(tmp_path / "ep.avi"), "--out", str(tmp_path))
