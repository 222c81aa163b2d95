"""A small Python API that mirrors `python -m cell.run_episode`.

    from cell.api import CellConfig, EpisodeConfig, run_episode
    summary = run_episode(CellConfig(seed=0), EpisodeConfig(planner="oracle", objects=10))
    print(summary.grasp_success_rate)

For finer control: `cell = build_cell(config)`, `planner = make_planner("oracle")`,
`episode = Episode(cell, planner, EpisodeConfig(...))`, then `episode.step()` per physics step, or
`episode.run()`; `cell.observe()` renders the camera at any time.
"""

from __future__ import annotations

import json
from pathlib import Path

from cell.config import CellConfig
from cell.episode import Episode, EpisodeConfig
from cell.metrics import EpisodeSummary
from cell.planners import make_planner
from cell.world import Cell, build_cell

__all__ = ["CellConfig", "EpisodeConfig", "Episode", "EpisodeSummary", "Cell", "build_cell", "make_planner", "run_episode"]


def run_episode(config: CellConfig, episode: EpisodeConfig, *, out_dir: Path | str | None = None,
                record_path: str | None = None, progress: bool = False) -> EpisodeSummary:
    """Build the cell, run one episode, write summary.json and events.jsonl to `out_dir` if given."""
    planner = make_planner(episode.planner)
    if config.bins.targets is None:
        config.bins.targets = tuple(episode.targets) if episode.targets is not None else None
    cell = build_cell(config)
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    ep = Episode(cell, planner, episode, events_path=out / "events.jsonl" if out else None)
    recorder = None
    if record_path:
        from cell.recorder import VideoRecorder

        recorder = VideoRecorder(cell.model, record_path)
        ep.on_step = recorder.maybe_capture
    try:
        summary = ep.run(progress=progress)
    finally:
        if recorder is not None:
            recorder.close()
        cell.close()
    if out is not None:
        (out / "summary.json").write_text(json.dumps(summary.to_dict(), indent=2))
    return summary
