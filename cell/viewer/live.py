"""A live episode in the browser view: the loop that steps the cell, paces it and feeds the view.

The loop steps physics in chunks and pushes a view frame at most `VIEW_FPS` times a wall-clock second,
whatever the pacing: in real time the cell runs as fast as the clock, otherwise as fast as it can, and
the view costs the same few milliseconds per frame either way. GUI requests (see `cell.viewer.controls`)
are applied between chunks, in the loop's thread.

The first episode is the command line's: it writes `out_dir` (summary.json, events.jsonl), `--record`
and `--save-states` when it finishes, or when a reset or Ctrl+C ends it early. Episodes started with
"Reset" or a planner switch are for watching only and write nothing.
"""

from __future__ import annotations

import copy
import json
import math
import threading
import time
from pathlib import Path
from typing import Callable

from cell import physics
from cell.api import build_episode
from cell.config import MAX_BELT_SPEED_MPS, CellConfig
from cell.episode import Episode, EpisodeConfig
from cell.exceptions import CellError
from cell.metrics import EpisodeSummary
from cell.planners import PLANNER_NAMES, make_planner
from cell.viewer.controls import PACING, STEP_S, LiveControls, Requests
from cell.viewer.episode_view import EpisodeView
from cell.viewer.server import DEFAULT_PORT, CellView
from cell.viewer.stats import RunStats

VIEW_FPS = 25.0
MAX_STEPS_PER_CHUNK = 50
"""Physics steps (0.1 s simulated) between looks at the clock and the requests."""
MAX_LAG_S = 0.25
"""In real time, a cell this far behind the clock gives up catching up (the clock is re-anchored)."""


