"""The GUI controls: of a live episode (pause, step, pacing, belt speed, spawn rate, planner, reset) and
of a replay (play, pause, scrub, speed).

A control only records what the user asked for in a `Requests` object (GUI callbacks run on viser's
threads); the session loop takes the requests between physics steps, so the simulation is only ever
touched from one thread. Values the session writes back into the GUI (events without a client) do not
count as requests.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import viser

PACING = ("real time", "as fast as possible")
STEP_S = 0.05
"""How much simulated time one press of "Step" advances (25 physics steps)."""
REPLAY_SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")


@dataclass
class Requests:
    """What the user asked for since the session last looked (thread-safe)."""

    paused: bool = False
    pacing: str = PACING[0]
    steps: int = 0
    changes: dict = field(default_factory=dict)
    """Pending settings: "belt_speed_mps", "spawn_rate_per_s", "planner", "reset_seed", "seek_s", "speed"."""
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def set(self, key: str, value) -> None:
        with self._lock:
            self.changes[key] = value

    def toggle_pause(self) -> bool:
        with self._lock:
            self.paused = not self.paused
            return self.paused

    def add_step(self) -> None:
        with self._lock:
            self.paused = True
            self.steps += 1

    def take(self) -> tuple[dict, int]:
        """(pending changes, steps asked for), cleared."""
        with self._lock:
            changes, steps = self.changes, self.steps
            self.changes, self.steps = {}, 0
            return changes, steps


class LiveControls:
    def __init__(self, gui: viser.GuiApi, requests: Requests, *, planners: tuple[str, ...], planner: str, seed: int,
                 belt_speed_mps: float, spawn_rate_per_s: float, max_belt_speed_mps: float):
        self.requests = requests
        with gui.add_folder("Controls"):
            self._pause = gui.add_button("Pause")
            self._step = gui.add_button(f"Step {STEP_S:g} s")
            self._pacing = gui.add_dropdown("Pacing", PACING, initial_value=requests.pacing)
            self._belt = gui.add_slider("Belt speed (m/s)", min=0.0, max=max_belt_speed_mps, step=0.01,
                                        initial_value=belt_speed_mps)
            self._spawn = gui.add_slider("Spawn rate (objects/s)", min=0.05, max=2.0, step=0.05,
                                         initial_value=spawn_rate_per_s)
            self._planner = gui.add_dropdown("Planner", planners, initial_value=planner,
                                             hint="switching starts a new episode with this planner")
            self._seed = gui.add_number("Seed", initial_value=seed, step=1)
            self._reset = gui.add_button("Reset with this seed")
            self._message = gui.add_markdown("")

        @self._pause.on_click
        def _(_):
            self._pause.label = "Resume" if requests.toggle_pause() else "Pause"

        @self._step.on_click
        def _(_):
            requests.add_step()
            self._pause.label = "Resume"

        self._on_change(self._pacing, lambda v: setattr(requests, "pacing", v))
        self._on_change(self._belt, lambda v: requests.set("belt_speed_mps", float(v)))
        self._on_change(self._spawn, lambda v: requests.set("spawn_rate_per_s", float(v)))
        self._on_change(self._planner, lambda v: requests.set("planner", v))

        @self._reset.on_click
        def _(_):
            requests.set("reset_seed", int(self._seed.value))

    @staticmethod
    def _on_change(handle, apply) -> None:
        @handle.on_update
        def _(event):
            if event.client is not None:  # a user's change, not the session's own write
                apply(handle.value)

    def show_message(self, text: str) -> None:
        """A notice or an error under the controls ('' clears it)."""
        self._message.content = text

    @property
    def message(self) -> str:
        return self._message.content

    def show_settings(self, *, planner: str, seed: int, belt_speed_mps: float, spawn_rate_per_s: float) -> None:
        """Put the session's actual settings back into the GUI (after a refused change or a reset)."""
        self._planner.value = planner
        self._seed.value = seed
        self._belt.value = belt_speed_mps
        self._spawn.value = spawn_rate_per_s

    def show_paused(self, paused: bool) -> None:
        self._pause.label = "Resume" if paused else "Pause"


class ReplayControls:
    def __init__(self, gui: viser.GuiApi, requests: Requests, *, duration_s: float, frame_s: float):
        self.requests = requests
        with gui.add_folder("Replay"):
            self._pause = gui.add_button("Pause")
            self._time = gui.add_slider("Time (s)", min=0.0, max=max(duration_s, frame_s), step=frame_s, initial_value=0.0)
            self._speed = gui.add_dropdown("Speed", REPLAY_SPEEDS, initial_value="1x")

        @self._pause.on_click
        def _(_):
            self._pause.label = "Play" if requests.toggle_pause() else "Pause"

        @self._time.on_update
        def _(event):
            if event.client is not None:
                requests.set("seek_s", float(self._time.value))

        @self._speed.on_update
        def _(_):
            requests.set("speed", float(self._speed.value.rstrip("x")))

    def show_time(self, time_s: float) -> None:
        self._time.value = time_s

    def show_paused(self, paused: bool) -> None:
        self._pause.label = "Play" if paused else "Pause"
