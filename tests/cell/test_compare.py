"""`python -m cell.compare`: the same seeded episodes for several planners in one table."""

import json

import pytest

from cell.compare import main, parse_seeds, pooled
from cell.exceptions import ConfigError


def test_seed_lists_and_ranges():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0,3,7") == [0, 3, 7]
    assert parse_seeds("2, 5-6") == [2, 5, 6]
    with pytest.raises(ConfigError, match="--seeds"):
        parse_seeds("a-b")


def test_pooled_rates_come_from_summed_counts():
    a = {"attempts": 10, "grasp_successes": 9, "placed": 9, "sorted_correct": 9, "targets_seen": 10,
         "sim_seconds": 60.0, "planner_ms_median": 5.0}
    b = {"attempts": 30, "grasp_successes": 30, "placed": 30, "sorted_correct": 27, "targets_seen": 40,
         "sim_seconds": 120.0, "planner_ms_median": 7.0}
    p = pooled([a, b])
    assert p["grasp_success_rate"] == pytest.approx(39 / 40)
    assert p["sort_accuracy"] == pytest.approx(36 / 39)
    assert p["recovery"] == pytest.approx(36 / 50)
    assert p["picks_per_minute"] == pytest.approx(39 / 3.0)


def test_a_comparison_runs_each_seed_and_writes_its_table(tmp_path, capsys):
    assert main(["--planners", "oracle", "--seeds", "0,1", "--objects", "2", "--out", str(tmp_path)]) == 0
    out = json.loads((tmp_path / "comparison.json").read_text())
    assert [s["seed"] for s in out["episodes"]["oracle"]] == [0, 1]
    assert (tmp_path / "oracle_s1" / "summary.json").is_file()
    assert "| oracle | all |" in capsys.readouterr().out


def test_an_unknown_planner_is_refused_before_anything_runs(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--planners", "oracle,nope", "--out", str(tmp_path / "x")])
    assert exc.value.code == 2 and "unknown planner 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_episodes_run_in_parallel_processes_give_the_figures_of_a_sequential_run(tmp_path):
    base = ["--planners", "oracle", "--seeds", "0,1", "--objects", "2"]
    assert main([*base, "--out", str(tmp_path / "one")]) == 0
    assert main([*base, "--jobs", "2", "--out", str(tmp_path / "two")]) == 0
    keys = ("seed", "attempts", "grasp_successes", "placed", "sorted_correct", "targets_seen", "sim_seconds")
    one, two = (json.loads((tmp_path / d / "comparison.json").read_text())["episodes"]["oracle"] for d in ("one", "two"))
    assert [{k: s[k] for k in keys} for s in one] == [{k: s[k] for k in keys} for s in two]


def test_run_episodes_refuses_bad_arguments_before_any_episode_runs():
    from cell.api import CellConfig, EpisodeConfig, run_episodes

    runs = [(CellConfig(seed=0), EpisodeConfig(planner="oracle", objects=1))]
    with pytest.raises(ValueError, match="jobs"):
        run_episodes(runs, jobs=0)
    with pytest.raises(ValueError, match="out_dirs"):
        run_episodes(runs, out_dirs=[])
    with pytest.raises(ConfigError, match="unknown planner"):
        run_episodes([*runs, (CellConfig(seed=1), EpisodeConfig(planner="nope"))], jobs=2)
