"""Run one episode of the waste-sorting cell and report how well it sorted.

    python -m cell.run_episode --planner oracle --objects 40 --conveyor-speed 0.1 --seed 0

Headless by default. Writes DIR/summary.json (metrics), DIR/events.jsonl (one line per attempt) and
prints a summary table. `--record PATH.mp4` also films the episode from an overview camera.

`--viewer` serves the browser view on http://127.0.0.1:PORT/ (default 8080) and runs the episode live,
in real time (pacing, pause, belt speed and more in the view); when it ends the view stays open until
Ctrl+C. `--save-states DIR` records the episode for `python -m cell.replay DIR`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cell  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from cell.api import run_episode
from cell.cli import add_cell_arguments, config_from_args, user_errors
from cell.episode import EpisodeConfig
from cell.exceptions import ConfigError
from cell.planners import DEFAULT_PLANNER, PLANNER_NAMES
from cell.waste import CATEGORIES
from perception.output_paths import writable_directory, writable_file


def parse_targets(text: str | None) -> tuple[str, ...] | None:
    """'all' -> every category; 'a,b' -> those; None -> the categories that have a sorting bin."""
    if text is None:
        return None
    if text.strip() == "all":
        return CATEGORIES
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    if "all" in names:
        raise ConfigError("--targets all stands alone (it already picks every category)")
    unknown = [n for n in names if n not in CATEGORIES]
    if unknown or not names:
        raise ConfigError(f"unknown target categor{'ies' if len(unknown) > 1 else 'y'} {', '.join(unknown) or text!r}; "
                          f"valid: all, {', '.join(CATEGORIES)}")
    return names


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cell.run_episode", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--planner", default=DEFAULT_PLANNER, metavar="NAME",
                        help=f"grasp planner: {', '.join(PLANNER_NAMES)} (default %(default)s)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--objects", type=int, default=None, metavar="N",
                       help="run until N objects have come down the belt (default 20)")
    group.add_argument("--duration", type=float, default=None, metavar="S", help="run for S simulated seconds")
    parser.add_argument("--targets", default=None, metavar="CATS",
                        help="comma-separated categories to pick, or 'all' (default: those with a sorting bin)")
    parser.add_argument("--arrival-rate", type=float, default=None, metavar="PER_S",
                        help="mean objects per second entering the belt (default 0.25)")
    parser.add_argument("--record", type=writable_file, default=None, metavar="PATH.mp4",
                        help="film the episode to an MP4 file")
    parser.add_argument("--out", type=writable_directory, default="out/episode", metavar="DIR",
                        help="output directory (default %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--viewer", action="store_true", help="watch and steer the episode in a browser (viser)")
    parser.add_argument("--port", type=int, default=8080, help="port of the viewer on 127.0.0.1 (default %(default)s)")
    parser.add_argument("--save-states", type=writable_directory, default=None, metavar="DIR",
                        help="record the episode to DIR for `python -m cell.replay DIR`")
    add_cell_arguments(parser)
    args = parser.parse_args(argv)
    if args.objects is not None and args.objects < 1:
        parser.error("--objects must be >= 1")
    if args.duration is not None and args.duration <= 0:
        parser.error("--duration must be > 0 seconds")
    with user_errors():
        cfg = config_from_args(args)
        if args.arrival_rate is not None:
            cfg.spawner.arrival_rate_per_s = args.arrival_rate
            cfg.validate()
        episode_cfg = EpisodeConfig(
            planner=args.planner,
            objects=args.objects if args.duration is None else None,
            duration_s=args.duration,
            targets=parse_targets(args.targets),
        )
        if episode_cfg.objects is None and episode_cfg.duration_s is None:
            episode_cfg.objects = 20
        if args.viewer:
            return run_with_viewer(args, cfg, episode_cfg)
        summary = run_episode(cfg, episode_cfg, out_dir=Path(args.out), record_path=args.record,
                              save_states=args.save_states, progress=not args.quiet and sys.stderr.isatty())
    print_results(args, summary)
    return 0


def print_results(args: argparse.Namespace, summary) -> None:
    print(summary.table())
    extra = "".join(f" and {p}" for p in (args.record, args.save_states) if p)
    print(f"wrote {args.out}/summary.json and {args.out}/events.jsonl{extra}", flush=True)


def run_with_viewer(args: argparse.Namespace, cfg, episode_cfg: EpisodeConfig) -> int:
    """The episode live in the browser view; the view stays open after it ends, until Ctrl+C."""
    from cell.viewer.live import LiveSession

    def finished(summary, ended_by: str) -> None:
        print_results(args, summary)
        print({"finished": "the episode has ended; the view stays open (Reset runs another): Ctrl+C quits",
               "reset": "(the episode was ended early by a reset in the view)",
               "quit": "(stopped before the episode finished)"}[ended_by], flush=True)

    session = LiveSession(cfg, episode_cfg, port=args.port, out_dir=Path(args.out), save_states=args.save_states,
                          record_path=args.record, on_finished=finished)
    print(f"viewer: open {session.view.url} in a browser (Ctrl+C quits)", flush=True)
    try:
        session.run()
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
