"""Run the same seeded episodes with several planners and print one comparison table.

    python -m cell.compare --planners oracle,grconvnet,cegrnet --seeds 0-4 --objects 40 --conveyor-speed 0.1

Each episode is `python -m cell.run_episode --planner P --seed S ...` and writes its summary.json and
events.jsonl to OUT/P_sS/. OUT/comparison.json holds every summary and the pooled figures; the table
(markdown) is printed and written to OUT/comparison.md.

`--jobs N` runs N episodes at a time in separate processes, each with its share of the CPU's threads:
the same figures (each episode is seeded), except the wall-clock ones (perception ms, real-time
factor), which then measure a machine shared N ways.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tqdm import tqdm

import cell  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from cell.api import run_episodes
from cell.cli import keep_nominal_appearance, user_errors
from cell.config import CellConfig
from cell.episode import EpisodeConfig
from cell.exceptions import ConfigError
from cell.planners import COMPARED_BY_DEFAULT, PLANNER_NAMES, make_planner
from cell.run_episode import parse_targets
from perception.output_paths import writable_directory


def parse_seeds(text: str) -> list[int]:
    """'0-4' -> [0, 1, 2, 3, 4]; '0,3,7' -> [0, 3, 7]."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part[1:]:
                lo, hi = part.split("-", 1) if not part.startswith("-") else (part, part)
                seeds.extend(range(int(lo), int(hi) + 1))
            elif part:
                seeds.append(int(part))
    except ValueError:
        raise ConfigError(f"--seeds must look like 0-4 or 0,3,7, got {text!r}") from None
    if not seeds:
        raise ConfigError(f"--seeds names no seed: {text!r}")
    return seeds


def pooled(summaries: list[dict]) -> dict:
    """Figures over several episodes: sums of counts, rates from the sums, medians' median."""
    attempts = sum(s["attempts"] for s in summaries)
    successes = sum(s["grasp_successes"] for s in summaries)
    placed = sum(s["placed"] for s in summaries)
    correct = sum(s["sorted_correct"] for s in summaries)
    targets = sum(s["targets_seen"] for s in summaries)
    minutes = sum(s["sim_seconds"] for s in summaries) / 60.0
    ms = sorted(s["planner_ms_median"] for s in summaries)
    return {"episodes": len(summaries), "attempts": attempts, "grasp_successes": successes,
            "grasp_success_rate": successes / attempts if attempts else 0.0, "placed": placed,
            "sorted_correct": correct, "sort_accuracy": correct / placed if placed else 0.0,
            "targets_seen": targets, "recovery": correct / targets if targets else 0.0,
            "picks_per_minute": placed / minutes if minutes else 0.0,
            "planner_ms_median": ms[len(ms) // 2] if ms else 0.0}


def table(rows: list[tuple[str, str, dict]]) -> str:
    lines = ["| planner | seed | attempts | grasp success | placed / sorted correctly | sort accuracy | recovery "
             "| picks/min (sim) | perception ms (median) | failures |", "|---" * 10 + "|"]
    for planner, seed, s in rows:
        fails = ", ".join(f"{k} {v}" for k, v in s.get("failures", {}).items() if v) or ("none" if "failures" in s else "")
        lines.append(f"| {planner} | {seed} | {s['attempts']} | {100 * s['grasp_success_rate']:.1f} % "
                     f"| {s['placed']} / {s['sorted_correct']} | {100 * s['sort_accuracy']:.1f} % "
                     f"| {100 * s['recovery']:.1f} % | {s['picks_per_minute']:.1f} | {s['planner_ms_median']:.1f} | {fails} |")
    return "\n".join(lines)


def cell_config(seed: int, args: argparse.Namespace) -> CellConfig:
    """The cell of one episode with `seed`, as the command line sets it."""
    cfg = CellConfig(seed=seed)
    cfg.conveyor.speed_mps = args.conveyor_speed
    cfg.camera.depth_noise_std_m = args.depth_noise
    cfg.camera.missing_depth_fraction = args.missing_depth
    if args.no_randomize:
        keep_nominal_appearance(cfg)
    cfg.validate()
    return cfg


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cell.compare", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--planners", default=",".join(COMPARED_BY_DEFAULT), metavar="A,B",
                        help=f"planners to compare, of {', '.join(PLANNER_NAMES)} (default %(default)s)")
    parser.add_argument("--seeds", default="0-4", help="seeds, e.g. 0-4 or 0,3,7 (default %(default)s)")
    parser.add_argument("--objects", type=int, default=40, metavar="N", help="objects per episode (default %(default)s)")
    parser.add_argument("--conveyor-speed", type=float, default=0.1, metavar="M_PER_S",
                        help="belt speed in m/s (default %(default)s)")
    parser.add_argument("--targets", default=None, metavar="CATS",
                        help="comma-separated categories to pick, or 'all' (default: those with a sorting bin)")
    parser.add_argument("--depth-noise", type=float, default=0.0, metavar="M", help="std of depth noise in m")
    parser.add_argument("--missing-depth", type=float, default=0.0, metavar="FRACTION",
                        help="fraction of depth pixels missing")
    parser.add_argument("--no-randomize", action="store_true", help="nominal lighting, colours and camera pose")
    parser.add_argument("--out", type=writable_directory, default="out/compare", metavar="DIR",
                        help="output directory (default %(default)s)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="episodes run at a time, in separate processes (default %(default)s)")
    args = parser.parse_args(argv)
    if args.objects < 1:
        parser.error("--objects must be >= 1")
    if args.jobs < 1:
        parser.error("--jobs must be >= 1")
    with user_errors():
        planners = [p.strip() for p in args.planners.split(",") if p.strip()]
        for p in planners:
            make_planner(p)  # unknown names and missing weights are refused before anything runs
        seeds = parse_seeds(args.seeds)
        targets = parse_targets(args.targets)
        out = Path(args.out)
        rows, results = [], {}
        runs = [(p, s) for p in planners for s in seeds]
        bar = tqdm(total=len(runs), desc="episodes", unit="episode", disable=not sys.stderr.isatty())
        episodes = [(cell_config(s, args), EpisodeConfig(planner=p, objects=args.objects, targets=targets))
                    for p, s in runs]
        out_dirs = [out / f"{p}_s{s}" for p, s in runs]
        summaries = [s.to_dict() for s in run_episodes(episodes, jobs=args.jobs, out_dirs=out_dirs,
                                                       on_done=lambda: bar.update(1))]
        bar.close()
        for (planner, seed), d in zip(runs, summaries):
            results.setdefault(planner, []).append(d)
            rows.append((planner, str(seed), d))
        for planner in planners:
            rows.append((planner, "all", pooled(results[planner])))
    text = table(rows)
    (out / "comparison.md").write_text(text + "\n")
    (out / "comparison.json").write_text(json.dumps(
        {"config": vars(args), "episodes": results, "pooled": {p: pooled(results[p]) for p in planners}}, indent=1,
        default=str))  # the paths among the arguments as text
    print(text)
    print(f"wrote {out}/comparison.md and {out}/comparison.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