class LiveSession:
    def __init__(self, cell_config: CellConfig, episode_config: EpisodeConfig, *, port: int = DEFAULT_PORT,
                 out_dir: Path | None = None, save_states: Path | None = None, record_path: str | None = None,
                 pacing: str = PACING[0], paused: bool = False,
                 on_finished: Callable[[EpisodeSummary, str], None] | None = None):
        if pacing not in PACING:
            raise CellError(f"unknown pacing {pacing!r}; choose one of {', '.join(PACING)}")
        self.cell_config = cell_config
        self.episode_config = episode_config
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.save_states = Path(save_states) if save_states is not None else None
        self.record_path = record_path
        self.on_finished = on_finished
        """Called with the command-line episode's summary and how it ended: "finished", "reset" or "quit"."""
        self.requests = Requests(paused=paused, pacing=pacing)
        self.belt_speed_mps = cell_config.conveyor.speed_mps
        self.spawn_rate_per_s = cell_config.spawner.arrival_rate_per_s
        self.summary: EpisodeSummary | None = None
        """The command-line episode's summary, once it has ended."""
        self.frame_ms: list[float] = []
        """Wall-clock cost of each view frame (ms): poses, markers, stats and images sent."""
        self.error: BaseException | None = None
        self._closed = False
        if save_states is not None:
            from cell.viewer.recording import prepare_directory

            prepare_directory(self.save_states)
        make_planner(episode_config.planner)  # refuse an unknown planner before the server starts
        self.view = CellView(port=port)
        self.episode: Episode | None = None
        self.episode_view: EpisodeView | None = None
        self._hooks: list = []
        self._closers: list = []
        self._first_open = False
        try:
            self._start_episode(seed=cell_config.seed, planner=episode_config.planner, first=True)
            self.controls = LiveControls(
                self.view.server.gui, self.requests, planners=PLANNER_NAMES,
                planner=episode_config.planner, seed=cell_config.seed, belt_speed_mps=self.belt_speed_mps,
                spawn_rate_per_s=self.spawn_rate_per_s, max_belt_speed_mps=MAX_BELT_SPEED_MPS)
            self.view.add_panels(image_size_px=self._image_size())
        except BaseException:
            self.close()
            raise

    # --- episodes -------------------------------------------------------------------------------
    def _image_size(self) -> tuple[int, int]:
        from cell.viewer.camera_feed import DISPLAY_WIDTH_PX

        cam = self.episode.cell.config.camera
        return DISPLAY_WIDTH_PX, max(16, round(DISPLAY_WIDTH_PX * cam.height_px / cam.width_px))

    def _start_episode(self, *, seed: int, planner: str, first: bool = False) -> None:
        cfg = copy.deepcopy(self.cell_config)
        cfg.seed = seed
        cfg.conveyor.speed_mps = self.belt_speed_mps
        cfg.spawner.arrival_rate_per_s = self.spawn_rate_per_s
        ep_cfg = copy.deepcopy(self.episode_config)
        ep_cfg.planner = planner
        events = None
        if first and self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            events = self.out_dir / "events.jsonl"
        episode = build_episode(cfg, ep_cfg, events_path=events)
        self._drop_episode("reset")
        self.episode = episode
        self.episode_view = EpisodeView(episode)
        self.finished = False
        self.history: list[RunStats] = []
        self._last_counts = None
        self._shown_pick = self._shown_images = -1
        self._anchor()
        self._hooks, self._closers = [], []
        if first:
            self._first_open = True
            if self.record_path:
                from cell.recorder import VideoRecorder

                video = VideoRecorder(episode.cell.model, self.record_path)
                self._hooks.append(video.maybe_capture)
                self._closers.append(lambda ended_by: video.close())
            if self.save_states is not None:
                from cell.viewer.recording import StateRecorder

                states = StateRecorder(self.save_states, self.episode_view)
                self._hooks.append(lambda data: states.record(status="running"))
                self._closers.append(lambda ended_by: states.close(
                    status="finished" if ended_by == "finished" else f"stopped ({ended_by})"))
        hooks = self._hooks
        if hooks:
            episode.on_step = lambda data: [h(data) for h in hooks]
        self.view.set_geometry(self.episode_view.geometry)

    def _end_first_episode(self, ended_by: str) -> None:
        """Write the command-line episode's results (once)."""
        if not self._first_open:
            return
        self._first_open = False
        summary = self.episode.close()
        for close in self._closers:
            close(ended_by)
        self._closers, self.episode.on_step = [], None
        if self.out_dir is not None:
            (self.out_dir / "summary.json").write_text(json.dumps(summary.to_dict(), indent=2))
        self.summary = summary
        if self.on_finished is not None:
            self.on_finished(summary, ended_by)

    def _drop_episode(self, ended_by: str) -> None:
        if self.episode is None:
            return
        self._end_first_episode(ended_by)
        self.episode_view.close()
        self.episode.cell.close()
        self.episode = self.episode_view = None

    # --- requests -------------------------------------------------------------------------------
    def _apply(self, changes: dict) -> None:
        cell = self.episode.cell
        if "belt_speed_mps" in changes:
            self.belt_speed_mps = float(changes["belt_speed_mps"])
            cell.set_belt_speed(self.belt_speed_mps)
        if "spawn_rate_per_s" in changes:
            self.spawn_rate_per_s = float(changes["spawn_rate_per_s"])
            cell.spawner.config.arrival_rate_per_s = self.spawn_rate_per_s
        planner, seed = changes.get("planner"), changes.get("reset_seed")
        if planner is None and seed is None:
            return
        planner = planner or self.episode.planner.name
        seed = int(cell.config.seed if seed is None else seed)
        try:
            self._start_episode(seed=seed, planner=planner)
        except CellError as exc:
            self.controls.show_message(f"**Not switched:** {exc}")
        else:
            self.controls.show_message(f"New episode: planner `{planner}`, seed {seed}.")
        self.controls.show_settings(planner=self.episode.planner.name, seed=int(self.episode.cell.config.seed),
                                    belt_speed_mps=self.belt_speed_mps, spawn_rate_per_s=self.spawn_rate_per_s)

    # --- loop -----------------------------------------------------------------------------------
    def _anchor(self) -> None:
        self._anchor_wall = time.perf_counter()
        self._anchor_sim = self.episode.cell.time_s if self.episode is not None else 0.0
        self._paced_as = (self.requests.paused, self.requests.pacing)
        self._rtf_sample = (self._anchor_wall, self._anchor_sim)
        self.real_time_factor: float | None = None
        self._next_frame_wall = 0.0

    def _steps_due(self, now: float) -> int:
        if self.requests.paused or self.finished:
            return 0
        if self.requests.pacing != PACING[0]:
            return MAX_STEPS_PER_CHUNK
        target = self._anchor_sim + (now - self._anchor_wall)
        lag = target - self.episode.cell.time_s
        if lag > MAX_LAG_S:
            self._anchor()
            return MAX_STEPS_PER_CHUNK
        return max(0, min(MAX_STEPS_PER_CHUNK, math.ceil(lag / physics.TIMESTEP_S - 1e-9)))

    def tick(self) -> None:
        """Apply requests, advance physics by what is due, push a view frame if one is due."""
        changes, steps = self.requests.take()
        if changes:
            self._apply(changes)
        if (self.requests.paused, self.requests.pacing) != self._paced_as:
            self._anchor()
        now = time.perf_counter()
        n = steps * round(STEP_S / physics.TIMESTEP_S) if steps else self._steps_due(now)
        ep = self.episode
        for _ in range(n):
            if self.finished:
                break
            ep.step()
            if ep.finished():
                self._finish()
        if now >= self._next_frame_wall:
            self._next_frame_wall = now + 1.0 / VIEW_FPS
            self.push_frame()
        if n == 0 or self.requests.pacing == PACING[0]:
            time.sleep(max(0.0, min(self._next_frame_wall - time.perf_counter(), 0.004)))

    def _finish(self) -> None:
        self.finished = True
        first = self._first_open
        self._end_first_episode("finished")
        self.controls.show_message("Episode finished. *Reset* starts another one; Ctrl+C quits."
                                   if first else "Episode finished.")

    def status(self) -> str:
        return "finished" if self.finished else ("paused" if self.requests.paused else "running")

    def push_frame(self) -> None:
        """Send the current state to the browsers (rate-limited by `tick`)."""
        t0 = time.perf_counter()
        ev = self.episode_view
        wall, sim = t0, ev.cell.time_s
        w0, s0 = self._rtf_sample
        if wall - w0 >= 1.0:
            self.real_time_factor = (sim - s0) / (wall - w0)
            self._rtf_sample = (wall, sim)
        if self.requests.paused or self.finished:
            self.real_time_factor = None
        stats = ev.stats(status=self.status(), real_time_factor=self.real_time_factor)
        if stats.counts() != self._last_counts:
            self._last_counts = stats.counts()
            self.history.append(stats)
        self.view.show_poses(ev.poses())
        ev.update_pick()
        if ev.pick_serial != self._shown_pick:
            self._shown_pick = ev.pick_serial
            self.view.show_pick(ev.pick)
        ev.update_images()
        if ev.images is not None and ev.images_serial != self._shown_images:
            self._shown_images = ev.images_serial
            self.view.show_images(ev.images)
        self.view.show_stats(stats, self.history)
        self.controls.show_paused(self.requests.paused)
        self.frame_ms.append((time.perf_counter() - t0) * 1e3)

    def run(self, *, stop: threading.Event | None = None, until_finished: bool = False) -> None:
        """Loop until `stop` is set (or the first episode ends, with `until_finished`); then close."""
        try:
            while not (stop is not None and stop.is_set()) and not (until_finished and self.summary is not None):
                self.tick()
        except BaseException as exc:
            self.error = exc
            raise
        finally:
            self.close()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._drop_episode("quit")
        self.view.close()
