"""A small Python API that mirrors `python -m cell.run_episode`.

    from cell.api import CellConfig, EpisodeConfig, run_episode
    summary = run_episode(CellConfig(seed=0), EpisodeConfig(planner="oracle", objects=10))
    print(summary.grasp_success_rate)

For finer control: `cell = build_cell(config)`, `planner = make_planner("oracle")`,
`episode = Episode(cell, planner, EpisodeConfig(...))` (or `build_episode(config, EpisodeConfig(...))`),
then `episode.step()` per physics step, or `episode.run()`; `cell.observe()` renders the camera at any time.
The browser view of a live episode: `cell.viewer.live.LiveSession`. Several seeded episodes side by side:
`run_episodes([(config, episode), ...], jobs=2)`.
"""

from __future__ import annotations

import json
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from cell.config import CellConfig
from cell.episode import Episode, EpisodeConfig
from cell.metrics import EpisodeSummary
from cell.planners import make_planner
from cell.world import STREAM_APPEARANCE, Cell, build_cell, stream_rng

__all__ = ["CellConfig", "EpisodeConfig", "Episode", "EpisodeSummary", "Cell", "build_cell", "build_episode",
           "make_planner", "run_episode", "run_episodes"]


def build_episode(config: CellConfig, episode: EpisodeConfig, *, events_path: Path | None = None) -> Episode:
    """The planner, the cell (its bins placed for the episode's targets) and the episode, ready to step."""
    planner = make_planner(episode.planner)
    if config.bins.targets is None:
        config.bins.targets = tuple(episode.targets) if episode.targets is not None else None
    cell = build_cell(config)
    # The episode's look (lighting, belt and object colours, camera pose), drawn once from its seed; what
    # `config.randomization` switches off keeps its nominal value.
    cell.appearance.apply(stream_rng(config.seed, STREAM_APPEARANCE))
    try:
        return Episode(cell, planner, episode, events_path=events_path)
    except BaseException:
        cell.close()
        raise


def run_episode(config: CellConfig, episode: EpisodeConfig, *, out_dir: Path | str | None = None,
                record_path: str | None = None, save_states: Path | str | None = None,
                progress: bool = False) -> EpisodeSummary:
    """Build the cell, run one episode, write summary.json and events.jsonl to `out_dir` if given.

    `record_path`: film it to MP4; `save_states`: record it for `python -m cell.replay DIR`.
    """
    make_planner(episode.planner)  # an unknown planner is refused before anything is written
    out = Path(out_dir) if out_dir is not None else None
    if save_states is not None:
        from cell.viewer.recording import prepare_directory

        prepare_directory(Path(save_states))  # a bad directory is refused before the episode runs
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    ep = build_episode(config, episode, events_path=out / "events.jsonl" if out else None)
    cell = ep.cell
    hooks, closers = [], []
    try:
        if record_path:
            from cell.recorder import VideoRecorder

            video = VideoRecorder(cell.model, record_path)
            hooks.append(video.maybe_capture)
            closers.append(video.close)
        if save_states is not None:
            from cell.viewer.episode_view import EpisodeView
            from cell.viewer.recording import StateRecorder

            view = EpisodeView(ep)
            states = StateRecorder(Path(save_states), view)
            hooks.append(lambda data: states.record())
            closers.extend([states.close, view.close])
        if hooks:
            ep.on_step = hooks[0] if len(hooks) == 1 else (lambda data: [h(data) for h in hooks])
        summary = ep.run(progress=progress)
    finally:
        for close in closers:
            close()
        cell.close()
    if out is not None:
        (out / "summary.json").write_text(json.dumps(summary.to_dict(), indent=2))
    return summary


def _run_in_process(config: CellConfig, episode: EpisodeConfig, out_dir: Path | None, threads: int) -> EpisodeSummary:
    import torch

    torch.set_num_threads(threads)
    return run_episode(config, episode, out_dir=out_dir)


def run_episodes(runs: Sequence[tuple[CellConfig, EpisodeConfig]], *, jobs: int = 1,
                 out_dirs: Sequence[Path | None] | None = None,
                 on_done: Callable[[], None] | None = None) -> list[EpisodeSummary]:
    """The summaries of `runs` (config, episode pairs), in their order, `jobs` episodes at a time.

    With jobs > 1 each episode runs in its own (spawned) process, W = min(jobs, len(runs)) at a time, each
    with cpu_count // W torch threads. Each episode is seeded, so its figures are those of a sequential run,
    except the wall-clock ones (perception ms, real-time factor), which then measure a machine shared W ways.
    `out_dirs[i]` receives run i's summary.json and events.jsonl; `on_done()` is called as each episode ends.
    """
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    dirs = list(out_dirs) if out_dirs is not None else [None] * len(runs)
    if len(dirs) != len(runs):
        raise ValueError(f"{len(dirs)} out_dirs for {len(runs)} runs")
    for name in dict.fromkeys(episode.planner for _, episode in runs):
        make_planner(name)  # an unknown planner is refused before any episode starts
    done = on_done or (lambda: None)
    if jobs == 1 or len(runs) < 2:
        summaries = []
        for (config, episode), out_dir in zip(runs, dirs):
            summaries.append(run_episode(config, episode, out_dir=out_dir))
            done()
        return summaries
    workers = min(jobs, len(runs))
    threads = max(1, (os.cpu_count() or 1) // workers)
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_run_in_process, config, episode, out_dir, threads)
                   for (config, episode), out_dir in zip(runs, dirs)]
        for f in futures:
            f.add_done_callback(lambda _: done())
        return [f.result() for f in futures]
